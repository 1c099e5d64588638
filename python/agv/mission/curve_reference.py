"""What the camera reads on a curved path and the turn rate it needs: look-ahead geometry of
pure pursuit (Coulter 1992, CMU-RI-TR-92-01) applied to the leg's known polyline.

On a curve the tape ahead lies to one side even when the track centre is exactly on it: the line
centroid reads an error of lateral(s + lookahead) / lateral_mm_per_error, and holding the curve
needs a turn rate of speed x curvature(s). A follower that steers on the raw error toward zero
cuts inside the curve; one that steers on the error minus this reference, plus the turn rate as
a feed-forward, stays on the tape (on straights both terms are zero).
"""

from __future__ import annotations

import math

import numpy as np

_GRID_MM = 1.0  # arc-length step of the precomputed tables
_SPAN_MM = 2.5  # half-width of the central difference that gives the curvature
# a vertex that turns the polyline by more than this is a turn in place at a junction, not a
# rounded corner: the follower never drives it, so the reference neither looks nor turns past it
_TURN_IN_PLACE_RAD = math.radians(20.0)


class CurveReference:
    """Expected line error and path curvature along one leg's polyline, by arc position."""

    def __init__(
        self, polyline_mm: np.ndarray, lookahead_mm: float, lateral_mm_per_error: float
    ) -> None:
        if not (lookahead_mm > 0.0 and lateral_mm_per_error > 0.0):
            raise ValueError(
                f"lookahead_mm = {lookahead_mm!r} and lateral_mm_per_error = "
                f"{lateral_mm_per_error!r} must both be > 0"
            )
        points = np.asarray(polyline_mm, dtype=np.float64)
        points = points[np.r_[True, np.hypot(*np.diff(points, axis=0).T) > 1e-9]]
        if len(points) < 2:
            raise ValueError(f"a curve reference needs a polyline of >= 2 points, got {points!r}")
        self._points = points
        d = np.diff(points, axis=0)
        seg_mm = np.hypot(d[:, 0], d[:, 1])
        self._vertex_s_mm = np.r_[0.0, np.cumsum(seg_mm)]
        self.length_mm = float(self._vertex_s_mm[-1])
        self._s_mm = np.arange(0.0, self.length_mm + _GRID_MM, _GRID_MM)
        self._error = np.zeros_like(self._s_mm)
        self._curvature = np.zeros_like(self._s_mm)
        heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        sharp = np.flatnonzero(np.abs(np.diff(heading)) > _TURN_IN_PLACE_RAD) + 1
        first = np.r_[0, sharp]
        last = np.r_[sharp, len(seg_mm)]
        for a, b in zip(first, last, strict=True):  # segments a..b-1 between turns in place
            knots = _heading_knots(self._vertex_s_mm[a : b + 1], heading[a:b])
            self._fill_stretch(knots, lookahead_mm, lateral_mm_per_error)

    def expected_error(self, s_mm: float) -> float:
        """The line error (in [-1, 1] units, > 0: right) seen from the tape at arc position s_mm."""
        return float(np.interp(s_mm, self._s_mm, self._error))

    def curvature_per_mm(self, s_mm: float) -> float:
        """The path's signed curvature at s_mm (> 0: the heading grows, a right turn), in 1/mm."""
        return float(np.interp(s_mm, self._s_mm, self._curvature))

    def _fill_stretch(
        self, knots: tuple[np.ndarray, np.ndarray], ahead_mm: float, mm_per_error: float
    ) -> None:
        """Fill the tables over one stretch between turns in place from its heading knots
        (arc positions, headings); nothing looks past the stretch's end."""
        knot_s_mm, knot_heading = knots
        lo, hi = float(knot_s_mm[0]), float(knot_s_mm[-1])
        rows = (self._s_mm >= lo) & (self._s_mm <= hi)
        s = self._s_mm[rows]
        h = np.interp(s, knot_s_mm, knot_heading)
        delta = self._point_mm(np.minimum(s + ahead_mm, hi)) - self._point_mm(s)
        self._error[rows] = (-np.sin(h) * delta[:, 0] + np.cos(h) * delta[:, 1]) / mm_per_error
        s_ahead, s_behind = np.minimum(s + _SPAN_MM, hi), np.maximum(s - _SPAN_MM, lo)
        turn_rad = np.interp(s_ahead, knot_s_mm, knot_heading) - np.interp(
            s_behind, knot_s_mm, knot_heading
        )
        self._curvature[rows] = turn_rad / np.maximum(s_ahead - s_behind, 1e-9)

    def _point_mm(self, s_mm: np.ndarray) -> np.ndarray:
        """Points of the polyline at arc positions s_mm, N x 2."""
        x = np.interp(s_mm, self._vertex_s_mm, self._points[:, 0])
        y = np.interp(s_mm, self._vertex_s_mm, self._points[:, 1])
        return np.stack([x, y], axis=1)


def _heading_knots(vertex_s_mm: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots of the tangent heading along a stretch of segments: constant along each segment,
    blending into the next over half the shorter of the two at each vertex (a finely sampled
    arc turns evenly; a long straight keeps its heading up to the arc's first vertex)."""
    seg_mm = np.diff(vertex_s_mm)
    inner_s_mm = vertex_s_mm[1:-1]
    blend_mm = 0.5 * np.minimum(seg_mm[:-1], seg_mm[1:])
    s_mm = np.r_[vertex_s_mm[0], np.ravel(np.c_[inner_s_mm - blend_mm, inner_s_mm + blend_mm])]
    knot_heading = np.r_[heading[0], np.ravel(np.c_[heading[:-1], heading[1:]])]
    return np.r_[s_mm, vertex_s_mm[-1]], np.r_[knot_heading, heading[-1]]
