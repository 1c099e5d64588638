"""One typed configuration of the robot loop (docs/configuration.md): dataclasses, YAML/TOML, CLI.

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
from agv.ranges import ConfigError, HttpUrl, OneOf, Range, Rule, check_fields, check_value
from agv.sim.config import SIM_RULES, SimConfig
from arm.geometry import ARM_JOINTS, ArmConfig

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
    rule = RULES["edge.min_confidence"]
    if not rule.accepts(min_confidence):
        raise ConfigError(
            f"{EDGE_MIN_CONFIDENCE_ENV}={floor!r} (edge.min_confidence) must be {rule.needs()}"
        )
    return EdgeClientConfig(
        api_token=environ.get(EDGE_TOKEN_ENV, ""), min_confidence=min_confidence
    )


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


POSITIVE = Range(0.0, lo_open=True)
AT_LEAST_0 = Range(0.0)
FINITE = Range()
FRACTION = Range(0.0, 1.0)
COUNT_1 = Range(1.0)  # a count of frames or ticks that must be at least one
SPEED_MM_S = Range(0.0, 250.0, lo_open=True)  # up to the JETANK's top speed
ANGLE_RAD = Range(-math.pi, math.pi)
SERVO_COUNT = Range(0.0, 4095.0)

# The rule of every value of the robot configuration (the simulator's: SIM_RULES, under sim.),
# checked wherever a configuration is built and printed in docs/configuration.md. Rules with
# words (Range.text) are relations between keys that their section checks itself.
RULES: dict[str, Rule] = {
    "run.jobs": Range(1.0, 1000.0),
    "run.seed": Range(0.0),
    "run.robot": OneOf(("sim", "jetank")),
    "run.edge_url": HttpUrl(),
    "run.camera_url": HttpUrl(),
    "run.job_timeout_s": POSITIVE,
    "control.rate_hz": Range(1.0, 1000.0),
    # the four keys the dashboard's sliders tune (TUNABLE): the sliders' ranges too
    "control.kp": Range(0.0, 5.0),
    "control.ki": Range(0.0, 2.0),
    "control.kd": Range(0.0, 5.0),
    "control.cruise_speed_mm_s": Range(0.0, 250.0),
    "control.steer_limit_cmd": FRACTION,
    "control.steer_gain_cmd": AT_LEAST_0,
    "control.max_curve_rate_rad_s": POSITIVE,
    "control.approach_speed_mm_s": SPEED_MM_S,
    "control.terminal_speed_mm_s": SPEED_MM_S,
    "control.creep_speed_mm_s": SPEED_MM_S,
    "control.brake_decel_mm_s2": POSITIVE,
    "control.slow_zone_mm": AT_LEAST_0,
    "control.frame_timeout_s": POSITIVE,
    "control.frame_lost_abort_s": POSITIVE,
    "control.stale_frame_s": POSITIVE,
    "control.snap_error_max": FRACTION,
    "control.snap_gain_per_tick": FRACTION,
    "control.curve_lookahead_mm": AT_LEAST_0,
    "control.curve_lateral_mm_per_error": POSITIVE,
    # the ROI must lie in the 300 x 300 frame: the bounds hold with the other ROI keys' defaults
    "line.roi_x_px": Range(0.0, 80.0, text="[0, 300 − roi_width_px]"),
    "line.roi_y_px": Range(0.0, 210.0, text="[0, 300 − roi_height_px]"),
    "line.roi_width_px": Range(3.0, 260.0, text="[3, 300 − roi_x_px]"),
    "line.roi_height_px": Range(3.0, 120.0, text="[3, 300 − roi_y_px]"),
    "line.erode_iterations": Range(0.0, 50.0),
    "line.dilate_iterations": Range(0.0, 50.0),
    "line.min_coverage": FRACTION,
    "line.max_dark_fraction": Range(0.0, 1.0, lo_open=True),
    "line.min_contrast": Range(0.0, 255.0),
    "line.exit_min_run_px": Range(1.0),
    "line.max_path_width_px": Range(1.0),
    "vehicle.top_speed_mm_s": POSITIVE,
    "vehicle.track_width_mm": POSITIVE,
    "vehicle.motor_lag_s": AT_LEAST_0,
    "vehicle.grip_weight": FRACTION,
    "vehicle.grip_min_stretch_mm": AT_LEAST_0,
    "vehicle.grip_min": Range(0.0, 2.0, lo_open=True),
    "vehicle.grip_max": Range(0.0, 2.0, lo_open=True),
    "junction.debounce_frames": COUNT_1,
    "junction.window_mm": POSITIVE,
    "junction.slip_allowance": Range(0.0, 1.0, hi_open=True),
    "junction.lookahead_mm": AT_LEAST_0,
    "junction.junction_gone_mm": AT_LEAST_0,
    "junction.terminal_lookahead_mm": AT_LEAST_0,
    "junction.terminal_frames": COUNT_1,
    "junction.dark_ahead_factor": POSITIVE,
    "junction.tape_coverage_prior": Range(0.0, 1.0, lo_open=True),
    "junction.tape_coverage_weight": Range(0.0, 1.0, lo_open=True),
    "junction.terminal_blind_mm": AT_LEAST_0,
    "junction.dr_stop_margin_mm": AT_LEAST_0,
    "turn.max_rate_rad_s": POSITIVE,
    "turn.max_accel_rad_s2": POSITIVE,
    "turn.max_jerk_rad_s3": POSITIVE,
    "turn.reacquire_after_fraction": FRACTION,
    "turn.reacquire_within_rad": Range(0.0, math.pi),
    "turn.reacquire_error_max": FRACTION,
    "turn.centred_error_max": FRACTION,
    "turn.search_rate_rad_s": POSITIVE,
    "turn.search_extra_rad": Range(0.0, math.pi),
    "turn.settle_ticks": AT_LEAST_0,
    "line_lost.lost_frames": COUNT_1,
    "line_lost.search_angle_rad": Range(0.0, math.pi),
    "line_lost.search_rate_rad_s": POSITIVE,
    "line_lost.settle_ticks": AT_LEAST_0,
    "placement.carry_height_mm": AT_LEAST_0,
    "placement.release_height_mm": AT_LEAST_0,
    "placement.home_x_mm": FINITE,
    "placement.home_height_mm": AT_LEAST_0,
    "placement.pick_x_mm": FINITE,
    "placement.reach_margin_mm": AT_LEAST_0,
    "placement.creep_max_mm": AT_LEAST_0,
    "placement.trajectory_dt_s": Range(0.0, 1.0, lo_open=True),
    "placement.gripper_time_s": AT_LEAST_0,
    "watchdog.timeout_s": POSITIVE,
    "watchdog.poll_period_s": POSITIVE,
    "edge.connect_timeout_s": POSITIVE,
    "edge.read_timeout_s": POSITIVE,
    "edge.attempts": Range(1.0, 100.0),
    "edge.backoff_initial_s": AT_LEAST_0,
    "edge.backoff_factor": Range(1.0),
    "edge.sim_latency_s": AT_LEAST_0,
    "edge.min_confidence": FRACTION,
    "edge_wait.total_s": AT_LEAST_0,
    "edge_wait.retry_period_s": POSITIVE,
    "jetank.i2c_bus": AT_LEAST_0,
    "jetank.motor_i2c_address": Range(0.0, 127.0),
    "jetank.motor_pwm_frequency_hz": Range(0.0, 10000.0, lo_open=True),
    "jetank.left_in_a_channel": Range(0.0, 15.0),
    "jetank.left_in_b_channel": Range(0.0, 15.0),
    "jetank.right_in_a_channel": Range(0.0, 15.0),
    "jetank.right_in_b_channel": Range(0.0, 15.0),
    "jetank.left_sign": OneOf((-1.0, 1.0)),
    "jetank.right_sign": OneOf((-1.0, 1.0)),
    "jetank.left_trim": Range(0.5, 1.0),
    "jetank.right_trim": Range(0.5, 1.0),
    "jetank.servo_baud": POSITIVE,
    "jetank.camera.sensor_id": AT_LEAST_0,
    "jetank.camera.capture_width_px": Range(1.0, 8192.0),
    "jetank.camera.capture_height_px": Range(1.0, 8192.0),
    "jetank.camera.capture_fps": Range(1.0, 240.0),
    "jetank.camera.output_width_px": Range(1.0, 8192.0),
    "jetank.camera.output_height_px": Range(1.0, 8192.0),
    "jetank.camera.flip_method": Range(0.0, 7.0),
    "arm.gripper_open_rad": ANGLE_RAD,
    "arm.gripper_closed_rad": ANGLE_RAD,
    "arm.keep_out_x_mm": FINITE,
    "arm.geometry.upper_arm_mm": POSITIVE,
    "arm.geometry.forearm_mm": POSITIVE,
    "arm.geometry.gripper_offset_mm": FINITE,
    "arm.geometry.gripper_normal_mm": FINITE,
    "arm.geometry.base_x_mm": FINITE,
    "arm.geometry.base_y_mm": FINITE,
    "arm.geometry.shoulder_height_mm": AT_LEAST_0,
    "arm.geometry.shoulder_offset_mm": FINITE,
    **{f"arm.geometry.{j}.{end}": ANGLE_RAD for j in ("yaw", "shoulder", "elbow")
       for end in ("min_rad", "max_rad")},
    **{
        f"arm.{joint}_servo.{key}": rule
        for joint in ("yaw", "shoulder", "elbow", "gripper", "camera")
        for key, rule in (
            ("servo_id", Range(0.0, 253.0)),
            ("direction", OneOf((-1, 1))),
            ("angle_at_center_rad", ANGLE_RAD),
            ("center_count", SERVO_COUNT),
            ("min_count", SERVO_COUNT),
            ("max_count", SERVO_COUNT),
        )
    },
    # each joint's entry of arm.motion (a list of ARM_JOINTS mappings)
    "arm.motion.max_velocity_rad_s": POSITIVE,
    "arm.motion.max_acceleration_rad_s2": POSITIVE,
    "arm.motion.max_jerk_rad_s3": POSITIVE,
}  # fmt: skip

# Keys that a configuration file may not set, and why
NOT_SETTABLE: dict[str, str] = {
    "sim.lighting": "the floor light is seeded per run; run.lighting_changes varies it",
    "arm.stow_rad": "the mission never drives the arm to this pose",
    "sim.realtime": "run.realtime (--realtime) sets it",
}


def config_rules() -> dict[str, Rule]:
    """Every rule of the robot configuration by dotted key, the simulator's under sim."""
    return {**RULES, **{f"sim.{key}": rule for key, rule in SIM_RULES.items()}}


