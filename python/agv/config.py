"""One typed configuration of the robot loop (DESIGN.md section 9): dataclasses, YAML/TOML, CLI.

Every number has its unit in its name. `load_config(path)` reads a YAML or TOML file whose
sections mirror the dataclasses; `apply_overrides(config, ["control.kp=1.2"])` applies
command-line `--set` values. Unknown keys and wrong types are errors that name the key.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agv._core import LineParams
from agv.edge_client import EdgeClientConfig
from agv.sim.config import SimConfig
from arm.geometry import ArmConfig

EDGE_TOKEN_ENV = "EDGE_API_TOKEN"  # the edge server's own variable: one setting for both ends
EDGE_MIN_CONFIDENCE_ENV = "EDGE_MIN_CONFIDENCE"  # the server's threshold, the robot's floor


def edge_client_config(environ: Mapping[str, str]) -> EdgeClientConfig:
    """The edge client's defaults, with edge.api_token from $EDGE_API_TOKEN and
    edge.min_confidence from $EDGE_MIN_CONFIDENCE when set (a config file's or --set still
    overrides them)."""
    floor = environ.get(EDGE_MIN_CONFIDENCE_ENV)
    if floor is None:
        return EdgeClientConfig(api_token=environ.get(EDGE_TOKEN_ENV, ""))
    try:
        min_confidence = float(floor)
    except ValueError as error:
        raise ConfigError(f"{EDGE_MIN_CONFIDENCE_ENV}={floor!r} is not a number") from error
    return EdgeClientConfig(
        api_token=environ.get(EDGE_TOKEN_ENV, ""), min_confidence=min_confidence
    )


class ConfigError(ValueError):
    """A configuration file or override is invalid; the message names the key and the value."""


_LINE = LineParams()  # the C++ pipeline's defaults: written once, in line_params.hpp


@dataclass
class LineConfig:
    """The onboard line pipeline (C++ LineParams; defaults the original demo's): 3x3 blur,
    erosions and dilations, then Otsu's dark class in a region of interest of the frame."""

    roi_x_px: int = _LINE.roi_x_px  # left edge of the region of interest (ROI)
    roi_y_px: int = _LINE.roi_y_px  # top (far) edge of the ROI, below the fisheye's horizon
    roi_width_px: int = _LINE.roi_width_px  # width of the ROI
    roi_height_px: int = _LINE.roi_height_px  # height of the ROI
    erode_iterations: int = _LINE.erode_iterations  # 3x3 erosions (widen the dark path)
    dilate_iterations: int = _LINE.dilate_iterations  # 3x3 dilations (narrow it again)
    min_coverage: float = _LINE.min_coverage  # least dark fraction of the ROI that is a path
    # more dark than this is the floor split off a glare spot: split again with Otsu, else the
    # view is unusable (no path, no terminal)
    max_dark_fraction: float = _LINE.max_dark_fraction  # most of the ROI a path covers; 1 = off
    min_contrast: float = _LINE.min_contrast  # least light minus dark class mean, grey levels
    exit_min_run_px: int = _LINE.exit_min_run_px  # dark run on an ROI edge: the path leaves
    max_path_width_px: int = _LINE.max_path_width_px  # wider dark rows hold a branch

    def __post_init__(self) -> None:
        try:
            self.to_params().validate()
        except ValueError as error:
            raise ConfigError(str(error).replace("LineParams.", "line.", 1)) from None

    def to_params(self) -> LineParams:
        """The pipeline's parameters (the frame size: the C++ default, the cameras' size)."""
        return LineParams(**dataclasses.asdict(self))


# The control keys an operator may change while the robot runs (the dashboard's sliders,
# MissionRunner.tune), and the ranges they may be changed within: one rule for every caller
TUNING_RANGES: dict[str, tuple[float, float]] = {
    "kp": (0.0, 5.0),
    "ki": (0.0, 2.0),
    "kd": (0.0, 5.0),
    "cruise_speed_mm_s": (0.0, 250.0),
}


def check_tuning(name: str, value: float) -> None:
    """ConfigError unless control.<name> may be tuned and value lies within its range."""
    if name not in TUNING_RANGES:
        raise ConfigError(f"control.{name} cannot be tuned (tunable: {', '.join(TUNING_RANGES)})")
    low, high = TUNING_RANGES[name]
    if not low <= value <= high:
        raise ConfigError(f"control.{name}={value} is outside [{low}, {high}]")


@dataclass
class ControlConfig:
    """Line following: loop rate, PID (the paper's Kp = 1, Ki = 0, Kd = 1), speeds."""

    rate_hz: float = 30.0
    kp: float = 1.0
    ki: float = 0.0
    kd: float = 1.0
    steer_limit_cmd: float = 0.5  # largest steering correction u, in wheel-command units
    steer_gain_cmd: float = 0.5  # u = steer_gain_cmd * PID(error in [-1, 1])
    max_curve_rate_rad_s: float = 0.5  # speed limit in curves: v <= rate x radius
    cruise_speed_mm_s: float = 150.0
    approach_speed_mm_s: float = 60.0
    terminal_speed_mm_s: float = 40.0  # the last part before a terminal (its stop point)
    creep_speed_mm_s: float = 40.0
    brake_decel_mm_s2: float = 150.0
    slow_zone_mm: float = 60.0  # distance before an event driven at the approach speed
    frame_timeout_s: float = 0.2  # the wheels stop at most this long after the last fresh frame
    frame_lost_abort_s: float = 2.0  # no fresh frame for this long while following: abort the job
    stale_frame_s: float = 0.1  # frames older than this are never acted upon
    snap_error_max: float = 0.04  # line this well centred: the track centre is on the tape
    snap_gain_per_tick: float = 0.05  # pull of the dead reckoning toward the tape per tick
    # Curves (mission/curve_reference.py): the line centroid reads the tape this far ahead of the
    # track centre, at this many mm across per unit of error (measured in the sim with the
    # shipped camera and pipeline, test_mission_curve.py); 0 = no curve reference/feed-forward.
    curve_lookahead_mm: float = 120.0
    curve_lateral_mm_per_error: float = 90.0


@dataclass
class VehicleConfig:
    """The tracked base as the dead reckoning models it (the JETANK's numbers)."""

    top_speed_mm_s: float = 250.0
    track_width_mm: float = 150.0
    motor_lag_s: float = 0.08
    grip_weight: float = 0.5  # how much one landmark-to-landmark stretch moves the grip estimate
    grip_min_stretch_mm: float = 200.0  # shorter stretches say too little about the grip
    grip_min: float = 0.8
    grip_max: float = 1.05


@dataclass
class JunctionConfig:
    """Junction detection: debounced over frames, expected in a dead-reckoning window."""

    debounce_frames: int = 3
    window_mm: float = 80.0  # a detection counts only this close to where it is expected
    # slip only makes the tracks cover less ground than commanded, so the dead reckoning runs
    # ahead: the window's far edge grows by this fraction of the distance driven since the last
    # map fix (0.3 covers 25 % slip: a fraction s of slip puts the junction s x driven late),
    # capped so the window never reaches the next junction's (or the leg end's) own window
    slip_allowance: float = 0.3
    # Measured in the sim with the shipped camera and pipeline (test_mission_calibration.py):
    # the branch's exit first shows 155 mm before the junction and is gone 90 mm before it;
    # the ROI empties when the tape end is 89.75 mm ahead of the track centre.
    lookahead_mm: float = 155.2  # junction centre ahead of the track centre at first sight
    junction_gone_mm: float = 90.0  # the branch leaves the ROI this far before the junction
    terminal_lookahead_mm: float = 89.8  # tape end ahead of the track centre when the ROI empties
    terminal_frames: int = 3
    dark_ahead_factor: float = 1.3  # near a terminal, more dark than the tape had: drop area
    # the tape's own coverage of the ROI, a running mean taken before the terminal's window
    tape_coverage_prior: float = 0.2  # the running mean's starting value
    tape_coverage_weight: float = 0.2  # each frame's weight in the running mean
    terminal_blind_mm: float = 30.0  # the last stretch before the stop is driven blind
    dr_stop_margin_mm: float = 4.0  # no terminal this far past its place: stop by dead reckoning

    def __post_init__(self) -> None:
        if not (math.isfinite(self.slip_allowance) and 0.0 <= self.slip_allowance < 1.0):
            raise ConfigError(
                f"junction.slip_allowance={self.slip_allowance} must be a fraction in [0, 1)"
            )
        for name in ("tape_coverage_prior", "tape_coverage_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise ConfigError(f"junction.{name}={value} must be a fraction in (0, 1]")


@dataclass
class TurnConfig:
    """90 and 180 degree turns in place: ruckig limits and how the line closes the turn."""

    max_rate_rad_s: float = 1.2
    max_accel_rad_s2: float = 2.5
    max_jerk_rad_s3: float = 10.0
    reacquire_after_fraction: float = 0.75  # the line may close the turn after this much of it
    reacquire_within_rad: float = math.radians(25.0)  # ... and once turned to within this
    reacquire_error_max: float = 0.25  # |error| in [-1, 1] that counts as "on the line"
    # the turn ends once the path shows at most this error (in [-1, 1]) still ahead in the turn's
    # direction; near the axis the error is ~0.024 per degree of heading on a junction (sim), so
    # the first sighting (reacquire_error_max) comes ~10 deg short and this ~1 deg short
    centred_error_max: float = 0.03
    search_rate_rad_s: float = 0.4
    search_extra_rad: float = math.radians(45.0)
    settle_ticks: int = 4  # standing still before a turn, so the tracks' lag dies out


@dataclass
class LineLostConfig:
    """Line lost while following: stop, search by turning, then give up safely."""

    lost_frames: int = 8
    search_angle_rad: float = math.radians(30.0)
    search_rate_rad_s: float = 0.4
    settle_ticks: int = 5  # standing still before the search turns

    def __post_init__(self) -> None:
        if self.settle_ticks < 0:
            raise ConfigError(f"line_lost.settle_ticks={self.settle_ticks} must be >= 0")


@dataclass
class PlacementConfig:
    """Placing the object at the drop point with the arm."""

    carry_height_mm: float = 60.0  # gripping point above the floor over the drop point
    release_height_mm: float = 15.0  # gripping point above the floor when the gripper opens
    home_x_mm: float = 130.0  # carrying pose of the gripping point (robot frame)
    home_height_mm: float = 120.0
    pick_x_mm: float = 150.0  # where the object waits at the source (robot frame, on the floor)
    reach_margin_mm: float = 10.0  # creep this far into the reachable interval (DR error)
    creep_max_mm: float = 150.0
    trajectory_dt_s: float = 0.02
    gripper_time_s: float = 0.4


@dataclass
class WatchdogConfig:
    """Motor watchdog: the wheels stop when commands stop for longer than this."""

    timeout_s: float = 0.15  # + one poll period: under 200 ms from the last command to a stop
    poll_period_s: float = 0.02


@dataclass
class EdgeWaitConfig:
    """The mission's wait for an unavailable edge server, standing at the source with the
    object: beyond the client's own quick retries (edge.attempts), ask again every
    retry_period_s until total_s has passed (a restart of the server takes a few seconds)."""

    total_s: float = 15.0  # 0: give up after the client's own retries
    retry_period_s: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.total_s) and self.total_s >= 0.0):
            raise ConfigError(f"edge_wait.total_s={self.total_s} must be a number >= 0")
        if not (math.isfinite(self.retry_period_s) and self.retry_period_s > 0.0):
            raise ConfigError(f"edge_wait.retry_period_s={self.retry_period_s} must be > 0")


