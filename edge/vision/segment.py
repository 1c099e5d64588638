"""Drop-area segmentation in a destination's top view, under shadows and uneven light.

On a 2 mm grid of log grey levels (a light's gain cancels), the level whose boundary has the
highest mean contrast (Kohler 1981) separates paper from floor: a sharp paper edge keeps its log
contrast in a shadow, a shadow's soft edge has almost none, so an empty destination crossed by a
shadow has no level worth cutting. Pixels well below that level seed the paper, pixels well above
it the floor, and a marker-controlled watershed decides the rest across the weakest edges (lit
paper joins the shadowed paper, shadowed floor joins the lit floor). The floor's light is then
estimated from the floor pixels around the area and the paper's from the paper (normalized
convolution), and each top-view pixel is cut halfway between the two, which puts the outline at
the middle of the paper's edge in the light that falls there; the largest dark region, clipped
to the square, gives the polygon with holes (edge.vision.outline).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np
from shapely.geometry.base import BaseGeometry

from edge.config import EdgeConfig
from edge.vision.boundary_contrast import boundary_contrast
from edge.vision.outline import area_polygon
from edge.vision.regions import FLOOR, PAPER, flood_labels
from edge.vision.shading import masked_smooth

GRID_MM = 2.0  # the grid the levels are chosen and the light estimated on
LEVELS = 96  # candidate thresholds between the darkest and brightest grid value
MIN_EDGE_CONTRAST = 0.08  # log units: a paper edge has ~0.2-0.35, a shadow's edge ~0.02
BOUNDARY_RING_MM = 6.0  # the level is chosen on the square plus this much floor around it
SURE_FRACTION = 0.5  # seeds lie this far from the level toward the darkest / brightest grid value
EDGE_BLEND_PX = 2  # grid pixels (4 mm) either side of the paper's edge where it may blend
LIGHT_SIGMAS_MM = (6.0, 24.0, 96.0)  # scales of the floor's and the paper's light estimates


@dataclass(frozen=True)
class AreaSegmentation:
    """The drop area in the destination's local mm frame, and measures of its quality."""

    polygon_mm: BaseGeometry  # local frame: square is [0, side] x [0, side]
    area_mm2: float
    contrast: float  # 1 - area / floor brightness, against the floor's light around it, 0..1
    contours_px: list[np.ndarray] = field(repr=False)  # outline and holes, top-view px
    edge_contrast: float = 0.0  # mean log contrast of the boundary that labelled the paper


def view_px_per_mm(size_px: int, cfg: EdgeConfig) -> float:
    """Scale of a top view of the given size (the square plus its margin on each side)."""
    return size_px / (cfg.marker_spacing_mm + 2 * cfg.topview_margin_mm)


def _square_mask(size_px: int, s: float, cfg: EdgeConfig, grow_mm: float = 0.0) -> np.ndarray:
    """The square (shrunk by the edge margin, grown by grow_mm) in a view of s px per mm."""
    return _square_cached(
        size_px, s, cfg.topview_margin_mm, cfg.marker_spacing_mm, cfg.edge_margin_mm - grow_mm
    )


@functools.lru_cache(maxsize=16)
def _square_cached(size_px: int, s: float, m: float, side: float, inset_mm: float) -> np.ndarray:
    """The square inset by inset_mm in a view of s px per mm (read-only: it is shared)."""
    mask = np.zeros((size_px, size_px), np.uint8)
    lo = max(0, int(np.ceil((m + inset_mm) * s)))
    hi = min(size_px, int(np.floor((m + side - inset_mm) * s)))
    mask[lo:hi, lo:hi] = 1
    mask.flags.writeable = False
    return mask


def _marker_free(size_px: int, s: float, cfg: EdgeConfig) -> np.ndarray:
    """Mask of the view without the corner markers' discs."""
    return _marker_free_cached(
        size_px, s, cfg.topview_margin_mm, cfg.marker_spacing_mm, cfg.marker_exclusion_mm
    )


