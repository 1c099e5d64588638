"""Drop point of a drop area: the middle of the near-optimal largest-inscribed-circle centres
(pole of inaccessibility after Agafonkin's polylabel, via shapely/GEOS)."""

from __future__ import annotations

from dataclasses import dataclass

import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

DEFAULT_TOLERANCE_MM = 0.5


@dataclass(frozen=True)
class DropPoint:
    """Drop point (x_mm, y_mm), best inscribed radius and the near-optimal ridge's length."""

    x_mm: float
    y_mm: float
    radius_mm: float
    ridge_length_mm: float


def drop_point(area: BaseGeometry, tolerance_mm: float = DEFAULT_TOLERANCE_MM) -> DropPoint:
    """Middle of the set of centres whose clearance is within tolerance_mm of the best radius."""
    if area.is_empty or area.area <= 0:
        raise ValueError(f"drop area is empty (area {area.area} mm^2)")
    radius_mm = inscribed_radius(area)
    near = area.buffer(-max(radius_mm - tolerance_mm, 0.0), quad_segs=16)
    if near.is_empty:  # numerical corner case: the ridge is thinner than the buffer's precision
        centre = shapely.maximum_inscribed_circle(area, 1e-3 * max(radius_mm, 1e-6))
        p = shapely.get_point(centre, 0)
        return DropPoint(p.x, p.y, radius_mm, 0.0)
    middle = near.centroid
    if not near.covers(middle):
        middle = nearest_points(near, middle)[0]
    return DropPoint(middle.x, middle.y, radius_mm, ridge_length(near))


def inscribed_radius(area: BaseGeometry, precision_mm: float = 1e-3) -> float:
    """Radius of the largest circle inside the area (polylabel to within precision_mm)."""
    parts = list(getattr(area, "geoms", [area]))
    best = 0.0
    for part in parts:
        if isinstance(part, Polygon) and part.area > 0:
            line = shapely.maximum_inscribed_circle(part, precision_mm)
            best = max(best, float(line.length))
    return best


def ridge_length(near: BaseGeometry) -> float:
    """Longest extent of the near-optimal set (long side of its minimum rotated rectangle)."""
    if near.is_empty:
        return 0.0
    rect = shapely.minimum_rotated_rectangle(near)
    if not isinstance(rect, Polygon):
        return float(rect.length)
    xs, ys = rect.exterior.coords.xy
    sides = [Point(xs[i], ys[i]).distance(Point(xs[i + 1], ys[i + 1])) for i in range(2)]
    return float(max(sides))
