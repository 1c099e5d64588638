"""Drawing of a delivery computation for people: markers, destination squares, the drop area's
outline, the inscribed circle and the drop point, plus the rectified destination."""

from __future__ import annotations

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from edge.config import EdgeConfig
from edge.vision.pipeline import DeliveryResult, DestinationResult
from edge.vision.rectify import corner_indices, local_mm_to_top_px, topview

GREEN, ORANGE, RED, CYAN = (60, 200, 60), (0, 160, 255), (40, 40, 230), (230, 200, 0)
OUTLINE = CYAN  # the segmented drop area, as the server saw the paper
OUTLINE_STEP_MM = 4.0  # outline vertices this close, so its straight sides bend with the lens


def outline_rings_mm(polygon_mm: BaseGeometry) -> list[np.ndarray]:
    """Exterior and holes of every part of an area (local mm), densified to OUTLINE_STEP_MM."""
    rings: list[np.ndarray] = []
    if polygon_mm.is_empty:
        return rings
    dense = shapely.segmentize(polygon_mm, OUTLINE_STEP_MM)
    for part in getattr(dense, "geoms", [dense]):
        if not isinstance(part, Polygon):  # a clip can leave a line along the square's edge
            continue
        for ring in [part.exterior, *part.interiors]:
            rings.append(np.asarray(ring.coords)[:, :2])
    return rings


def outline_px(cand: DestinationResult, cfg: EdgeConfig, scale: float) -> list[np.ndarray]:
    """The segmented outline of a candidate (rings) in the drawn photo's pixels: local mm ->
    top-view px -> the image through the view's homography and lens, times the photo's scale."""
    return [
        _local_to_image(ring, cand, cfg) * scale
        for ring in outline_rings_mm(cand.segmentation.polygon_mm)
    ]


def _local_to_image(pts_mm: np.ndarray, cand: DestinationResult, cfg: EdgeConfig) -> np.ndarray:
    """Destination-local mm -> full-resolution image px via the top view and the lens."""
    return cand.view.to_image(local_mm_to_top_px(pts_mm, cfg))


def _draw_candidate(
    img: np.ndarray, cand: DestinationResult, cfg: EdgeConfig, scale: float, chosen: bool
) -> None:
    """Outline, circle and drop point of one destination on the scaled photo."""
    x0 = cfg.marker_spacing_mm * (cand.destination - 1)
    for pts in outline_px(cand, cfg, scale):
        cv2.polylines(img, [np.round(pts).astype(np.int32)], True, OUTLINE, 2, cv2.LINE_AA)
    t = np.linspace(0, 2 * np.pi, 72)
    centre = np.array([cand.drop.x_mm - x0, cand.drop.y_mm])
    circle = centre + cand.drop.radius_mm * np.stack([np.cos(t), np.sin(t)], 1)
    pts = _local_to_image(circle, cand, cfg) * scale
    colour = GREEN if chosen else ORANGE
    cv2.polylines(img, [np.round(pts).astype(np.int32)], True, colour, 2, cv2.LINE_AA)
    c = _local_to_image(centre[None], cand, cfg)[0] * scale
    cv2.drawMarker(img, (int(c[0]), int(c[1])), colour, cv2.MARKER_CROSS, 16, 2)
    d = cand.drop
    label = f"D{cand.destination} ({d.x_mm:.0f}, {d.y_mm:.0f}) mm r={d.radius_mm:.0f}"
    cv2.putText(
        img,
        label,
        (int(c[0]) + 10, int(c[1]) - 10),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        colour,
        1,
        cv2.LINE_AA,
    )


def draw_markers(
    img: np.ndarray, markers_px: np.ndarray, recovered: np.ndarray, scale: float, columns: int = 5
) -> None:
    """Marker centres (green found, orange recovered) and the destination squares."""
    for k in range(1, columns):
        quad = markers_px[list(corner_indices(k, columns))] * scale
        if np.isfinite(quad).all():
            cv2.polylines(img, [np.round(quad).astype(np.int32)], True, (200, 200, 200), 1)
    for m, p in enumerate(markers_px):
        if np.isfinite(p).all():
            colour = ORANGE if recovered[m] else GREEN
            q = (int(p[0] * scale), int(p[1] * scale))
            cv2.circle(img, q, 8, colour, 2, cv2.LINE_AA)
            cv2.putText(
                img,
                f"M{m}",
                (q[0] + 8, q[1] + 18),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.45,
                colour,
                1,
                cv2.LINE_AA,
            )


def render(
    image_small_bgr: np.ndarray,
    scale: float,
    result: DeliveryResult | None,
    cfg: EdgeConfig,
    image_full_bgr: np.ndarray | None = None,
    message: str = "",
) -> np.ndarray:
    """The annotated photo (and the chosen destination's top view beside it) as BGR."""
    img = image_small_bgr.copy()
    if result is not None:
        draw_markers(
            img, result.markers.markers_px, result.markers.recovered, scale, cfg.marker_columns
        )
        for cand in result.candidates:
            _draw_candidate(img, cand, cfg, scale, cand is result.chosen)
    if message:
        cv2.putText(img, message[:90], (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, RED, 2, cv2.LINE_AA)
    if result is None:
        return img
    if image_full_bgr is not None:
        view = topview(image_full_bgr, result.chosen.view)
    else:  # only the small copy is kept: sample it through the scaled view
        view = topview(image_small_bgr, result.chosen.view.scaled(scale))
    view = np.clip(view, 0, 255).astype(np.uint8)
    view = cv2.cvtColor(view, cv2.COLOR_GRAY2BGR)
    m = cfg.topview_margin_mm
    s = view.shape[0] / (cfg.marker_spacing_mm + 2 * m)  # the drawn view's own scale
    for ring in outline_rings_mm(result.chosen.segmentation.polygon_mm):
        pts = (ring + m) * s - 0.5
        cv2.polylines(view, [np.round(pts).astype(np.int32)], True, OUTLINE, 2, cv2.LINE_AA)
    x0 = cfg.marker_spacing_mm * (result.chosen.destination - 1)
    centre = ((result.chosen.drop.x_mm - x0 + m) * s - 0.5, (result.chosen.drop.y_mm + m) * s - 0.5)
    cv2.circle(
        view,
        (int(centre[0]), int(centre[1])),
        int(result.chosen.drop.radius_mm * s),
        GREEN,
        2,
        cv2.LINE_AA,
    )
    cv2.drawMarker(view, (int(centre[0]), int(centre[1])), GREEN, cv2.MARKER_CROSS, 16, 2)
    h = img.shape[0]
    view = cv2.resize(view, (h, h), interpolation=cv2.INTER_AREA)
    return np.concatenate([img, view], axis=1)


def encode_png(image_bgr: np.ndarray) -> bytes:
    """PNG bytes of a BGR image."""
    ok, buf = cv2.imencode(".png", image_bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise ValueError(f"PNG encoding failed for an image of shape {image_bgr.shape}")
    return buf.tobytes()
