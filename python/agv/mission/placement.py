"""Placing the object: reach check and creep distance, IK targets, ruckig joint trajectories.

The drop point arrives in the robot frame (converted with the robot's pose at the terminal);
arm.kinematics (C++ IK) gives the joints, arm.trajectory (ruckig) the motion between them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from agv.config import PlacementConfig
from agv.hardware.interface import Arm
from arm.geometry import ArmConfig
from arm.kinematics import ArmKinematics, JointAngles, UnreachableError
from arm.trajectory import JointTrajectory, TrajectoryError, plan_joint_trajectory

JOINT_NAMES = ("yaw", "shoulder", "elbow")


def _no_pause() -> None:
    """The default safe point: nothing holds the arm."""


class PlacementError(RuntimeError):
    """The drop point cannot be reached (even after creeping) or the arm cannot get there."""


class ArmPlanner:
    """IK and joint trajectories of the arm for picking at the source and placing at a point."""

    def __init__(self, arm_config: ArmConfig, config: PlacementConfig) -> None:
        self.arm_config = arm_config
        self.kinematics = ArmKinematics(arm_config.geometry)
        self.config = config
        self.home_rad = self.solve(config.home_x_mm, 0.0, config.home_height_mm)
        self.pick_rad = self.solve(config.pick_x_mm, 0.0, config.release_height_mm)

    def forward_mm(self, joints_rad: Sequence[float]) -> tuple[float, float, float]:
        """Gripping point in the robot frame for (yaw, shoulder, elbow)."""
        return self.kinematics.forward(JointAngles(*(float(v) for v in joints_rad[:3])))

    def solve(self, x_mm: float, y_mm: float, z_mm: float) -> tuple[float, float, float]:
        """Joints that put the gripping point at (x, y, z) in the robot frame, or PlacementError."""
        try:
            return self.kinematics.inverse((x_mm, y_mm, z_mm), elbow="any").as_tuple()
        except UnreachableError as error:
            raise PlacementError(f"arm cannot place there: {error}") from error

    def trajectory(self, start: Sequence[float], goal: Sequence[float]) -> JointTrajectory:
        """A time-synchronised jerk-limited trajectory from start to goal, at rest at both."""
        geometry = self.arm_config.geometry
        try:
            return plan_joint_trajectory(
                list(start)[:3],
                list(goal)[:3],
                self.arm_config.motion[:3],
                dt_s=self.config.trajectory_dt_s,
                position_limits=(geometry.yaw, geometry.shoulder, geometry.elbow),
                joint_names=JOINT_NAMES,
            )
        except TrajectoryError as error:
            raise PlacementError(f"arm trajectory: {error}") from error

    def move(self, arm: Arm, goal: Sequence[float]) -> None:
        """Move the arm from where it is to goal."""
        arm.follow(self.trajectory(arm.joint_positions_rad(), goal))

    def pick(self, arm: Arm, pause: Callable[[], None] = _no_pause) -> None:
        """Take the object at the source: open, reach down, close the gripper, lift to home.
        `pause` is called before each step, with the arm at rest (the operator's pause holds
        there; it may raise to end the job)."""
        pause()
        arm.set_gripper(False)
        pause()
        self.move(arm, self.pick_rad)
        pause()
        arm.set_gripper(True)
        pause()
        self.move(arm, self.home_rad)

    def place(
        self, arm: Arm, x_mm: float, y_mm: float, pause: Callable[[], None] = _no_pause
    ) -> None:
        """Place at (x, y) on the floor (robot frame): above, down, release, up, home; `pause`
        is called before each step, as in pick (all targets are solved before the first)."""
        above = self.solve(x_mm, y_mm, self.config.carry_height_mm)
        down = self.solve(x_mm, y_mm, self.config.release_height_mm)
        pause()
        self.move(arm, above)
        pause()
        self.move(arm, down)
        pause()
        arm.set_gripper(False)
        pause()
        self.move(arm, above)
        pause()
        self.move(arm, self.home_rad)

    def refuse_if_out_of_reach(self, x_mm: float, y_mm: float, crept_mm: float) -> None:
        """After a creep of crept_mm (the most allowed): PlacementError naming the miss when
        (x, y) still needs more than the reach margin (within it the IK has the last word)."""
        more_mm = self.creep_wanted_mm(x_mm, y_mm)
        if abs(more_mm) > self.config.reach_margin_mm:
            raise PlacementError(
                f"drop point out of reach: still {more_mm:+.0f} mm short at ({x_mm:.0f}, "
                f"{y_mm:.0f}) mm in the robot frame after creeping {crept_mm:+.0f} mm "
                f"(creep_max_mm = {self.config.creep_max_mm:.0f}); object kept"
            )

    def creep_wanted_mm(self, x_mm: float, y_mm: float) -> float:
        """Signed drive along the robot's x (forward > 0) that brings (x, y) into reach, however
        long; PlacementError when no drive along the path can (too far to the side)."""
        cfg = self.config
        try:
            creep = max(
                (
                    self.kinematics.creep_to_reach_mm(
                        (x_mm, y_mm, z_mm), cfg.reach_margin_mm, self.arm_config.keep_out_x_mm
                    )
                    for z_mm in (cfg.release_height_mm, cfg.carry_height_mm)
                ),
                key=abs,
            )
        except UnreachableError as error:
            raise PlacementError(f"drop point out of reach from the path: {error}") from error
        return creep
