"""A visual fix of the robot's pose at a tape end, from one onboard frame and the camera model.

Method: the frame is resampled onto a top view of the floor ahead (inverse perspective mapping,
H. Mallot et al., Biological Cybernetics 64, 1991) through the known camera model; there the
tape's two edges are located per row at the gradient's peak with a parabola (sub-pixel, as in
Canny's detector) and fitted by one straight line (lateral offset and heading), and its square
end is where, past the last edge row, the tape's grey crosses halfway to the floor's just beyond.
Everything is measured on the logarithm of the grey level: light multiplies, so a shadow, a spot
or an exposure step only adds to it and leaves the tape's contrast to the floor as it is.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from agv.map.frames import wrap_angle

TOP_MM_PER_PX = 0.5
FORWARD_MM = (74.0, 200.0)  # the top view's near and far edge ahead of the track centre
LATERAL_MM = 36.0  # the top view spans this much to either side of the robot's axis
ROW_BLOCK = 2  # top-view rows averaged into one edge measurement (1 mm)
WIDTH_TOLERANCE_MM = 3.5  # an edge pair this far from the tape's width is not the tape
MIN_EDGE_LOG = 0.04  # least log-grey gradient per top-view pixel at an edge (3 % per 0.5 mm)
MIN_ROWS = 8  # edge rows (8 mm of tape) needed for the line
FIT_RESIDUAL_MM = 0.8  # rows farther than this from the line are dropped while fitting
END_MARGIN_MM = 1.5  # edge rows this close to the end are left out of the line
RUN_GAP_MM = 3.0  # edge rows further apart than this are no longer one run of tape
MIN_END_STEP_LOG = 0.5  # the floor past the end is at least this much lighter (log) than tape


class CameraModel(Protocol):
    """The onboard camera as the visual fix needs it: floor points in the robot frame (N x 2,
    mm) to pixels (N x 2)."""

    @property
    def width(self) -> int:
        """Image width in pixels."""

    @property
    def height(self) -> int:
        """Image height in pixels."""

    def project(self, points_robot_mm: np.ndarray) -> np.ndarray:
        """Pixels of robot-frame floor points."""


class NoFixError(ValueError):
    """The frame does not show the tape end well enough for a fix; the message says why."""


@dataclass(frozen=True)
class TapeView:
    """The tape end as measured in the robot frame: how far ahead its end lies, where its centre
    line crosses the robot's y axis (left > 0), the line's angle (from x toward y), the RMS
    distance of the edge rows from the fitted line, their number and their mean distance ahead."""

    end_ahead_mm: float
    lateral_mm: float
    angle_rad: float
    residual_mm: float
    rows: int
    rows_at_mm: float

    @property
    def seen_mm(self) -> float:
        """How much of the tape's length the view showed before its end."""
        return self.end_ahead_mm - FORWARD_MM[0]

    def with_angle(self, angle_rad: float) -> TapeView:
        """The same view with the line turned to angle_rad about the rows' middle (when the
        rows are too few to say the angle well, another source's angle)."""
        at_mm = self.lateral_mm + math.tan(self.angle_rad) * self.rows_at_mm
        lateral = at_mm - math.tan(angle_rad) * self.rows_at_mm
        return dataclasses.replace(self, lateral_mm=lateral, angle_rad=angle_rad)


@dataclass(frozen=True)
class PoseFix:
    """A pose in the cell frame from a TapeView and the tape end's map pose."""

    x_mm: float
    y_mm: float
    heading_rad: float
    view: TapeView


