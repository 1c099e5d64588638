"""The JETANK arm on its Feetech servo bus: joint trajectories streamed as SYNC_WRITE goals,
joint positions read back, gripper and camera tilt (servo ids and mapping from arm.geometry)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np
import numpy.typing as npt

from arm.geometry import ARM_JOINTS, ArmConfig
from arm.scservo import ScsBus
from arm.servo_mapping import angle_to_count, count_to_angle, joints_to_counts


class TrajectoryLike(Protocol):
    """Joint positions sampled every dt_s; columns in ARM_JOINTS order (3 or 4 of them)."""

    @property
    def dt_s(self) -> float:
        """Sample period, in s."""

    @property
    def positions_rad(self) -> npt.NDArray[np.float64]:
        """Shape (samples, joints)."""


class ServoArm:
    """Drives the arm's servos over an ScsBus (pyserial port or arm.fake_serial.FakeSerialPort)."""

    def __init__(
        self,
        bus: ScsBus,
        config: ArmConfig | None = None,
        sleep: Callable[[float], None] = time.sleep,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.config = config or ArmConfig()
        self._channels = self.config.servo_channels()
        self._sleep = sleep
        self._monotonic = monotonic

    def follow(self, trajectory: TrajectoryLike) -> None:
        """Stream every sample at its time; checks all samples against servo ranges first."""
        samples = np.asarray(trajectory.positions_rad, dtype=np.float64)
        counts = [joints_to_counts(self._channels, row) for row in samples]  # raises before moving
        step_ms = max(0, round(trajectory.dt_s * 1000.0))
        start = self._monotonic()
        for i, goal in enumerate(counts):
            delay = start + i * trajectory.dt_s - self._monotonic()
            if delay > 0.0:
                self._sleep(delay)
            self.bus.sync_write_positions(goal, time_ms=step_ms)

    def joint_positions_rad(self) -> tuple[float, float, float]:
        """Present (yaw, shoulder, elbow) read from the servos."""
        names = ARM_JOINTS[:3]
        angles = [
            count_to_angle(self._channels[n], self.bus.read_position(self._channels[n].servo_id))
            for n in names
        ]
        return (angles[0], angles[1], angles[2])

    def set_gripper(self, closed: bool, time_ms: int = 300) -> None:
        """Close (hold) or open (release) the gripper."""
        angle = self.config.gripper_closed_rad if closed else self.config.gripper_open_rad
        channel = self.config.gripper_servo
        self.bus.write_position(channel.servo_id, angle_to_count(channel, angle), time_ms)

    def set_camera_tilt(self, angle_rad: float, time_ms: int = 300) -> None:
        """Tilt the onboard camera (servo 5)."""
        channel = self.config.camera_servo
        self.bus.write_position(channel.servo_id, angle_to_count(channel, angle_rad), time_ms)

    def relax(self) -> None:
        """Release the torque of every arm servo (a safe stop)."""
        for channel in (*self._channels.values(), self.config.camera_servo):
            self.bus.set_torque(channel.servo_id, False)
