"""One robot's place in a SimWorld: its state and random streams, and the handle world.robot(i)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from agv.sim.kinematics import DriveState, Pose
from agv.sim.onboard_render import OnboardRenderer

if TYPE_CHECKING:
    from agv.sim.world import PlacedObject, SimWorld

ROBOT_SEED_KEY = 1000  # robots after the first draw from SeedSequence(seed, (KEY, index, part))


@dataclass
class RobotSlot:
    """One robot of the cell: drive state, wheel commands, its own random streams and camera."""

    state: DriveState
    drive_rng: np.random.Generator
    place_rng: np.random.Generator
    onboard: OnboardRenderer
    cmd: tuple[float, float] = (0.0, 0.0)
    render_lock: threading.Lock = field(default_factory=threading.Lock)


def robot_seed(seed: int, index: int, part: int) -> np.random.SeedSequence:
    """The seed of one random stream of robot index >= 1 (0: drive, 1: placement, 2: camera)."""
    return np.random.SeedSequence(seed, spawn_key=(ROBOT_SEED_KEY, index, part))


class WorldRobot:
    """One robot of a SimWorld: its pose, wheels, tracks and onboard camera."""

    def __init__(self, world: SimWorld, index: int) -> None:
        self.world = world
        self.index = index

    @property
    def pose(self) -> Pose:
        """The robot's pose (x_mm, y_mm, heading_rad) in the cell frame."""
        return self.world._pose_of(self.index)

    @property
    def track_speeds_mm_s(self) -> tuple[float, float]:
        """Actual (lagged) left and right track speeds."""
        return self.world._track_speeds(self.index)

    @property
    def wheel_commands(self) -> tuple[float, float]:
        """The left and right wheel commands in force now."""
        return self.world._robots[self.index].cmd

    def set_wheels(self, left: float, right: float) -> None:
        """Set the wheel commands, each in [-1, 1] (ValueError otherwise)."""
        self.world._set_wheels(self.index, left, right)

    def set_pose(self, x_mm: float, y_mm: float, heading_rad: float) -> None:
        """Teleport the robot; track speeds are zeroed."""
        self.world._set_pose(self.index, x_mm, y_mm, heading_rad)

    def path_offset_mm(self) -> float:
        """Signed distance from the robot centre to the nearest tape centre line (+: tape left)."""
        return self.world._path_offset(self.index)

    def render_onboard(self) -> np.ndarray:
        """The robot's onboard frame (300 x 300 x 3 BGR), the other robots in it."""
        return self.world._render_onboard(self.index)

    def place_object(self, x_mm: float, y_mm: float) -> PlacedObject:
        """The robot's arm releases an object aimed at (x, y) in the cell frame."""
        return self.world.place_object(x_mm, y_mm, self.index)