class TapeEndFixer:
    """Measures the tape end in onboard frames; the top view's sampling maps are made once."""

    def __init__(self, camera: CameraModel, tape_width_mm: float) -> None:
        if not (math.isfinite(tape_width_mm) and tape_width_mm > 2 * WIDTH_TOLERANCE_MM):
            raise ValueError(f"tape_width_mm={tape_width_mm!r} is too narrow for a visual fix")
        self.tape_width_mm = tape_width_mm
        self.forward_mm = np.arange(FORWARD_MM[0], FORWARD_MM[1], TOP_MM_PER_PX)
        self.lateral_mm = np.arange(-LATERAL_MM, LATERAL_MM + 1e-9, TOP_MM_PER_PX)
        fx, ly = np.meshgrid(self.forward_mm, self.lateral_mm, indexing="ij")
        px = camera.project(np.stack([fx.ravel(), ly.ravel()], axis=1))
        self._map_u = px[:, 0].reshape(fx.shape).astype(np.float32)
        self._map_v = px[:, 1].reshape(fx.shape).astype(np.float32)
        inside = (
            (self._map_u >= 0) & (self._map_u <= camera.width - 1)
            & (self._map_v >= 0) & (self._map_v <= camera.height - 1)
        )  # fmt: skip
        self._rows_inside: np.ndarray = np.asarray(inside.all(axis=1), dtype=bool)

    def top_view_log(self, image_bgr: np.ndarray) -> np.ndarray:
        """The log grey level on the top-view grid (rows: ahead, columns: lateral, right to
        left), lightly smoothed."""
        grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
        top = cv2.remap(grey, self._map_u, self._map_v, cv2.INTER_LINEAR).astype(np.float32)
        smooth = cv2.GaussianBlur(top, (5, 5), 1.0)
        return np.log(np.maximum(smooth, 1.0))

    def measure(self, image_bgr: np.ndarray) -> TapeView:
        """The tape end in the robot frame; NoFixError when the frame does not show it."""
        log = self.top_view_log(image_bgr)
        rows_x, centres = self._edge_rows(log)
        if len(rows_x) < MIN_ROWS:
            raise NoFixError(f"tape edges found in {len(rows_x)} rows (need {MIN_ROWS})")
        a, b, residual, used = _fit_line(rows_x, centres)
        if used < MIN_ROWS:
            raise NoFixError(f"only {used} edge rows agree on one line (need {MIN_ROWS})")
        last_mm = _run_end_mm(rows_x[np.abs(centres - (a + b * rows_x)) < FIT_RESIDUAL_MM])
        end_mm = self._end_near(log, a, b, last_mm)
        # the end's corners blur into the last rows' edges: the line again without them
        before_end = rows_x < end_mm - END_MARGIN_MM
        if before_end.sum() >= MIN_ROWS:
            rows_x, centres = rows_x[before_end], centres[before_end]
            a, b, residual, used = _fit_line(rows_x, centres)
            end_mm = self._end_near(log, a, b, last_mm)
        return TapeView(end_mm, a, math.atan(b), residual, used, float(np.mean(rows_x)))

    def _edge_rows(self, log: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per block of rows, the centre (lateral mm) of the one dark band of the tape's width."""
        step = TOP_MM_PER_PX
        n_blocks = log.shape[0] // ROW_BLOCK
        blocks = log[: n_blocks * ROW_BLOCK].reshape(n_blocks, ROW_BLOCK, -1).mean(axis=1)
        inside = self._rows_inside[: n_blocks * ROW_BLOCK].reshape(n_blocks, ROW_BLOCK).all(axis=1)
        grad = np.zeros_like(blocks)
        grad[:, 1:-1] = 0.5 * (blocks[:, 2:] - blocks[:, :-2])
        w_px = self.tape_width_mm / step
        lo, hi = int(w_px - WIDTH_TOLERANCE_MM / step), int(w_px + WIDTH_TOLERANCE_MM / step) + 1
        cols = grad.shape[1]
        falls = -grad[:, : cols - hi]  # the dark band starts (grey falls)
        windows = np.lib.stride_tricks.sliding_window_view(grad[:, lo:], hi - lo, axis=1)
        rises = windows[:, : cols - hi].max(axis=2)  # ... and ends within the width's tolerance
        score = np.minimum(falls, rises)
        start = np.argmax(score, axis=1)
        strength = score[np.arange(n_blocks), start]
        x_mm, c_mm = [], []
        for i in np.flatnonzero(inside & (strength > MIN_EDGE_LOG)):
            s = int(start[i])
            e = s + lo + int(np.argmax(grad[i, s + lo : s + hi]))
            left, right = _peak(-grad[i], s), _peak(grad[i], e)
            if abs((right - left) * step - self.tape_width_mm) > WIDTH_TOLERANCE_MM:
                continue
            x_mm.append(self.forward_mm[0] + (i * ROW_BLOCK + 0.5 * (ROW_BLOCK - 1)) * step)
            c_mm.append(self.lateral_mm[0] + 0.5 * (left + right) * step)
        return np.asarray(x_mm), np.asarray(c_mm)

    def _end_near(self, log: np.ndarray, a: float, b: float, last_mm: float) -> float:
        """Where the tape ends along the line y = a + b x near its last edge row: the centre
        strip's grey crosses halfway (linear) from the tape's just before to the floor's just
        after, both measured there, in the same light (a shadow's edge across the tape end
        leaves them both to one side)."""
        step = TOP_MM_PER_PX
        d = self.lateral_mm[None, :] - (a + b * self.forward_mm)[:, None]
        centre = _masked_mean(log, np.abs(d) <= 0.3 * self.tape_width_mm)
        i = int(round((last_mm - self.forward_mm[0]) / step))
        tape = centre[max(0, i - int(8.0 / step)) : max(0, i - int(1.0 / step))]
        floor = centre[i + int(2.5 / step) : i + int(6.0 / step)]
        if len(floor) < int(3.0 / step) or len(tape) == 0:
            raise NoFixError("the tape's end is not in view")
        t, f = float(np.median(tape)), float(np.median(floor))
        if f - t < MIN_END_STEP_LOG:
            raise NoFixError(f"no step up at the tape's end (log {f - t:.2f})")
        cross = math.log(0.5 * (math.exp(t) + math.exp(f)))
        for r in range(max(1, i - int(3.0 / step)), i + int(3.0 / step)):
            if centre[r] > cross >= centre[r - 1]:
                frac = (cross - centre[r - 1]) / (centre[r] - centre[r - 1])
                return float(self.forward_mm[0] + (r - 1 + frac) * step)
        raise NoFixError("the tape's end is not where its edges stop")


def fix_pose(view: TapeView, end_mm: tuple[float, float], end_heading_rad: float) -> PoseFix:
    """The robot's cell pose from a TapeView of the tape end at end_mm, the tape arriving there
    with heading end_heading_rad (the robot's left is at heading - pi/2: docs/frames.md)."""
    heading = wrap_angle(end_heading_rad + view.angle_rad)
    c, s = math.cos(heading), math.sin(heading)
    ex = view.end_ahead_mm
    ey = view.lateral_mm + math.tan(view.angle_rad) * ex
    x_mm = end_mm[0] - ex * c - ey * s
    y_mm = end_mm[1] - ex * s + ey * c
    return PoseFix(x_mm, y_mm, heading, view)


def _run_end_mm(rows_x: np.ndarray) -> float:
    """The last row of the first unbroken run of edge rows (gaps up to RUN_GAP_MM)."""
    x = np.sort(rows_x)
    breaks = np.flatnonzero(np.diff(x) > RUN_GAP_MM)
    return float(x[breaks[0]] if len(breaks) else x[-1])


def _fit_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, int]:
    """y = a + b x by least squares, rows farther than FIT_RESIDUAL_MM dropped (three rounds from
    a median start); returns a, b, the RMS residual of the rows kept and their number."""
    keep = np.abs(y - np.median(y)) < 4.0
    a = b = 0.0
    for _ in range(3):
        if keep.sum() < 2:
            return 0.0, 0.0, math.inf, 0
        b, a = np.polyfit(x[keep], y[keep], 1)
        keep = np.abs(y - (a + b * x)) < FIT_RESIDUAL_MM
    if keep.sum() < 2:
        return 0.0, 0.0, math.inf, 0
    res = y[keep] - (a + b * x[keep])
    return float(a), float(b), float(np.sqrt(np.mean(res * res))), int(keep.sum())


def _peak(values: np.ndarray, i: int) -> float:
    """The sub-pixel position of the peak at index i (a parabola through i-1, i, i+1)."""
    if i <= 0 or i >= len(values) - 1:
        return float(i)
    before, at, after = float(values[i - 1]), float(values[i]), float(values[i + 1])
    denom = before - 2.0 * at + after
    return float(i) if denom >= 0.0 else i + 0.5 * (before - after) / denom


def _masked_mean(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each row's mean over the masked columns (NaN where none)."""
    counts = mask.sum(axis=1)
    sums = np.where(mask, values, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
