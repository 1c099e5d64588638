"""A leg's polyline as the route runner reads it: the nearest point to a pose, the heading
there, and the arc position (distance along the leg) of that point."""

from __future__ import annotations

import math

import numpy as np


def _project_onto_polyline(
    polyline_mm: np.ndarray, x_mm: float, y_mm: float
) -> tuple[int, float, np.ndarray, np.ndarray]:
    """Index i and parameter t of the nearest segment, the nearest point and the segment vectors."""
    a, b = polyline_mm[:-1], polyline_mm[1:]
    d = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
    t = np.clip(np.einsum("ij,ij->i", np.array([x_mm, y_mm]) - a, d) / length2, 0.0, 1.0)
    nearest = a + d * t[:, None]
    i = int(np.argmin(np.hypot(nearest[:, 0] - x_mm, nearest[:, 1] - y_mm)))
    return i, float(t[i]), nearest[i], d


def arc_position_mm(polyline_mm: np.ndarray, x_mm: float, y_mm: float) -> float:
    """Distance along the polyline of its point nearest to (x, y)."""
    i, t, _, d = _project_onto_polyline(polyline_mm, x_mm, y_mm)
    seg = np.hypot(d[:, 0], d[:, 1])
    return float(np.sum(seg[:i]) + t * seg[i])


def nearest_on_polyline(
    polyline_mm: np.ndarray, x_mm: float, y_mm: float
) -> tuple[float, float, float]:
    """The point of the polyline nearest to (x, y) and the polyline's heading there."""
    i, _, nearest, d = _project_onto_polyline(polyline_mm, x_mm, y_mm)
    return float(nearest[0]), float(nearest[1]), math.atan2(float(d[i, 1]), float(d[i, 0]))