# The control keys an operator may change while the robot runs (the dashboard's sliders,
# MissionRunner.tune); their ranges are RULES' own: one rule for every caller
TUNABLE = ("kp", "ki", "kd", "cruise_speed_mm_s")


def tuning_range(name: str) -> Range:
    """The interval a tunable control key may take (the sliders' min and max)."""
    rule = RULES[f"control.{name}"]
    assert isinstance(rule, Range)
    return rule


TUNING_RANGES: dict[str, tuple[float, float]] = {
    name: (float(tuning_range(name).lo or 0.0), float(tuning_range(name).hi or 0.0))
    for name in TUNABLE
}


def check_tuning(name: str, value: float) -> None:
    """ConfigError unless control.<name> may be tuned and value follows its rule."""
    if name not in TUNABLE:
        raise ConfigError(f"control.{name} cannot be tuned (tunable: {', '.join(TUNABLE)})")
    check_value(f"control.{name}", value, RULES[f"control.{name}"])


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

    def __post_init__(self) -> None:
        check_fields(self, "control.", RULES)


@dataclass
class VehicleConfig:
    """The tracked base as the dead reckoning models it (the JETANK's numbers)."""

    top_speed_mm_s: float = 250.0
    track_width_mm: float = 150.0
    motor_lag_s: float = 0.08
    grip_weight: float = 0.5  # how much one landmark-to-landmark stretch moves the grip estimate
    grip_min_stretch_mm: float = 200.0  # shorter stretches say too little about the grip
    grip_min: float = 0.7  # 30 % slip
    grip_max: float = 1.05

    def __post_init__(self) -> None:
        check_fields(self, "vehicle.", RULES)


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
        check_fields(self, "junction.", RULES)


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

    def __post_init__(self) -> None:
        check_fields(self, "turn.", RULES)


