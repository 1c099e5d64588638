"""Top view of one destination: homography from its four corner markers (DLT, cv2) in
undistorted pixels, composed with the lens model, sampled by cv2.remap."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.errors import MarkersNotFoundError
from edge.vision.lens import Lens


def corner_indices(destination: int, columns: int = 5) -> tuple[int, int, int, int]:
    """Marker indices of destination k's corners: (x0,y0), (x1,y0), (x1,y1), (x0,y1)."""
    i = destination - 1
    return i, i + 1, columns + i + 1, columns + i


@dataclass(frozen=True)
class TopView:
    """Map from a destination's top-view pixels to image pixels."""

    homography: np.ndarray  # top-view px -> undistorted image px
    lens: Lens
    size_px: int

    def to_image(self, top_px: np.ndarray) -> np.ndarray:
        """Top-view pixel coordinates (N, 2) -> distorted image pixels (N, 2)."""
        pts = np.asarray(top_px, np.float64).reshape(-1, 2)
        q = np.c_[pts, np.ones(len(pts))] @ self.homography.T
        return self.lens.distort(q[:, :2] / q[:, 2:3])

    def scaled(self, scale: float) -> TopView:
        """The same view for an image resized by `scale` (for the small logged copy)."""
        s = np.diag([scale, scale, 1.0])
        shift = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1.0]])
        lens = Lens(
            np.linalg.inv(shift) @ s @ shift @ self.lens.camera_matrix, self.lens.k1, self.lens.k2
        )
        return TopView(np.linalg.inv(shift) @ s @ shift @ self.homography, lens, self.size_px)


def topview_for(markers_px: np.ndarray, lens: Lens, destination: int, cfg: EdgeConfig) -> TopView:
    """The top view of destination k (ppmm scale, margin around the square)."""
    idx = corner_indices(destination, cfg.marker_columns)
    src = markers_px[list(idx)]
    if not np.isfinite(src).all():
        raise MarkersNotFoundError(
            f"destination {destination}: a corner marker is outside the image"
        )
    s, m = cfg.topview_px_per_mm, cfg.topview_margin_mm
    side = cfg.marker_spacing_mm
    top = np.array([[m, m], [m + side, m], [m + side, m + side], [m, m + side]]) * s
    # pixel centres: top-view pixel (i, j) samples the point (i + 0.5, j + 0.5) / s
    und = lens.undistort(src).astype(np.float32)
    h = cv2.getPerspectiveTransform((top - 0.5).astype(np.float32), und)
    size = round((side + 2 * m) * s)
    return TopView(h, lens, size)


def topview(image_bgr: np.ndarray, view: TopView) -> np.ndarray:
    """Grayscale top view of a destination (square plus margin), float32 in [0, 255], from a
    BGR or an already grey image (a third of the sampling)."""
    sampled = cv2.remap(
        image_bgr, sampling_map(view), None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    grey = cv2.cvtColor(sampled, cv2.COLOR_BGR2GRAY) if sampled.ndim == 3 else sampled
    return grey.astype(np.float32)


def sampling_map(view: TopView, step_px: int = 8) -> np.ndarray:
    """remap()'s (x, y) map of a top view (size, size, 2) float32: exact on a coarse grid,
    bilinear between (the map is smooth)."""
    n = view.size_px
    count = -(-n // step_px) + 2
    # coarse sample k sits at fine position (k - 1 + 0.5) * step - 0.5, which is exactly where
    # cv2.resize (pixel-centre aligned) puts it; one extra sample each side avoids edge clamping
    g = (np.arange(count, dtype=np.float64) - 0.5) * step_px - 0.5
    jj, ii = np.meshgrid(g, g, indexing="ij")
    img_px = view.to_image(np.stack([ii.ravel(), jj.ravel()], 1)).reshape(count, count, 2)
    big = count * step_px
    fine = cv2.resize(img_px.astype(np.float32), (big, big), interpolation=cv2.INTER_LINEAR)
    return fine[step_px : step_px + n, step_px : step_px + n]


def local_mm_to_top_px(pts_mm: np.ndarray, cfg: EdgeConfig) -> np.ndarray:
    """Destination-local mm (N, 2) -> top-view pixel coordinates."""
    return (np.asarray(pts_mm) + cfg.topview_margin_mm) * cfg.topview_px_per_mm - 0.5


def topview_px_to_mm(px: np.ndarray, destination: int, cfg: EdgeConfig) -> np.ndarray:
    """Top-view pixel coordinates (N, 2) -> cell-frame mm."""
    local = (px + 0.5) / cfg.topview_px_per_mm - cfg.topview_margin_mm
    return local + np.array([cfg.marker_spacing_mm * (destination - 1), 0.0])
