"""Configuration of the JETANK arm: dimensions, joint limits, servo channels and motion limits.

Cited from Waveshare's SCSCtrl/TTLServo.py (github.com/waveshare/JETANK): link lengths 90 and
160 mm (linkageLenA, linkageLenB); servo counts 512 + (850 / 180) x degrees (servoInit = 512,
servoInputRange = 850, servoAngleRange = 180); servo 2 driven at angle + 90 with direction +1 and
servo 3 with direction -1 (xyInput); ids 1..5 (base, shoulder, elbow, gripper, camera tilt).
Everything else (shoulder position, gripper offsets, joint limits, speeds) is assumed until
measured; the defaults of the dimensions come from the C++ core (one source of numbers).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from arm import core_binding as _core

_CORE = _core.ArmGeometry()

#: Servo counts per radian: 850 counts per 180 degrees (TTLServo.py).
COUNTS_PER_RAD = 850.0 / math.pi


class ArmConfigError(ValueError):
    """The arm configuration is invalid; the message names the field and the value."""


@dataclass(frozen=True)
class JointLimits:
    """Closed interval of a joint angle, in radians."""

    min_rad: float
    max_rad: float

    def contains(self, angle_rad: float) -> bool:
        """True when the angle is inside the interval."""
        return self.min_rad <= angle_rad <= self.max_rad


def _limits(core: Any) -> JointLimits:
    return JointLimits(core.min_rad, core.max_rad)


@dataclass(frozen=True)
class ArmGeometry:
    """Dimensions [mm] (robot frame: origin on the floor between the tracks) and limits [rad]."""

    upper_arm_mm: float = _CORE.upper_arm_mm  # cited: TTLServo.py linkageLenA = 90
    forearm_mm: float = _CORE.forearm_mm  # cited: TTLServo.py linkageLenB = 160
    gripper_offset_mm: float = _CORE.gripper_offset_mm  # assumed 0: along the forearm
    gripper_normal_mm: float = _CORE.gripper_normal_mm  # assumed 0: normal to the forearm
    base_x_mm: float = _CORE.base_x_mm  # assumed 45: yaw axis ahead of the robot origin
    base_y_mm: float = _CORE.base_y_mm  # assumed 0: on the centre line
    shoulder_height_mm: float = _CORE.shoulder_height_mm  # assumed 115 above the floor
    shoulder_offset_mm: float = _CORE.shoulder_offset_mm  # assumed 0 from the yaw axis
    yaw: JointLimits = _limits(_CORE.yaw)  # assumed +-90 deg
    shoulder: JointLimits = _limits(_CORE.shoulder)  # assumed 0..180 deg (elevation)
    elbow: JointLimits = _limits(_CORE.elbow)  # assumed -160..+15 deg (relative)

    def to_core(self) -> Any:
        """The same geometry as an agv._core.ArmGeometry."""
        core = _core.ArmGeometry()
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, JointLimits):
                value = _core.JointLimits(
                    _number(value.min_rad, f.name), _number(value.max_rad, f.name)
                )
            elif f.name in ("yaw", "shoulder", "elbow"):
                raise TypeError(f"ArmGeometry.{f.name} = {value!r} must be a JointLimits")
            else:
                value = _number(value, f.name)
            setattr(core, f.name, value)
        return core


def _number(value: Any, name: str) -> float:
    """value as a float; TypeError naming the field for anything but an int or a float."""
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise TypeError(f"ArmGeometry.{name} = {value!r} must be a number")
    return float(value)


@dataclass(frozen=True)
class ServoChannel:
    """A bus servo: count = center_count + direction x COUNTS_PER_RAD x (angle - at_center)."""

    servo_id: int
    direction: int  # +1 or -1: the sign of d(count) / d(angle)
    angle_at_center_rad: float  # joint angle at center_count
    center_count: int = 512  # cited: TTLServo.py servoInit
    min_count: int = 0  # SC15: 10-bit position range
    max_count: int = 1023


@dataclass(frozen=True)
class JointMotionLimits:
    """Per-joint limits of a joint trajectory (ruckig)."""

    max_velocity_rad_s: float
    max_acceleration_rad_s2: float
    max_jerk_rad_s3: float


def _default_motion() -> tuple[JointMotionLimits, ...]:
    # Assumed: well below the SC15's no-load speed (about 0.2 s per 60 deg), smooth for a load.
    return tuple(JointMotionLimits(1.5, 4.0, 20.0) for _ in ARM_JOINTS)


#: Joint order of arm trajectories: yaw, shoulder, elbow (radians) and the gripper (radians).
ARM_JOINTS: tuple[str, ...] = ("yaw", "shoulder", "elbow", "gripper")


@dataclass(frozen=True)
class ArmConfig:
    """The whole arm: geometry, the servo of each joint, gripper angles, motion limits."""

    geometry: ArmGeometry = field(default_factory=ArmGeometry)
    # Derived from TTLServo.py xyInput/planeLinkageReverse (unverified on a robot): servo 2 gets
    # 512 + k (angleGenA + 90) with angleGenA = -shoulder, so at count 512 the upper arm is
    # vertical and the count falls as it rises; servo 3 gets 512 + k angleGenB (two direction
    # flips cancel) with angleGenB = interior elbow angle - 90 = elbow + 90 deg.
    yaw_servo: ServoChannel = ServoChannel(1, +1, 0.0)  # direction assumed
    shoulder_servo: ServoChannel = ServoChannel(2, -1, math.pi / 2)
    elbow_servo: ServoChannel = ServoChannel(3, +1, -math.pi / 2)
    gripper_servo: ServoChannel = ServoChannel(4, +1, 0.0)  # assumed
    camera_servo: ServoChannel = ServoChannel(5, +1, 0.0)  # assumed
    gripper_open_rad: float = math.radians(-40.0)  # assumed
    gripper_closed_rad: float = math.radians(10.0)  # assumed
    motion: tuple[JointMotionLimits, ...] = field(default_factory=_default_motion)
    keep_out_x_mm: float = 110.0  # assumed: targets behind this x would be over the chassis
    # The demo's line-following pose (selection_robot.ipynb: servo 1 at 5 deg dir -1, servos 2
    # and 3 at 50 deg dir -1) in this file's joint angles: yaw, shoulder, elbow.
    stow_rad: tuple[float, float, float] = (
        math.radians(-5.0),
        math.radians(140.0),
        math.radians(-140.0),
    )

    def servo_channels(self) -> dict[str, ServoChannel]:
        """The servo of each trajectory joint, by joint name (ARM_JOINTS order)."""
        return {
            "yaw": self.yaw_servo,
            "shoulder": self.shoulder_servo,
            "elbow": self.elbow_servo,
            "gripper": self.gripper_servo,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ArmConfig:
        """Build a config from nested plain data (a YAML section); unknown keys are errors."""
        return _from_dict(cls, data, "arm")


def _from_dict(kind: Any, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise ArmConfigError(f"{where} = {data!r} must be a mapping")
    known = {f.name: f for f in dataclasses.fields(kind)}
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise ArmConfigError(f"{where}.{key} is not a field of {kind.__name__}")
        values[key] = _convert(known[key], value, f"{where}.{key}")
    return kind(**values)


def _convert(f: dataclasses.Field[Any], value: Any, where: str) -> Any:
    nested = {
        "geometry": ArmGeometry,
        "yaw": JointLimits,
        "shoulder": JointLimits,
        "elbow": JointLimits,
    }
    if f.name.endswith("_servo"):
        return _from_dict(ServoChannel, value, where)
    if f.name == "motion":
        if not isinstance(value, list | tuple):
            raise ArmConfigError(f"{where} = {value!r} must be a list of joint limits")
        return tuple(_from_dict(JointMotionLimits, v, f"{where}[{i}]") for i, v in enumerate(value))
    if f.name == "stow_rad":
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise ArmConfigError(f"{where} = {value!r} must be [yaw, shoulder, elbow] in rad")
        return tuple(float(v) for v in value)
    if f.name in nested and isinstance(value, dict):
        return _from_dict(nested[f.name], value, where)
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise ArmConfigError(f"{where} = {value!r} must be a number")
    if f.type == "int":
        if value != int(value):
            raise ArmConfigError(f"{where} = {value!r} must be an integer")
        return int(value)
    return float(value)