@dataclass(frozen=True)
class GstCameraConfig:
    """Sensor capture mode and the output size the line pipeline wants."""

    sensor_id: int = 0
    capture_width_px: int = 1280
    capture_height_px: int = 720
    capture_fps: int = 30
    output_width_px: int = 300
    output_height_px: int = 300
    flip_method: int = 0


@dataclass
class JetankConfig:
    """The JETANK backend's buses and devices."""

    i2c_bus: int = 1
    motor_i2c_address: int = 0x60
    motor_pwm_frequency_hz: float = 1600.0
    left_in_a_channel: int = 1
    left_in_b_channel: int = 0
    right_in_a_channel: int = 2
    right_in_b_channel: int = 3
    left_sign: float = 1.0
    right_sign: float = 1.0
    servo_port: str = "/dev/ttyTHS1"
    servo_baud: int = 1_000_000
    camera: GstCameraConfig = field(default_factory=GstCameraConfig)


@dataclass
class RunConfig:
    """What one `python -m agv` run does."""

    jobs: int = 4
    seed: int = 0
    realtime: bool = False
    robot: str = "sim"
    edge_url: str = ""  # empty: start an edge server on loopback
    camera_url: str = ""  # empty: serve the simulated remote camera on loopback
    out_dir: str = "agv-report"
    map_path: str = ""  # empty: the default map
    job_timeout_s: float = 240.0  # simulated seconds
    lighting_changes: bool = False
    slip: bool = False