@functools.lru_cache(maxsize=16)
def _marker_free_cached(size_px: int, s: float, m: float, side: float, r_mm: float) -> np.ndarray:
    """The view without discs of r_mm at the square's corners (read-only: it is shared)."""
    mask = np.ones((size_px, size_px), np.uint8)
    r = round(r_mm * s)
    for cx in (m, m + side):
        for cy in (m, m + side):
            cv2.circle(mask, (round(cx * s), round(cy * s)), r, 0, -1)
    mask.flags.writeable = False
    return mask


def _valid_region(size_px: int, cfg: EdgeConfig, s: float | None = None) -> np.ndarray:
    """Mask of the square shrunk by the edge margin, without the corner markers' discs."""
    s = cfg.topview_px_per_mm if s is None else s
    return _square_mask(size_px, s, cfg) & _marker_free(size_px, s, cfg)


@dataclass(frozen=True)
class _Labels:
    """The grid's labelling, on the window of the top view around the chosen paper component."""

    window: tuple[slice, slice]  # rows, columns of the top view
    reach: np.ndarray  # uint8 mask on the window: where the paper's outline may run
    threshold: np.ndarray  # per window pixel, halfway between the paper's and the floor's level
    contrast: float  # 1 - paper / floor light, median over the component's inner grid pixels
    edge_contrast: float


def _window_of(stats_row: np.ndarray, g: int, n: int) -> tuple[int, int, int, int]:
    """Top-view pixel box (x0, y0, x1, y1) of a grid component's box, grown by its blend and one
    grid pixel more."""
    x, y, w, h = (int(v) for v in stats_row[:4])
    f, grow = n / g, EDGE_BLEND_PX + 1
    x0, y0 = max(0, int((x - grow) * f)), max(0, int((y - grow) * f))
    x1, y1 = int(np.ceil((x + w + grow) * f)), int(np.ceil((y + h + grow) * f))
    return x0, y0, min(n, x1), min(n, y1)


def _upsampled(
    grid: np.ndarray, n: int, box_px: tuple[int, int, int, int], nearest: bool
) -> np.ndarray:
    """The part of cv2.resize(grid, (n, n)) inside box_px, computed only there."""
    x0, y0, x1, y1 = box_px
    f = grid.shape[0] / n
    # cv2.resize puts target pixel i at source (i + 0.5) * f - 0.5 (pixel centres aligned)
    warp = np.array([[f, 0.0, (x0 + 0.5) * f - 0.5], [0.0, f, (y0 + 0.5) * f - 0.5]])
    flags = (cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR) | cv2.WARP_INVERSE_MAP
    return cv2.warpAffine(
        grid, warp, (x1 - x0, y1 - y0), flags=flags, borderMode=cv2.BORDER_REPLICATE
    )


def _best_level(log_grid: np.ndarray, on: np.ndarray) -> tuple[float, float, float, float] | None:
    """The level of highest boundary contrast, that contrast, and the darkest and brightest
    values (1st, 99th percentile) of the pixels it was chosen on; None without an edge."""
    values = log_grid[on]
    if values.size < 16 or not values.max() > values.min():
        return None
    levels = np.linspace(float(values.min()), float(values.max()), LEVELS)
    contrast, _ = boundary_contrast(log_grid, on, levels)
    best = int(np.argmax(contrast))
    if contrast[best] < MIN_EDGE_CONTRAST:
        return None
    lo, hi = int(0.01 * (values.size - 1)), int(0.99 * (values.size - 1))
    ranked = np.partition(values, [lo, hi])
    bottom, top = float(ranked[lo]), float(ranked[hi])
    return float(levels[best]), float(contrast[best]), bottom, top


def _flooded(log_grid: np.ndarray, free: np.ndarray, level: tuple[float, ...]) -> np.ndarray:
    """PAPER / FLOOR / 0 per grid pixel: seeds well below and well above the level, flooded."""
    t, _, bottom, top = level
    sure_paper = free & (log_grid < t - SURE_FRACTION * (t - bottom))
    sure_floor = free & (log_grid > t + SURE_FRACTION * (top - t))
    return flood_labels(log_grid, sure_paper, sure_floor)


