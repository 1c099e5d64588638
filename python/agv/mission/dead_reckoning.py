"""Dead-reckoning pose of the tracked base from its commanded track speeds, with map corrections.

Differential-drive kinematics (Siegwart & Nourbakhsh, Introduction to Autonomous Mobile Robots,
section 3.2), with the motors' first-order lag modelled so commanded and driven speeds agree.
The cell frame's z axis points down (docs/frames.md): a left track faster than the
right turns the robot right, which makes the heading grow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from agv.map.frames import wrap_angle

# one landmark-to-landmark stretch (>= 200 mm) measures the grip only roughly: with the nominal
# 5 % slip and light changes single measurements stray by up to ~0.1 (mission bench: a jump
# of 0.1 taken whole made the placement max 5.0 -> 7.9 mm); over 0.2 the grip itself changed
GRIP_JUMP = 0.2
ANCHORS = 8  # map corrections remembered


@dataclass
class Pose:
    """Position in the cell frame (mm) and heading (rad, from +x toward +y)."""

    x_mm: float
    y_mm: float
    heading_rad: float


class DeadReckoning:
    """Integrates the commanded track speeds; travelled_mm counts the path length driven."""

    def __init__(self, pose: Pose, top_speed_mm_s: float, track_width_mm: float, lag_s: float):
        self.pose = Pose(pose.x_mm, pose.y_mm, pose.heading_rad)
        self._top_speed_mm_s = top_speed_mm_s
        self._track_width_mm = track_width_mm
        self._lag_s = lag_s
        self._left_mm_s = 0.0
        self._right_mm_s = 0.0
        self.travelled_mm = 0.0
        self.grip = 1.0  # driven / commanded track speed, estimated from map landmarks
        # (travelled_mm, x_mm, y_mm) at the last few map corrections: a later fix measures the
        # grip over the stretch since one of them
        self.anchors: list[tuple[float, float, float]] = []

    def update(self, left_cmd: float, right_cmd: float, dt_s: float) -> None:
        """Advance by dt_s with the track commands in force during that time."""
        if dt_s <= 0.0:
            return
        blend = 1.0 - math.exp(-dt_s / self._lag_s) if self._lag_s > 0.0 else 1.0
        self._left_mm_s += blend * (left_cmd * self._top_speed_mm_s - self._left_mm_s)
        self._right_mm_s += blend * (right_cmd * self._top_speed_mm_s - self._right_mm_s)
        speed_mm_s = 0.5 * (self._left_mm_s + self._right_mm_s) * self.grip
        rate_rad_s = (self._left_mm_s - self._right_mm_s) * self.grip / self._track_width_mm
        mid_heading = self.pose.heading_rad + 0.5 * rate_rad_s * dt_s
        self.pose.x_mm += speed_mm_s * math.cos(mid_heading) * dt_s
        self.pose.y_mm += speed_mm_s * math.sin(mid_heading) * dt_s
        self.pose.heading_rad = wrap_angle(self.pose.heading_rad + rate_rad_s * dt_s)
        self.travelled_mm += speed_mm_s * dt_s

    def correct(self, x_mm: float, y_mm: float, heading_rad: float | None = None) -> None:
        """Snap the pose to a known map point (heading too when it is known)."""
        self.pose.x_mm = x_mm
        self.pose.y_mm = y_mm
        if heading_rad is not None:
            self.pose.heading_rad = wrap_angle(heading_rad)
        self.anchors = [*self.anchors[-(ANCHORS - 1) :], (self.travelled_mm, x_mm, y_mm)]

    def pull_toward(self, x_mm: float, y_mm: float, heading_rad: float, gain: float) -> None:
        """Move the pose the fraction gain of the way toward a map pose known to be near (the
        tape under the track centre while the line is centred): a soft correction, every tick."""
        self.pose.x_mm += gain * (x_mm - self.pose.x_mm)
        self.pose.y_mm += gain * (y_mm - self.pose.y_mm)
        self.pose.heading_rad += gain * wrap_angle(heading_rad - self.pose.heading_rad)

    @property
    def speed_mm_s(self) -> float:
        """Current modelled forward speed."""
        return 0.5 * (self._left_mm_s + self._right_mm_s) * self.grip

    def learn_grip(
        self,
        map_mm: float,
        driven_mm: float,
        weight: float,
        limits: tuple[float, float],
        jump: float = GRIP_JUMP,
    ) -> None:
        """Update the grip from a stretch of known true length (map) and estimate (driven).

        A running mean (`weight` per stretch) smooths the measurement's noise; a measurement
        more than `jump` from the estimate means the grip itself changed (another floor, a
        slipping track), and is taken whole."""
        if driven_mm <= 0.0:
            return
        measured = self.grip * map_mm / driven_mm
        gain = 1.0 if abs(measured - self.grip) > jump else weight
        self.grip += gain * (measured - self.grip)
        self.grip = min(max(self.grip, limits[0]), limits[1])
