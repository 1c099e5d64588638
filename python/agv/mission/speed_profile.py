"""Speed profile along a leg: brake at a constant deceleration into the approach speed
(v^2 = v_approach^2 + 2 a d, uniform deceleration)."""

from __future__ import annotations

import math

import numpy as np


def approach_speed_mm_s(
    distance_to_event_mm: float,
    cruise_mm_s: float,
    approach_mm_s: float,
    decel_mm_s2: float,
    slow_zone_mm: float,
) -> float:
    """Speed allowed at this distance before the next junction or terminal.

    The last slow_zone_mm are driven at the approach speed; before that the speed rises as
    v^2 = v_approach^2 + 2 a d (reachable braking at decel_mm_s2), capped at the cruise speed.
    """
    if distance_to_event_mm <= slow_zone_mm:
        return approach_mm_s
    braking_mm = distance_to_event_mm - slow_zone_mm
    return min(cruise_mm_s, math.sqrt(approach_mm_s**2 + 2.0 * decel_mm_s2 * braking_mm))


class CurveSpeedLimit:
    """Speed limit from the route's curvature ahead: v <= max_rate / curvature, braked into.

    Curvature comes from the leg's dense polyline (heading change per arc length); the limit at
    arc position s is min over the points ahead of sqrt(v_i^2 + 2 a (s_i - s)).
    """

    def __init__(
        self, polyline_mm: np.ndarray, max_rate_rad_s: float, cruise_mm_s: float, decel_mm_s2: float
    ) -> None:
        d = np.diff(np.asarray(polyline_mm, dtype=np.float64), axis=0)
        seg_mm = np.hypot(d[:, 0], d[:, 1])
        keep = seg_mm > 1e-9
        d, seg_mm = d[keep], seg_mm[keep]
        heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        turn = np.abs(np.diff(heading))
        ds_mm = 0.5 * (seg_mm[1:] + seg_mm[:-1])
        curvature = turn / np.maximum(ds_mm, 1e-9)
        self._s_mm = np.cumsum(seg_mm)[:-1]  # arc position of each inner vertex
        with np.errstate(divide="ignore"):
            self._v_mm_s = np.minimum(cruise_mm_s, max_rate_rad_s / np.maximum(curvature, 1e-12))
        self._cruise_mm_s = cruise_mm_s
        self._decel_mm_s2 = decel_mm_s2

    def at(self, s_mm: float, horizon_mm: float = 400.0) -> float:
        """The speed allowed at arc position s_mm."""
        ahead = (self._s_mm >= s_mm - 20.0) & (self._s_mm <= s_mm + horizon_mm)
        if not np.any(ahead):
            return self._cruise_mm_s
        gap_mm = np.maximum(self._s_mm[ahead] - s_mm, 0.0)
        allowed = np.sqrt(self._v_mm_s[ahead] ** 2 + 2.0 * self._decel_mm_s2 * gap_mm)
        return float(min(self._cruise_mm_s, np.min(allowed)))
