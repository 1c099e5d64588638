"""Drop-area segmentation in a destination's top view: lighting correction (a quadratic fit of
the floor's brightness), Otsu (Otsu 1979), the largest dark region clipped to the square, and its
polygon with holes (Suzuki-Abe contours, Douglas-Peucker simplification)."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from edge.config import EdgeConfig


@dataclass(frozen=True)
class AreaSegmentation:
    """The drop area in the destination's local mm frame, and measures of its quality."""

    polygon_mm: BaseGeometry  # local frame: square is [0, side] x [0, side]
    area_mm2: float
    contrast: float  # (floor - area) / floor brightness after lighting correction, 0..1
    contours_px: list[np.ndarray] = field(repr=False)  # outline and holes, top-view px


def flatten_lighting(gray: np.ndarray) -> np.ndarray:
    """Gray divided by a quadratic fit of the floor's brightness (1.0 = floor)."""
    small = cv2.resize(gray, (64, 64), interpolation=cv2.INTER_AREA)
    thr, _ = cv2.threshold(small.astype(np.uint8), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    yy, xx = np.mgrid[0:64, 0:64].astype(np.float64) / 63 - 0.5
    floor = small > thr
    if floor.sum() < 50:
        return gray / max(float(np.percentile(gray, 99)), 1.0)
    basis = np.stack([np.ones_like(xx), xx, yy, xx * xx, xx * yy, yy * yy], -1)
    coef, *_ = np.linalg.lstsq(basis[floor], small[floor].astype(np.float64), rcond=None)
    light = (basis @ coef).astype(
        np.float32
    )  # smooth: fitting at 64 x 64 then resizing is exact enough
    light = cv2.resize(light, (gray.shape[1], gray.shape[0]), interpolation=cv2.INTER_LINEAR)
    return gray / np.maximum(light, 1.0)


def _valid_region(size_px: int, cfg: EdgeConfig) -> np.ndarray:
    """Mask of the square shrunk by the edge margin, without the corner markers' discs."""
    s, m = cfg.topview_px_per_mm, cfg.topview_margin_mm
    side = cfg.marker_spacing_mm
    mask = np.zeros((size_px, size_px), np.uint8)
    lo, hi = (m + cfg.edge_margin_mm) * s, (m + side - cfg.edge_margin_mm) * s
    mask[int(np.ceil(lo)) : int(np.floor(hi)), int(np.ceil(lo)) : int(np.floor(hi))] = 1
    r = round(cfg.marker_exclusion_mm * s)
    for cx in (m, m + side):
        for cy in (m, m + side):
            cv2.circle(mask, (round(cx * s), round(cy * s)), r, 0, -1)
    return mask


def segment_area(gray_top: np.ndarray, cfg: EdgeConfig) -> AreaSegmentation | None:
    """The largest dark area inside the destination square, or None if there is none."""
    s = cfg.topview_px_per_mm
    flat = flatten_lighting(gray_top)
    region = _valid_region(gray_top.shape[0], cfg)
    values = np.clip(flat[region > 0] * 160, 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(values, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    # Otsu always splits; a drop area must also be clearly darker than the floor
    thr = min(float(otsu), (1.0 - cfg.min_contrast) * 160)
    dark = ((flat * 160 <= thr) & (region > 0)).astype(np.uint8)
    k = max(1, round(cfg.morph_kernel_mm * s)) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    opened = cv2.morphologyEx(dark, cv2.MORPH_OPEN, kernel)
    dark = np.asarray(cv2.morphologyEx(opened, cv2.MORPH_CLOSE, kernel) & region, np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    if n <= 1:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area_mm2 = float(stats[best, cv2.CC_STAT_AREA]) / (s * s)
    if area_mm2 < cfg.min_area_mm2:
        return None
    blob = (labels == best).astype(np.uint8)
    floor = flat[(region > 0) & (dark == 0)]
    inside = flat[blob > 0]
    floor_level = float(np.median(floor)) if floor.size else 1.0
    contrast = float(
        np.clip((floor_level - float(np.median(inside))) / max(floor_level, 1e-6), 0, 1)
    )
    if contrast < cfg.min_contrast:  # darker wood or a shadow, not paper
        return None
    polygon, contours = _polygon(blob, cfg)
    return AreaSegmentation(polygon, area_mm2, contrast, contours)


def _polygon(blob: np.ndarray, cfg: EdgeConfig) -> tuple[BaseGeometry, list[np.ndarray]]:
    """Polygon (local mm, holes kept) of a one-component mask, clipped to the square."""
    s, m = cfg.topview_px_per_mm, cfg.topview_margin_mm
    contours, hierarchy = cv2.findContours(blob, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    eps_px = cfg.polygon_epsilon_mm * s
    shell: np.ndarray | None = None
    shell_len = 0
    holes: list[np.ndarray] = []
    drawn: list[np.ndarray] = []
    for c, (_, _, _, parent) in zip(contours, hierarchy[0], strict=True):
        approx = cv2.approxPolyDP(c, eps_px, True)[:, 0, :].astype(np.float64)
        if len(approx) < 3:
            continue
        ring = (approx + 0.5) / s - m
        if parent < 0 and len(c) > shell_len:
            shell, shell_len = ring, len(c)
        elif parent >= 0 and Polygon(ring).area >= cfg.min_hole_mm2:
            holes.append(ring)
        drawn.append(approx)
    if shell is None:
        return Polygon(), drawn
    poly = Polygon(shell, [h for h in holes if Polygon(shell).contains(Polygon(h).centroid)])
    # the contour runs through the outer pixels' centres: half a pixel inside the true outline
    poly = poly.buffer(0.5 / s, join_style="mitre")
    return poly.intersection(box(0, 0, cfg.marker_spacing_mm, cfg.marker_spacing_mm)), drawn