@dataclass
class LineLostConfig:
    """Line lost while following: stop, search by turning, then give up safely."""

    lost_frames: int = 8
    search_angle_rad: float = math.radians(30.0)
    search_rate_rad_s: float = 0.4
    settle_ticks: int = 5  # standing still before the search turns

    def __post_init__(self) -> None:
        check_fields(self, "line_lost.", RULES)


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

    def __post_init__(self) -> None:
        check_fields(self, "placement.", RULES)


@dataclass
class WatchdogConfig:
    """Motor watchdog: the wheels stop when commands stop for longer than this."""

    timeout_s: float = 0.15  # + one poll period: under 200 ms from the last command to a stop
    poll_period_s: float = 0.02

    def __post_init__(self) -> None:
        check_fields(self, "watchdog.", RULES)


@dataclass
class EdgeWaitConfig:
    """The mission's wait for an unavailable edge server, standing at the source with the
    object: beyond the client's own quick retries (edge.attempts), ask again every
    retry_period_s until total_s has passed (a restart of the server takes a few seconds)."""

    total_s: float = 15.0  # 0: give up after the client's own retries
    retry_period_s: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, "edge_wait.", RULES)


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
    left_trim: float = 1.0
    right_trim: float = 1.0
    servo_port: str = "/dev/ttyTHS1"
    servo_baud: int = 1_000_000
    camera: GstCameraConfig = field(default_factory=GstCameraConfig)

    def __post_init__(self) -> None:
        check_fields(self, "jetank.", RULES)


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

    def __post_init__(self) -> None:
        check_fields(self, "run.", RULES)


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

    def __post_init__(self) -> None:
        """The sections defined elsewhere (edge client, arm) checked against RULES too."""
        check_fields(self.edge, "edge.", RULES)
        check_fields(self.arm, "arm.", RULES)


