"""Typed configuration of the simulated cell: drive, camera effects, remote camera, clock."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from agv.ranges import ConfigError, Range, Rule, check_fields
from agv.sim.cameras import FisheyeCamera, RemoteCameraSpec
from agv.sim.lighting import Lighting

POSITIVE = Range(0.0, lo_open=True)
AT_LEAST_0 = Range(0.0)
FINITE = Range()
FRACTION = Range(0.0, 1.0)
IMAGE_SIDE_PX = Range(1.0, 8192.0)
ANGLE_RAD = Range(-math.pi, math.pi)


@dataclass(frozen=True)
class ConditionName:
    """Empty, or the name of one of agv.sim.light_conditions' conditions."""

    def accepts(self, value: object) -> bool:
        """True for "" or a known condition's name."""
        return value == "" or value in _condition_names()

    def needs(self) -> str:
        """The rule as an error message says it."""
        return "empty or one of " + ", ".join(_condition_names())

    def shown(self) -> str:
        """The rule as the table prints it."""
        return "empty or a name in `agv.sim.light_conditions`"

    def probes(self) -> list[float]:
        """No numeric probes."""
        return []


def _condition_names() -> list[str]:
    """The named light conditions (imported here: that module builds on this one)."""
    from agv.sim.light_conditions import CONDITIONS

    return list(CONDITIONS)


# The rule of every value of the simulated cell, by its key under `sim.` (tuples: each element)
SIM_RULES: dict[str, Rule] = {
    "physics_dt_s": Range(0.0, 0.05, lo_open=True),
    "floor_px_per_mm": Range(0.0, 10.0, lo_open=True),
    "remote_px_per_mm": Range(0.0, 10.0, lo_open=True),
    "placement_error_mm": AT_LEAST_0,
    "object_size_mm": POSITIVE,
    "lights_mm": FINITE,
    "light_condition": ConditionName(),
    "drive.top_speed_mm_s": POSITIVE,
    "drive.track_width_mm": POSITIVE,
    "drive.motor_time_constant_s": AT_LEAST_0,
    "drive.slip": Range(0.0, 1.0, hi_open=True),
    "drive.speed_noise": Range(0.0, 1.0, hi_open=True),
    "drive.yaw_noise_rad_s": AT_LEAST_0,
    "onboard_camera.width": IMAGE_SIDE_PX,
    "onboard_camera.height": IMAGE_SIDE_PX,
    "onboard_camera.focal_px": POSITIVE,
    "onboard_camera.k": FINITE,
    "onboard_camera.mount_mm": FINITE,
    "onboard_camera.tilt_down_rad": Range(-math.pi / 2, math.pi / 2),
    "onboard.exposure": POSITIVE,
    "onboard.uneven_light": AT_LEAST_0,
    "onboard.vignette": FRACTION,
    "onboard.glare": FRACTION,
    "onboard.noise_sigma": AT_LEAST_0,
    "onboard.exposure_time_s": AT_LEAST_0,
    "onboard.horizon_bgr": Range(0.0, 255.0),
    "remote_camera.width": IMAGE_SIDE_PX,
    "remote_camera.height": IMAGE_SIDE_PX,
    "remote_camera.focal_px": POSITIVE,
    "remote_camera.centre_mm": FINITE,
    "remote_camera.roll_rad": ANGLE_RAD,
    "remote_camera.pitch_rad": ANGLE_RAD,
    "remote_camera.yaw_rad": ANGLE_RAD,
    "remote_camera.dist_coeffs": FINITE,
}


@dataclass(frozen=True)
class DriveConfig:
    """The JETANK's tracked base: top speed, track width, motor lag, slip and noise."""

    top_speed_mm_s: float = 250.0  # track speed at command 1.0
    track_width_mm: float = 150.0  # between the track centres
    motor_time_constant_s: float = 0.08  # first-order lag from command to track speed
    slip: float = 0.0  # fraction of track speed lost to the ground (0 = none)
    speed_noise: float = 0.0  # relative std of each track's ground speed per physics step
    yaw_noise_rad_s: float = 0.0  # std of an extra yaw rate per physics step


@dataclass(frozen=True)
class OnboardEffects:
    """Image effects of the onboard camera; each can be turned off by a zero."""

    exposure: float = 1.0  # global gain
    uneven_light: float = 1.0  # scale of the floor light's spots and gradient (0: flat)
    vignette: float = 0.35  # gain loss at the image corners
    glare: float = 0.4  # peak brightness (0..1) of the ceiling lights' reflections
    noise_sigma: float = 3.0  # grey levels
    motion_blur: bool = True
    exposure_time_s: float = 1.0 / 60.0
    horizon_bgr: tuple[int, int, int] = (28, 26, 30)  # beyond the board and above the horizon


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulated world needs; one object, passed in."""

    physics_dt_s: float = 1.0 / 200.0
    drive: DriveConfig = field(default_factory=DriveConfig)
    onboard_camera: FisheyeCamera = field(default_factory=FisheyeCamera)
    onboard: OnboardEffects = field(default_factory=OnboardEffects)
    remote_camera: RemoteCameraSpec = field(default_factory=RemoteCameraSpec)
    lighting: Lighting | None = None  # floor light seen by both cameras; None -> seeded random
    light_condition: str = ""  # a named condition (sim/light_conditions.py): light and effects
    floor_px_per_mm: float = 2.0  # onboard floor texture
    remote_px_per_mm: float = 2.5  # remote floor texture around the destinations
    placement_error_mm: float = 1.0  # std of the object's landing point around the gripper
    object_size_mm: float = 30.0
    realtime: bool = False  # step() sleeps so that simulated time follows the wall clock
    lights_mm: tuple[tuple[float, float, float], ...] = (
        (200.0, -300.0, 2200.0),
        (900.0, -700.0, 2200.0),
        (-200.0, -500.0, 2200.0),
    )  # ceiling lights (x, y, height above the floor) that make glare

    def __post_init__(self) -> None:
        """ConfigError naming the first value (as sim.KEY) that breaks its SIM_RULES rule."""
        rules = {f"sim.{key}": rule for key, rule in SIM_RULES.items()}
        check_fields(self, "sim.", rules)
        if self.lighting is not None and not isinstance(self.lighting, Lighting):
            raise ConfigError(f"sim.lighting={self.lighting!r} must be a Lighting or None")
