"""The collision truth: the distance between robot footprints (rotated rectangles, shapely).

Pairs are pruned by their centres first: two footprints are at least (centre distance - 2 x the
footprint's circumradius) and at most (centre distance - its width) apart, so only the pairs
that can be the closest, or can touch, are measured.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from agv.sim.kinematics import Pose
from agv.sim.robot_body import BODY_RADIUS_MM, BODY_WIDTH_MM, footprint_mm, footprints_mm


def footprint(pose: Pose) -> Polygon:
    """Return a robot's footprint on the floor (cell frame) as a shapely polygon."""
    return Polygon(footprint_mm(pose))


def min_separation_mm(poses: Sequence[Pose]) -> float:
    """Return the smallest distance between any two footprints (0: they touch or overlap; inf
    for fewer than two robots)."""
    xyh = np.array([(p.x_mm, p.y_mm, p.heading_rad) for p in poses], dtype=float).reshape(-1, 3)
    distance, _ = _measure(xyh, _near_pairs(xyh, math.inf))
    return float(distance.min()) if len(distance) else math.inf


def _measure(xyh: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the pairs' footprint distances and whether they overlap with area."""
    if not len(pairs):
        return np.zeros(0), np.zeros(0, dtype=bool)
    polygons = shapely.polygons(footprints_mm(xyh))
    a, b = polygons[pairs[:, 0]], polygons[pairs[:, 1]]
    distance = shapely.distance(a, b)
    overlap = np.zeros(len(pairs), dtype=bool)
    touch = distance <= 0.0
    if touch.any():
        overlap[touch] = shapely.area(shapely.intersection(a[touch], b[touch])) > 0.0
    return distance, overlap


def _near_pairs(xyh: np.ndarray, known_mm: float) -> np.ndarray:
    """Return the pairs (P x 2, i < j) that may be closer than known_mm and than every other
    pair, or may touch."""
    if len(xyh) < 2:
        return np.zeros((0, 2), dtype=int)
    i, j = _pairs_of(len(xyh))
    centre = np.hypot(xyh[i, 0] - xyh[j, 0], xyh[i, 1] - xyh[j, 1])
    lower = centre - 2.0 * BODY_RADIUS_MM
    upper = max(0.0, float(centre.min()) - BODY_WIDTH_MM)
    keep = (lower < min(upper, known_mm)) | (lower <= 0.0)
    return np.stack([i[keep], j[keep]], axis=1)


@functools.lru_cache(maxsize=16)
def _pairs_of(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the index pairs i < j of count robots."""
    i, j = np.triu_indices(count, 1)
    return i, j


class SeparationRecord:
    """The run's closest approach of two footprints and the contacts (footprints starting to
    overlap), updated after every physics step."""

    def __init__(self) -> None:
        self.closest_approach_mm = math.inf
        self.contacts: list[tuple[float, int, int]] = []  # (time_s, i, j) of each new contact
        self._touching: set[tuple[int, int]] = set()
        self._last: np.ndarray | None = None

    def update(self, xyh: np.ndarray, time_s: float) -> None:
        """Measure the pairs that matter at the poses (N x 3: x_mm, y_mm, heading_rad); record
        the minimum and the new contacts. Nothing to do when no robot has moved."""
        if self._last is not None and np.array_equal(xyh, self._last):
            return
        self._last = xyh
        pairs = _near_pairs(xyh, self.closest_approach_mm)
        distance, overlap = _measure(xyh, pairs)
        if len(distance):
            self.closest_approach_mm = min(self.closest_approach_mm, float(distance.min()))
        touching = {(int(i), int(j)) for i, j in pairs[overlap]}
        self.contacts.extend((time_s, i, j) for i, j in sorted(touching - self._touching))
        self._touching = touching