def _label_grid(gray_top: np.ndarray, cfg: EdgeConfig) -> _Labels | None:
    """Paper and floor on the grid, the chosen paper component and the light on the top view
    around it; None when no level has an edge worth cutting or no paper lies in the square."""
    n = gray_top.shape[0]
    s = view_px_per_mm(n, cfg)
    g = max(8, round(n / (s * GRID_MM)))
    grid = cv2.resize(gray_top, (g, g), interpolation=cv2.INTER_AREA)
    log_grid = np.log(np.maximum(grid, 1.0))
    sg = g / n * s  # grid px per mm
    free = _marker_free(g, sg, cfg) > 0
    level = _best_level(log_grid, free & (_square_mask(g, sg, cfg, BOUNDARY_RING_MM) > 0))
    if level is None:
        return None
    flooded = _flooded(log_grid, free, level)
    dark = (flooded == PAPER).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        dark & _valid_region(g, cfg, sg), connectivity=8
    )
    if count <= 1:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    component = (labels == best).astype(np.uint8)
    # the light of each side from pixels off the edge's blend (blur, defocus, motion)
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * EDGE_BLEND_PX + 1,) * 2)
    floor_px = free & (flooded == FLOOR) & (cv2.dilate(dark, disc) == 0)
    paper_px = free & (cv2.erode(dark, disc) > 0)
    inner = paper_px & (component > 0)
    if not inner.any():
        paper_px, inner = free & (dark > 0), component > 0
    floor, paper = masked_smooth(grid, [floor_px, paper_px], [v * sg for v in LIGHT_SIGMAS_MM])
    if floor is None or paper is None:
        return None
    ratio = float(np.median(grid[inner] / np.maximum(floor[inner], 1.0)))
    # the outline may run into the edge's blend beyond the component
    reach = cv2.dilate(component, np.ones((2 * EDGE_BLEND_PX + 1,) * 2, np.uint8))
    box_px = _window_of(stats[best], g, n)
    return _Labels(
        (slice(box_px[1], box_px[3]), slice(box_px[0], box_px[2])),
        _upsampled(reach, n, box_px, nearest=True),
        _upsampled((0.5 * (floor + paper)).astype(np.float32), n, box_px, nearest=False),
        float(np.clip(1.0 - ratio, 0.0, 1.0)),
        level[1],
    )


def segment_area(gray_top: np.ndarray, cfg: EdgeConfig) -> AreaSegmentation | None:
    """The largest dark area inside the destination square, or None if there is none."""
    if gray_top.ndim != 2 or gray_top.shape[0] != gray_top.shape[1]:
        raise ValueError(f"a top view is a square grey image, got shape {gray_top.shape}")
    s = view_px_per_mm(gray_top.shape[0], cfg)
    labels = _label_grid(gray_top, cfg)
    if labels is None or labels.contrast < cfg.min_contrast:  # no edge, or darker wood
        return None
    rows, cols = labels.window
    n = gray_top.shape[0]
    region = _square_mask(n, s, cfg)[rows, cols] & _marker_free(n, s, cfg)[rows, cols]
    region &= labels.reach
    dark = ((gray_top[rows, cols] < labels.threshold) & (region > 0)).astype(np.uint8)
    k = max(1, round(cfg.morph_kernel_mm * s)) | 1
    if k > 1:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
        opened = cv2.morphologyEx(dark, cv2.MORPH_OPEN, kernel)
        dark = np.asarray(cv2.morphologyEx(opened, cv2.MORPH_CLOSE, kernel) & region, np.uint8)
    level = gray_top[rows, cols] - labels.threshold  # < 0 dark, > 0 light
    polygon, contours = area_polygon(dark, level, cfg, s, (cols.start, rows.start))
    if polygon.is_empty or polygon.area < cfg.min_area_mm2:
        return None
    return AreaSegmentation(
        polygon, float(polygon.area), labels.contrast, contours, labels.edge_contrast
    )