@dataclass
class AgvConfig:
    """The whole robot-loop configuration."""

    run: RunConfig = field(default_factory=RunConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    line: LineConfig = field(default_factory=LineConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    junction: JunctionConfig = field(default_factory=JunctionConfig)
    turn: TurnConfig = field(default_factory=TurnConfig)
    line_lost: LineLostConfig = field(default_factory=LineLostConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    edge: EdgeClientConfig = field(default_factory=lambda: edge_client_config(os.environ))
    edge_wait: EdgeWaitConfig = field(default_factory=EdgeWaitConfig)
    jetank: JetankConfig = field(default_factory=JetankConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    sim: SimConfig = field(default_factory=SimConfig)


def load_config(path: str | Path) -> AgvConfig:
    """Read a YAML (.yaml/.yml) or TOML (.toml) file into an AgvConfig (missing keys: defaults)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigError(f"cannot read config file {path}: {error.strerror}") from error
    try:
        data = tomllib.loads(text) if path.suffix == ".toml" else yaml.safe_load(text)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as error:
        raise ConfigError(f"config file {path} is not valid: {error}") from error
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping, not {type(data).__name__}")
    return update_from_dict(AgvConfig(), data)


def update_from_dict(config: Any, data: dict[str, Any], prefix: str = "") -> Any:
    """A copy of a config dataclass with the values of a (nested) dict applied, type-checked."""
    hints = typing.get_type_hints(type(config))
    changes: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if key not in hints:
            known = ", ".join(sorted(hints))
            raise ConfigError(f"unknown config key '{name}' (known here: {known})")
        current = getattr(config, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"config key '{name}' must be a section, got {value!r}")
            changes[key] = update_from_dict(current, value, f"{name}.")
        else:
            changes[key] = _coerce(name, value, hints[key])
    return dataclasses.replace(config, **changes)


def apply_overrides(config: AgvConfig, overrides: list[str]) -> AgvConfig:
    """Apply `section.key=value` overrides (values parsed as YAML scalars)."""
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override '{item}' must look like section.key=value")
        nested: dict[str, Any] = {}
        cursor = nested
        parts = key.strip().split(".")
        for part in parts[:-1]:
            cursor = cursor.setdefault(part, {})
        cursor[parts[-1]] = yaml.safe_load(text) if text.strip() else ""
        config = update_from_dict(config, nested)
    return config


def _coerce(name: str, value: Any, hint: Any) -> Any:
    """The value converted to the field's type, or a ConfigError naming the key."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [h for h in typing.get_args(hint) if h is not type(None)]
        if value is None:
            return None
        return _coerce(name, value, options[0])
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif hint is str:
        if isinstance(value, str | int | float) and not isinstance(value, bool):
            return str(value)
    elif origin is tuple:
        if isinstance(value, list | tuple):
            return tuple(value)
    else:
        return value
    raise ConfigError(
        f"config key '{name}' must be {getattr(hint, '__name__', hint)}, got {value!r}"
    )
