"""The floor texture: procedural wood, black tape, cross-hair markers, drop areas, objects.

Wood: the classic procedural grain (a sine of a noise-warped coordinate); markers drawn after the
real sample edge/data/master.png (white quadrants top-left and bottom-right, thin rim).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import substring, unary_union

from agv.map.model import CellMap, Edge
from agv.sim.coverage_fill import fill_coverage

TAPE_BGR = (22, 20, 24)
AREA_BGR = (30, 26, 34)
WOOD_BGR = (70, 150, 215)
MARKER_WHITE_BGR = (235, 238, 240)
WOOD_PX_PER_MM = 1.0


@dataclass
class FloorTexture:
    """A top view of the floor: pixel (i, j) centre is cell point (x0 + i/ppm, y0 + j/ppm)."""

    image_bgr: np.ndarray
    x0_mm: float
    y0_mm: float
    px_per_mm: float

    def to_px(self, points_mm: np.ndarray) -> np.ndarray:
        """Return texture pixel coordinates of cell-frame points (N x 2)."""
        p = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
        return (p - (self.x0_mm, self.y0_mm)) * self.px_per_mm


def blank_floor(
    bounds_mm: tuple[float, float, float, float], px_per_mm: float, seed: int
) -> FloorTexture:
    """Return a wood-textured floor covering bounds (x0, y0, x1, y1) in mm."""
    x0, y0, x1, y1 = bounds_mm
    w = int(math.ceil((x1 - x0) * px_per_mm)) + 1
    h = int(math.ceil((y1 - y0) * px_per_mm)) + 1
    # The grain is smooth at 1 px/mm: make it there and scale up (5x less work at 2.5 px/mm).
    coarse = min(px_per_mm, WOOD_PX_PER_MM)
    small = wood(int(w * coarse / px_per_mm) + 1, int(h * coarse / px_per_mm) + 1, coarse, seed)
    image = (
        cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR) if coarse < px_per_mm else small
    )
    return FloorTexture(image, x0, y0, px_per_mm)


def wood(width_px: int, height_px: int, px_per_mm: float, seed: int) -> np.ndarray:
    """Return a procedural wood-like image: warped grain along x, plank seams, colour noise."""
    rng = np.random.default_rng(seed)
    gw, gh = int(width_px / px_per_mm / 250.0) + 2, int(height_px / px_per_mm / 25.0) + 2
    warp = cv2.resize(
        rng.normal(0.0, 4.0, (gh, gw)).astype(np.float32),
        (width_px, height_px),
        interpolation=cv2.INTER_CUBIC,
    )
    tone = cv2.resize(
        rng.normal(0.0, 0.03, (gh, gw)).astype(np.float32),
        (width_px, height_px),
        interpolation=cv2.INTER_CUBIC,
    )
    y_mm = (np.arange(height_px, dtype=np.float32) / px_per_mm)[:, None]
    phase = (y_mm + warp) * np.float32(2.0 * math.pi / 7.0)
    grain = np.sin(phase, dtype=np.float32)
    np.multiply(grain, grain, out=grain)
    shade = 1.0 - 0.07 * grain + tone
    seams = (np.floor(y_mm[:, 0] / 180.0) % 2).astype(np.float32) * 0.04
    shade -= seams[:, None]
    img = np.empty((height_px, width_px, 3), dtype=np.uint8)
    for c, base in enumerate(WOOD_BGR):
        img[..., c] = np.clip(shade * base, 0, 255).astype(np.uint8)
    return img


def draw_polygon(tex: FloorTexture, geometry: BaseGeometry, bgr: tuple[int, int, int]) -> None:
    """Fill a (multi)polygon, holes kept, edge pixels blended by their covered area."""
    fill_coverage(tex.image_bgr, geometry, bgr, (tex.x0_mm, tex.y0_mm), tex.px_per_mm)


def draw_tape(tex: FloorTexture, cell_map: CellMap) -> None:
    """Draw every tape edge as a band of the map's tape width (square ends, joined corners).

    The pieces are merged first and filled once, so their overlaps leave no seams.
    """
    half = cell_map.tape_width_mm / 2.0
    pieces: list[BaseGeometry] = []
    for edge in cell_map.edges:
        pts = edge.points_mm
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
            n = np.array([-d[1], d[0]]) * half
            pieces.append(Polygon([a + n, b + n, b - n, a - n]))
        pieces.extend(Polygon(_circle(p, half)) for p in pts[1:-1])
    for name in cell_map.junctions():
        pieces.append(Polygon(_square(np.array(cell_map.nodes[name]), half)))
    tape = unary_union(pieces)
    cuts = [_gap_cut(edge, gap, half) for edge in cell_map.edges for gap in edge.gaps_mm]
    if cuts:
        tape = tape.difference(unary_union(cuts))
    draw_polygon(tex, tape, TAPE_BGR)


def _gap_cut(edge: Edge, gap_mm: tuple[float, float], half_mm: float) -> BaseGeometry:
    """The area a tape gap removes: the path's stretch there, square-ended, a little wider."""
    start_mm, length_mm = gap_mm
    stretch = substring(LineString(edge.points_mm), start_mm, start_mm + length_mm)
    return stretch.buffer(2.0 * half_mm, cap_style="flat")


