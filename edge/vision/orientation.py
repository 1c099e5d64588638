"""Which marker row the tape paths reach, read from the photo: along bands just outside each
marker row, between the markers, a stripe narrower than a closing window and much darker than
the floor beside it is tape (a 1-D morphological black-hat, Serra 1982, on grey levels
relative to the closed floor, so that shadows, casts and exposure cancel out)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.errors import OrientationUnknownError
from edge.vision.homography import project
from edge.vision.markers import MarkerResult

SUB_BANDS_MM = ((25.0, 57.0), (57.0, 88.0), (88.0, 120.0))  # distance outside the row
MARKER_CLEAR_MM = 40.0  # left out around each marker along the row
STEP_X_MM = 2.0
STEP_Y_MM = 4.0
CLOSING_MM = 60.0  # wider than tape, narrower than the shadows it must ignore
STRIPE_WIDTH_MM = (4.0, 45.0)
MIN_DIP = 0.3  # a stripe is at least 30 % darker than the floor beside it
MIN_VALID = 0.6  # share of a sub-band that must lie inside the photo to be looked at


@dataclass(frozen=True)
class TapeCount:
    """Gaps between neighbouring markers with tape outside the photo's top and bottom rows."""

    top: int
    bottom: int
    gaps: int  # gaps per row

    def side(self) -> str | None:
        """The side ("top" or "bottom") where the tape clearly is, None when it cannot be told."""
        if self.top > 2 * self.bottom:
            return "top"
        if self.bottom > 2 * self.top:
            return "bottom"
        return None


def orient_markers(image_bgr: np.ndarray, markers: MarkerResult, cfg: EdgeConfig) -> MarkerResult:
    """Markers found in photo order (M0 top left) renumbered into the cell frame's M0..M9."""
    side = cfg.paths_side
    if side == "auto":
        count = count_tape(image_bgr, markers, cfg)
        found = count.side()
        if found is None:
            raise OrientationUnknownError(_unknown_message(count))
        side = found
    return markers if side == "top" else turned_half(markers, cfg)


def count_tape(image_bgr: np.ndarray, markers: MarkerResult, cfg: EdgeConfig) -> TapeCount:
    """How many gaps between markers show a tape stripe outside each of the photo's rows."""
    counts = []
    for outward, row_y in ((-1.0, 0.0), (1.0, cfg.marker_spacing_mm)):
        profiles, seen = _band_profiles(image_bgr, markers, cfg, outward, row_y)
        tape = _has_stripe(profiles) & (seen >= MIN_VALID)  # (sub-band, gap)
        counts.append(int(tape.any(axis=0).sum()))
    return TapeCount(counts[0], counts[1], cfg.marker_columns - 1)


def turned_half(markers: MarkerResult, cfg: EdgeConfig) -> MarkerResult:
    """The markers of a camera turned half a turn: photo marker j is cell marker 2C - 1 - j."""
    width_mm = cfg.marker_spacing_mm * (cfg.marker_columns - 1)
    flip = np.array([[-1.0, 0.0, width_mm], [0.0, -1.0, cfg.marker_spacing_mm], [0.0, 0.0, 1.0]])
    return dataclasses.replace(
        markers,
        markers_px=markers.markers_px[::-1].copy(),
        found=markers.found[::-1].copy(),
        recovered=markers.recovered[::-1].copy(),
        homography=markers.homography @ flip,
    )


def _band_profiles(
    image_bgr: np.ndarray, markers: MarkerResult, cfg: EdgeConfig, outward: float, row_y: float
) -> tuple[np.ndarray, np.ndarray]:
    """Grey profiles along the row (sub-band, gap, column), each averaged across its sub-band,
    and the share of each (sub-band, gap) that lies inside the photo."""
    s = cfg.marker_spacing_mm
    xs = np.arange(MARKER_CLEAR_MM, s - MARKER_CLEAR_MM + 1e-9, STEP_X_MM)
    gaps = cfg.marker_columns - 1
    x = (np.arange(gaps)[:, None] * s + xs[None]).ravel()
    rows = int(round((SUB_BANDS_MM[0][1] - SUB_BANDS_MM[0][0]) / STEP_Y_MM))
    d = np.concatenate([lo + (np.arange(rows) + 0.5) * (hi - lo) / rows for lo, hi in SUB_BANDS_MM])
    xx, yy = np.meshgrid(x, row_y + outward * d)
    pts = markers.lens.distort(project(markers.homography, np.stack([xx.ravel(), yy.ravel()], 1)))
    map_x = pts[:, 0].reshape(xx.shape).astype(np.float32)
    map_y = pts[:, 1].reshape(xx.shape).astype(np.float32)
    h, w = image_bgr.shape[:2]
    inside = (map_x >= 0) & (map_x <= w - 1) & (map_y >= 0) & (map_y <= h - 1)
    patch = cv2.remap(image_bgr, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    grey = cv2.cvtColor(patch, cv2.COLOR_BGR2GRAY) if patch.ndim == 3 else patch
    shape = (len(SUB_BANDS_MM), rows, gaps, len(xs))
    profiles = grey.astype(np.float32).reshape(shape).mean(axis=1)  # the stripe runs across
    return profiles, inside.reshape(shape).mean(axis=(1, 3))


def _has_stripe(profiles: np.ndarray) -> np.ndarray:
    """Per profile (last axis): a run MIN_DIP darker than the closing, of a tape's width, with
    floor on both sides (a shadow's edge at the end of a profile is no stripe)."""
    flat = profiles.reshape(-1, profiles.shape[-1])
    k = int(round(CLOSING_MM / STEP_X_MM)) | 1
    closed = cv2.morphologyEx(flat, cv2.MORPH_CLOSE, np.ones((1, k), np.uint8))
    dark = (closed - flat) >= MIN_DIP * np.maximum(closed, 1.0)
    lo, hi = (round(v / STEP_X_MM) for v in STRIPE_WIDTH_MM)
    found = [_run_of_width(row, lo, hi) for row in dark]
    return np.array(found, bool).reshape(profiles.shape[:-1])


def _run_of_width(dark: np.ndarray, lo: int, hi: int) -> bool:
    """True when a run of True, not touching either end, is lo..hi samples long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], dark.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2]
    width = ends - starts
    return bool(((starts > 0) & (ends < len(dark)) & (width >= lo) & (width <= hi)).any())


def _unknown_message(count: TapeCount) -> str:
    """Why the side could not be told, and what to do about it."""
    return (
        f"cannot tell which marker row the paths reach: tape seen in {count.top} of "
        f"{count.gaps} gaps outside the photo's top marker row and {count.bottom} of "
        f"{count.gaps} outside its bottom row; make the tape visible, or set paths_side "
        f"(EDGE_PATHS_SIDE) to top or bottom for a fixed camera"
    )
