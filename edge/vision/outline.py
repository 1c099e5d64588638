"""The outline of a segmented area as a polygon with holes: Suzuki-Abe border following
(cv2.findContours), each border pixel moved to where the grey level crosses the threshold toward
its outer neighbours (linear interpolation, so the outline moves smoothly with the image instead
of by whole pixels), Douglas-Peucker simplification, clipped to the destination's square."""

from __future__ import annotations

import cv2
import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from edge.config import EdgeConfig


def _subpixel(points: np.ndarray, mask: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Contour points (inner pixels, x y) moved to where the level crosses zero toward their
    outer 4-neighbours (linear interpolation, averaged per axis); half a pixel toward a neighbour
    that is outside the mask for another reason (the square's edge, a marker's disc) or outside
    the image."""
    h, w = mask.shape
    x, y = points[:, 0], points[:, 1]
    inner = level[y, x]
    shift = np.zeros(points.shape, np.float64)
    count = np.zeros(points.shape, np.float64)
    for axis, step in ((0, 1), (0, -1), (1, 1), (1, -1)):
        qx, qy = (x + step, y) if axis == 0 else (x, y + step)
        inside = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
        qx, qy = np.minimum(np.maximum(qx, 0), w - 1), np.minimum(np.maximum(qy, 0), h - 1)
        outer = ~inside | (mask[qy, qx] == 0)
        beyond = level[qy, qx]
        crossing = inside & (beyond >= 0) & (inner < 0)
        t = np.where(crossing, inner / np.where(crossing, inner - beyond, -1.0), 0.5)
        shift[:, axis] += np.where(outer, step * np.minimum(np.maximum(t, 0.0), 1.0), 0.0)
        count[:, axis] += outer
    return points + shift / np.maximum(count, 1.0)


def area_polygon(
    mask: np.ndarray,
    level: np.ndarray,
    cfg: EdgeConfig,
    s: float,
    offset_px: tuple[int, int] = (0, 0),
) -> tuple[BaseGeometry, list[np.ndarray]]:
    """Polygon (local mm, holes kept) of the mask's largest region, its outline placed where
    the level (the grey minus the threshold, on the mask's pixels) crosses zero, clipped to the
    square; and its outline and holes in top-view px (mask pixel (0, 0) is offset_px)."""
    m = cfg.topview_margin_mm
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return Polygon(), []
    parents = hierarchy[0][:, 3]
    outer = [i for i in range(len(contours)) if parents[i] < 0]
    shell_i = max(outer, key=lambda i: cv2.contourArea(contours[i]))
    eps_px = cfg.polygon_epsilon_mm * s
    rings: list[np.ndarray] = []
    drawn: list[np.ndarray] = []
    for i in [shell_i, *np.nonzero(parents == shell_i)[0]]:
        edge = _subpixel(contours[i][:, 0, :], mask, level) + np.asarray(offset_px)
        approx = cv2.approxPolyDP(edge.astype(np.float32)[:, None, :], eps_px, True)
        approx = approx[:, 0, :].astype(np.float64)
        ring = (approx + 0.5) / s - m
        if len(approx) < 3 or (i != shell_i and Polygon(ring).area < cfg.min_hole_mm2):
            if i == shell_i:
                return Polygon(), []
            continue
        rings.append(ring)
        drawn.append(approx)
    poly = Polygon(rings[0], rings[1:])
    if not poly.is_valid:  # a ring moved onto itself where the area narrows to a pixel
        poly = _polygonal(shapely.make_valid(poly))
    return poly.intersection(box(0, 0, cfg.marker_spacing_mm, cfg.marker_spacing_mm)), drawn


def _polygonal(geom: BaseGeometry) -> BaseGeometry:
    """The polygons of a geometry (make_valid can leave lines and points beside them)."""
    parts = [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, Polygon | MultiPolygon)]
    return unary_union(parts) if parts else Polygon()
