"""Cell frame <-> robot frame: robot x forward, y left, z up; headings wrapped to (-pi, pi].

The cell frame's z points down, so the robot's left (+y) lies at heading - pi/2 in the cell.
The one place of both transforms and of the angle wrapping, for the mission, the sim and the map.
"""

from __future__ import annotations

import math
from typing import Protocol


class PoseLike(Protocol):
    """A robot pose in the cell frame: the dead reckoning's estimate or the sim's truth."""

    @property
    def x_mm(self) -> float:
        """Position along the cell's x."""

    @property
    def y_mm(self) -> float:
        """Position along the cell's y."""

    @property
    def heading_rad(self) -> float:
        """Heading from +x toward +y."""


def wrap_angle(angle_rad: float) -> float:
    """The angle in (-pi, pi]."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def cell_to_robot(x_mm: float, y_mm: float, pose: PoseLike) -> tuple[float, float]:
    """A floor point in the cell frame expressed in the robot frame (x forward, y left)."""
    dx, dy = x_mm - pose.x_mm, y_mm - pose.y_mm
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return dx * c + dy * s, dx * s - dy * c


def robot_to_cell(x_mm: float, y_mm: float, pose: PoseLike) -> tuple[float, float]:
    """A floor point in the robot frame expressed in the cell frame."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return pose.x_mm + x_mm * c + y_mm * s, pose.y_mm + x_mm * s - y_mm * c