def _circle(centre: np.ndarray, radius: float, n: int = 24) -> np.ndarray:
    """Return n points on a circle."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return centre + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def _square(centre: np.ndarray, half: float) -> np.ndarray:
    """Return the corners of an axis-aligned square."""
    return centre + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)


def draw_markers(tex: FloorTexture, cell_map: CellMap) -> None:
    """Draw the ten cross-hair markers: a black disc with a thin rim, two white quadrants.

    Only the white quadrants are drawn over the black disc: every edge then blends over the
    same colour, so the quadrants' corner lies exactly on the marker's centre.
    """
    radius = cell_map.marker_diameter_mm / 2.0
    inner = radius - 1.2
    for centre in cell_map.markers_mm():
        draw_polygon(tex, Polygon(_circle(centre, radius, 96)), TAPE_BGR)
        for q in (0, 2):
            a = np.linspace(q * math.pi / 2.0, (q + 1) * math.pi / 2.0, 25)
            arc = centre + inner * np.stack([np.cos(a), np.sin(a)], axis=1)
            draw_polygon(tex, Polygon(np.vstack([centre, arc])), MARKER_WHITE_BGR)


def draw_object(
    tex: FloorTexture,
    x_mm: float,
    y_mm: float,
    size_mm: float = 30.0,
    angle_rad: float = 0.0,
    bgr: tuple[int, int, int] = (40, 60, 200),
) -> None:
    """Draw a placed object seen from above: a rotated square block with a lighter top face."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s], [s, c]])
    for scale, tint in ((1.0, 0.8), (0.8, 1.0)):
        corners = _square(np.zeros(2), size_mm / 2.0 * scale) @ rot.T + (x_mm, y_mm)
        shade = (int(bgr[0] * tint), int(bgr[1] * tint), int(bgr[2] * tint))
        draw_polygon(tex, Polygon(corners), shade)


def cell_floor(
    cell_map: CellMap, bounds_mm: tuple[float, float, float, float], px_per_mm: float, seed: int
) -> FloorTexture:
    """Return the floor of a cell: wood, tape and markers (no drop areas, no objects)."""
    tex = blank_floor(bounds_mm, px_per_mm, seed)
    draw_tape(tex, cell_map)
    draw_markers(tex, cell_map)
    return tex


def map_bounds_mm(cell_map: CellMap, margin_mm: float = 300.0) -> tuple[float, float, float, float]:
    """Return a box holding every path, node and square of the map, plus a margin."""
    pts = np.vstack([e.points_mm for e in cell_map.edges] + [cell_map.markers_mm()])
    x0, y0 = pts.min(axis=0) - margin_mm
    x1, y1 = pts.max(axis=0) + margin_mm
    return float(x0), float(y0), float(x1), float(y1)
