"""Ground-truth drop point: the middle of the near-optimal inscribed-circle centres.

The best radius from GEOS's maximum_inscribed_circle (shapely 2), the polylabel algorithm
(Garcia-Castellanos and Lombardo 2007; mapbox/polylabel): a quadtree search, exact to a tolerance.

Written apart from the edge server's drop point (edge.vision.droppoint) on purpose: this is the
truth the benchmarks and the fault judge measure the edge server against, so the two must not
share code, or a mistake in the shared part would agree with itself and never show as an error.
The product also may not reach into the edge server's internals. The two follow one definition
and are held to it by tests/python/test_drop_point_agreement.py on the same shapes. They differ
where the definition leaves room: the truth clips the area to its square itself, finds the
radius on the whole clipped area, and when the near-optimal set comes out empty widens the
tolerance once (2 x tol); the edge server takes the best radius over the parts and falls back
to the inscribed circle's centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import shapely
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

MIC_TOLERANCE_MM = 0.05


class DropAreaError(ValueError):
    """The drop area is empty or not polygonal once clipped to its square."""


@dataclass(frozen=True)
class DropPoint:
    """Drop point in the cell frame, the best radius and the length of the near-optimal ridge."""

    point_mm: tuple[float, float]
    radius_mm: float
    ridge_length_mm: float
    near_optimal_mm: BaseGeometry


def clip_to_square(polygon_mm: BaseGeometry, square_mm: BaseGeometry) -> Polygon | MultiPolygon:
    """Return the polygonal part of the area inside the square (raises DropAreaError if empty)."""
    clipped = shapely.make_valid(polygon_mm).intersection(square_mm)
    parts = [
        g for g in getattr(clipped, "geoms", [clipped]) if isinstance(g, Polygon | MultiPolygon)
    ]
    polys: list[Polygon] = []
    for g in parts:
        polys.extend(g.geoms if isinstance(g, MultiPolygon) else [g])
    polys = [p for p in polys if p.area > 0.0]
    if not polys:
        raise DropAreaError(f"drop area {polygon_mm.wkt[:80]} has no area inside {square_mm.wkt}")
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


def true_drop_point(
    polygon_mm: BaseGeometry, square_mm: BaseGeometry, tol_mm: float = 0.5
) -> DropPoint:
    """Drop point: centroid of {p : d(p, edge) >= r* - tol}, or its nearest point; r* to 0.05."""
    if tol_mm <= MIC_TOLERANCE_MM:
        raise ValueError(f"tol_mm={tol_mm} must exceed the radius precision {MIC_TOLERANCE_MM}")
    area = clip_to_square(polygon_mm, square_mm)
    radius_mm = float(shapely.maximum_inscribed_circle(area, MIC_TOLERANCE_MM).length)
    near = area.buffer(-(radius_mm - tol_mm), quad_segs=16)
    if near.is_empty:  # r* under-estimated by the tolerance: fall back to the circle's own centre
        near = area.buffer(-(radius_mm - 2.0 * tol_mm), quad_segs=16)
    centroid = near.centroid
    point = centroid if near.contains(centroid) else nearest_points(near, centroid)[0]
    return DropPoint(
        point_mm=(float(point.x), float(point.y)),
        radius_mm=radius_mm,
        ridge_length_mm=_longest_extent(near),
        near_optimal_mm=near,
    )


def _longest_extent(geometry: BaseGeometry) -> float:
    """Return the long side of the geometry's minimum rotated rectangle (0 for a point)."""
    rect = geometry.minimum_rotated_rectangle
    if not isinstance(rect, Polygon):
        return float(rect.length)
    xs, ys = rect.exterior.coords.xy
    sides = [Point(xs[i], ys[i]).distance(Point(xs[i + 1], ys[i + 1])) for i in range(2)]
    return float(max(sides))