def load_config(path: str | Path) -> AgvConfig:
    """Read a YAML (.yaml/.yml) or TOML (.toml) file into an AgvConfig (missing keys: defaults)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise ConfigError(f"cannot read config file {path}: {reason}") from error
    try:
        data = tomllib.loads(text) if path.suffix == ".toml" else yaml.safe_load(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"config file {path} is not valid TOML: {error}") from error
    except yaml.YAMLError as error:
        raise ConfigError(f"config file {path} is not valid YAML: {yaml_problem(error)}") from error
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping, not {type(data).__name__}")
    try:
        return update_from_dict(AgvConfig(), data)
    except ConfigError as error:
        raise ConfigError(f"config file {path}: {error}") from error


def yaml_problem(error: yaml.YAMLError) -> str:
    """A YAML error on one line: where (line, column) and what, without the parser's excerpt."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return f"{where}{problem}"


def update_from_dict(config: Any, data: dict[str, Any], prefix: str = "") -> Any:
    """A copy of a config dataclass with the values of a (nested) dict applied, type-checked
    and range-checked (RULES)."""
    hints = typing.get_type_hints(type(config))
    changes: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if key not in hints:
            known = ", ".join(sorted(hints))
            raise ConfigError(f"unknown config key '{name}' (known here: {known})")
        if name in NOT_SETTABLE:
            raise ConfigError(f"config key '{name}' cannot be set: {NOT_SETTABLE[name]}")
        current = getattr(config, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"config key '{name}' must be a section, got {value!r}")
            changes[key] = update_from_dict(current, value, f"{name}.")
        elif isinstance(current, tuple) and current and dataclasses.is_dataclass(current[0]):
            changes[key] = _sections(name, value, current)
        else:
            changes[key] = _coerce(name, value, hints[key])
    try:
        return dataclasses.replace(config, **changes)
    except ConfigError:
        raise
    except (TypeError, ValueError) as error:  # a section's own check (the arm's, ...)
        raise ConfigError(f"config section '{prefix.rstrip('.') or 'top'}': {error}") from None


def _sections(name: str, value: Any, current: tuple[Any, ...]) -> tuple[Any, ...]:
    """A list of mappings applied to a tuple of sections (arm.motion: one per joint)."""
    if not isinstance(value, list | tuple) or len(value) != len(current):
        what = "ARM_JOINTS (" + ", ".join(ARM_JOINTS) + ")" if name == "arm.motion" else "entry"
        raise ConfigError(
            f"config key '{name}' must be a list of {len(current)} mappings, one per {what}, "
            f"got {value!r}"
        )
    items = []
    for i, (item, old) in enumerate(zip(value, current, strict=True)):
        if not isinstance(item, dict):
            raise ConfigError(f"config key '{name}[{i}]' must be a section, got {item!r}")
        items.append(update_from_dict(old, item, f"{name}[{i}]."))
    return tuple(items)


def apply_overrides(config: AgvConfig, overrides: list[str]) -> AgvConfig:
    """Apply `section.key=value` overrides (values parsed as YAML scalars)."""
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"override {item!r} must look like section.key=value")
        nested: dict[str, Any] = {}
        cursor = nested
        parts = key.strip().split(".")
        for part in parts[:-1]:
            cursor = cursor.setdefault(part, {})
        try:
            cursor[parts[-1]] = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError as error:
            raise ConfigError(
                f"--set {key.strip()}={text!r}: the value is not valid YAML ({yaml_problem(error)})"
            ) from error
        try:
            config = update_from_dict(config, nested)
        except ConfigError as error:
            raise ConfigError(f"--set {item}: {error}") from error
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
            return _coerce_tuple(name, value, typing.get_args(hint))
    else:
        return value
    raise ConfigError(
        f"config key '{name}' must be {getattr(hint, '__name__', hint)}, got {value!r}"
    )


def _coerce_tuple(name: str, value: list[Any] | tuple[Any, ...], args: tuple[Any, ...]) -> Any:
    """A list converted to a tuple of the hint's element types (tuple[float, float], ...)."""
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_coerce(f"{name}[{i}]", v, args[0]) for i, v in enumerate(value))
    if args and len(value) != len(args):
        raise ConfigError(
            f"config key '{name}' must hold {len(args)} values, got {len(value)}: {value!r}"
        )
    if not args:
        return tuple(value)
    return tuple(
        _coerce(f"{name}[{i}]", v, h) for i, (v, h) in enumerate(zip(value, args, strict=True))
    )
