"""Write the configuration tables of docs/configuration.md from the configuration dataclasses.

    .venv/bin/python tools/gen_config_docs.py           # rewrite the tables in place
    .venv/bin/python tools/gen_config_docs.py --check   # exit 1 if the file is out of date

The tables sit between `<!-- BEGIN GENERATED: NAME -->` and `<!-- END GENERATED: NAME -->`
lines; the text around them is written by hand and kept. Keys, types and defaults come from the
dataclasses themselves (`agv.config.AgvConfig`, `edge.config.EdgeConfig`), a unit from the
key's name (`_mm`, `_s`, `_rad_s`, ...), a key's meaning from MEANINGS below or else from the
comment on its line in the source. The checked ranges in RANGES are tried against the
configuration before anything is written: each bound is loaded through the same path a
configuration file takes, and a value that the configuration refuses without a declared range
(or accepts despite one) stops the script with a message naming the key.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import inspect
import io
import math
import os
import sys
import textwrap
import tokenize
import typing
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agv.config import (
    EDGE_MIN_CONFIDENCE_ENV,
    EDGE_TOKEN_ENV,
    AgvConfig,
    config_rules,
    update_from_dict,
)
from agv.ranges import Range, Rule  # noqa: F401 -- Range: the tests build rules with it
from agv.ranges import leaves as all_leaves
from edge.config import ENV_PREFIX, EdgeConfig
from edge.config import RANGES as EDGE_RANGES

DOC_PATH = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"
BEGIN = "<!-- BEGIN GENERATED: {name} (tools/gen_config_docs.py; do not edit by hand) -->"
END = "<!-- END GENERATED: {name} -->"

# Units read from the end of a key's name, longest suffix first.
UNIT_SUFFIXES = (
    ("_mm_per_error", "mm per unit of error"),
    ("_px_per_mm", "px/mm"),
    ("_per_tick", "per tick"),
    ("_per_m", "1/m"),
    ("_mm_s2", "mm/s²"),
    ("_mm_s", "mm/s"),
    ("_mm2", "mm²"),
    ("_mm", "mm"),
    ("_rad_s3", "rad/s³"),
    ("_rad_s2", "rad/s²"),
    ("_rad_s", "rad/s"),
    ("_rad", "rad"),
    ("_hz", "Hz"),
    ("_fps", "frames/s"),
    ("_px", "px"),
    ("_s", "s"),
    ("_cmd", "wheel command"),
    ("_bytes", "bytes"),
    ("_pixels", "pixels"),
    ("_frames", "frames"),
    ("_ticks", "ticks"),
    ("_count", "servo counts"),
    ("_baud", "bit/s"),
    ("_bgr", "grey levels (B, G, R)"),
)


# The rules the robot configuration itself checks (dotted keys): agv.config's one table, with
# the simulator's; arm.motion's per-joint entries are described in MEANINGS instead.
ROBOT_RANGES: dict[str, Rule] = {
    key: rule for key, rule in config_rules().items() if not key.startswith("arm.motion.")
}

# Meanings of keys whose source line says nothing (or says it for the code's readers).
MEANINGS: dict[str, str] = {
    "run.jobs": "delivery jobs to run (`--jobs`)",
    "run.seed": "seed of the simulated cell, its lighting and the simulated human (`--seed`)",
    "run.realtime": "the simulation follows the wall clock (`--realtime`); it sets `sim.realtime`",
    "run.robot": "backend: `sim` or `jetank` (`--robot`)",
    "run.edge_url": "edge server base URL (`--edge`); empty: start one on loopback "
    "(needed with `jetank`)",
    "run.camera_url": "remote camera base URL for the edge server that the run starts "
    "(`--camera`); empty: serve the simulated remote camera on loopback",
    "run.out_dir": "report folder (`--out`)",
    "run.map_path": "cell map file (`--map`); empty: the shipped default map",
    "run.job_timeout_s": "a job still running after this long on the robot's clock (the "
    "simulated clock in the simulation) aborts",
    "run.lighting_changes": "the simulation changes the light between jobs",
    "run.slip": "the simulation adds 5 % track slip and speed and yaw noise (it replaces "
    "`sim.drive.slip`, `speed_noise` and `yaw_noise_rad_s`)",
    "control.rate_hz": "control loop rate; the PID's nominal time step is 1 / rate_hz",
    "control.kp": "PID proportional gain (per nominal time step)",
    "control.ki": "PID integral gain (per nominal time step)",
    "control.kd": "PID derivative gain (per nominal time step)",
    "control.cruise_speed_mm_s": "speed along the line between events",
    "control.approach_speed_mm_s": "speed in the slow zone before junctions and terminals",
    "control.creep_speed_mm_s": "speed of the creep toward an out-of-reach drop point",
    "control.brake_decel_mm_s2": "deceleration from cruise into the approach speed",
    "control.curve_lookahead_mm": "how far ahead of the track centre the line centroid reads "
    "the tape on a curve; 0 turns the curve reference and feed-forward off",
    "control.curve_lateral_mm_per_error": "mm across the tape per unit of line error at "
    "that look-ahead",
    "vehicle.top_speed_mm_s": "track speed at wheel command 1.0, as the dead reckoning assumes it",
    "vehicle.track_width_mm": "distance between the track centres",
    "vehicle.motor_lag_s": "first-order lag from command to track speed",
    "vehicle.grip_min": "lowest grip factor (driven / commanded speed) the estimate may take",
    "vehicle.grip_max": "highest grip factor the estimate may take",
    "junction.debounce_frames": "consecutive frames a junction class must persist",
    "junction.terminal_frames": "consecutive frames without a path that make a terminal",
    "junction.slip_allowance": "the window's far edge grows by this fraction of the distance "
    "driven since the last map fix (slip leaves the robot short of its dead reckoning); "
    "capped so that it never reaches the next junction's or the terminal's window",
    "turn.reacquire_within_rad": "... and once the heading is within this of the planned one",
    "turn.centred_error_max": "the turn ends once the branch line shows at most this error "
    "(in [-1, 1]) still ahead in the turn's direction",
    "turn.max_rate_rad_s": "ruckig limit: turn rate",
    "turn.max_accel_rad_s2": "ruckig limit: angular acceleration",
    "turn.max_jerk_rad_s3": "ruckig limit: angular jerk",
    "turn.search_rate_rad_s": "turn rate while looking for the branch after the planned angle",
    "turn.search_extra_rad": "how far past the planned angle a turn looks for the line "
    "before it stops",
    "line_lost.lost_frames": "consecutive frames without the line before the search",
    "line_lost.search_angle_rad": "the search turns this far to each side",
    "line_lost.search_rate_rad_s": "turn rate of the search",
    "placement.home_height_mm": "carrying pose of the gripping point: height above the floor",
    "placement.reach_margin_mm": "the creep aims this far inside the arm's reach (room for "
    "the dead-reckoning error)",
    "placement.creep_max_mm": "farthest the robot creeps along the path toward a drop point "
    "out of reach",
    "placement.trajectory_dt_s": "sample period of the arm's joint trajectories",
    "placement.gripper_time_s": "time given to the gripper to open or close",
    "watchdog.timeout_s": "the wheels stop when no command came for this long (plus up to "
    "one poll period: under 200 ms in all)",
    "watchdog.poll_period_s": "how often the watchdog thread checks (on hardware; the "
    "simulation checks after every physics step)",
    "edge.connect_timeout_s": "connect timeout of each delivery request",
    "edge.read_timeout_s": "read timeout; the whole answer must arrive within connect + "
    "read timeout",
    "edge.attempts": "attempts per request (connection errors, timeouts, 502/503/504); a 4xx "
    "is not retried",
    "edge.backoff_initial_s": "wait before the second attempt",
    "edge.backoff_factor": "each further wait is this many times the previous one",
    "edge.sim_latency_s": "in the simulation the robot's clock advances by this much per "
    "delivery request instead of the request's wall-clock time (repeatable runs)",
    "edge.min_confidence": "the robot places nothing on an answer whose confidence is below "
    "this, whatever the server's own threshold (it asks once more, then aborts holding the "
    f"object); defaults to `${EDGE_MIN_CONFIDENCE_ENV}` when set, as the server's does; 0: the "
    "server's threshold only",
    "edge.api_token": f"the edge server's shared token, sent as `Authorization: Bearer`; "
    f"defaults to `${EDGE_TOKEN_ENV}` when set; empty: none sent",
    "jetank.i2c_bus": "I2C bus number of the motor driver (`/dev/i2c-N`)",
    "jetank.motor_i2c_address": "I2C address of the PCA9685 motor driver",
    "jetank.motor_pwm_frequency_hz": "PWM frequency of the motor driver",
    "jetank.left_in_a_channel": "PCA9685 channel of the left motor's IN_A",
    "jetank.left_in_b_channel": "PCA9685 channel of the left motor's IN_B",
    "jetank.right_in_a_channel": "PCA9685 channel of the right motor's IN_A",
    "jetank.right_in_b_channel": "PCA9685 channel of the right motor's IN_B",
    "jetank.left_sign": "-1 reverses a left motor wired the other way round",
    "jetank.right_sign": "-1 reverses a right motor wired the other way round",
    "jetank.left_trim": "scales the left track's commands: below 1 slows a left track that runs "
    "faster than the right one at the same command (measured driving straight)",
    "jetank.right_trim": "the same for the right track",
    "jetank.servo_port": "serial port of the Feetech servo bus",
    "jetank.servo_baud": "baud rate of the servo bus",
    "jetank.camera.sensor_id": "`nvarguscamerasrc sensor-id`",
    "jetank.camera.capture_width_px": "sensor capture mode: width",
    "jetank.camera.capture_height_px": "sensor capture mode: height",
    "jetank.camera.capture_fps": "sensor capture mode: frame rate",
    "jetank.camera.output_width_px": "frame width given to the line pipeline",
    "jetank.camera.output_height_px": "frame height given to the line pipeline",
    "jetank.camera.flip_method": "`nvvidconv flip-method` (0: none, 2: 180°)",
    "arm.gripper_open_rad": "gripper angle when open (assumed)",
    "arm.gripper_closed_rad": "gripper angle when closed on the object (assumed)",
    "arm.motion": "per-joint ruckig limits, a list of 4 mappings (yaw, shoulder, elbow, "
    "gripper) of max_velocity_rad_s, max_acceleration_rad_s2 and max_jerk_rad_s3, each > 0; "
    "default 1.5, 4.0 and 20.0 for every joint (assumed)",
    "arm.stow_rad": "the original demo's line-following pose (yaw, shoulder, elbow); not used "
    "by the mission, so a configuration file may not set it",
    "arm.geometry.yaw.min_rad": "assumed -90°",
    "arm.geometry.yaw.max_rad": "assumed +90°",
    "arm.geometry.shoulder.min_rad": "assumed 0° (elevation)",
    "arm.geometry.shoulder.max_rad": "assumed 180°",
    "arm.geometry.elbow.min_rad": "assumed -160° (relative to the upper arm)",
    "arm.geometry.elbow.max_rad": "assumed +15°",
    **{
        f"arm.{joint}_servo.servo_id": f"bus id of the {joint} servo"
        for joint in ("yaw", "shoulder", "elbow", "gripper", "camera")
    },
    **{
        f"arm.{joint}_servo.max_count": "SC15: 10-bit position range"
        for joint in ("yaw", "shoulder", "elbow", "gripper", "camera")
    },
    "sim.physics_dt_s": "physics time step of the simulation",
    "sim.drive.slip": "fraction of track speed lost to the ground; `run.slip` sets 0.05",
    "sim.drive.speed_noise": "relative std of each track's ground speed per physics step; "
    "`run.slip` sets 0.02",
    "sim.drive.yaw_noise_rad_s": "std of an extra yaw rate per physics step; `run.slip` sets 0.01",
    "sim.onboard_camera.width": "onboard image width",
    "sim.onboard_camera.height": "onboard image height",
    "sim.onboard_camera.k": "fisheye distortion k1..k4 (cv2.fisheye model)",
    "sim.onboard_camera.mount_mm": "lens position in the robot frame (x forward, y left, z up)",
    "sim.onboard_camera.tilt_down_rad": "camera tilted down from the horizontal",
    "sim.remote_camera.width": "remote image width",
    "sim.remote_camera.height": "remote image height",
    "sim.remote_camera.focal_px": "focal length",
    "sim.remote_camera.centre_mm": "optical centre in the cell frame (z < 0: above the floor)",
    "sim.remote_camera.roll_rad": "camera roll",
    "sim.remote_camera.pitch_rad": "camera pitch",
    "sim.remote_camera.yaw_rad": "camera yaw (0: image u along cell x, v along cell y)",
    "sim.remote_camera.dist_coeffs": "lens distortion k1, k2, p1, p2, k3 (OpenCV order)",
    "sim.lighting": "floor light seen by both cameras; none: a seeded random light per run; "
    "a configuration file may not set it (`run.lighting_changes` varies it)",
    "sim.realtime": "set by `run.realtime` (`--realtime`); a configuration file may not set it",
    "sim.onboard.noise_sigma": "image noise std, in grey levels",
    "sim.onboard.motion_blur": "blur each frame along the motion during the exposure",
    "sim.onboard.exposure_time_s": "exposure time of the motion blur",
    "sim.object_size_mm": "side of the carried object",
    "edge_wait.total_s": "how long the robot keeps asking an unavailable edge server, beyond "
    "the client's own retries; 0: give up after them",
    "edge_wait.retry_period_s": "period of those further asks",
}

# Edge server keys whose source line says nothing.
EDGE_MEANINGS: dict[str, str] = {
    "marker_spacing_mm": "distance between neighbouring markers (the side of a destination)",
    "marker_columns": "markers per row (destinations + 1)",
    "marker_radius_mm": "radius of a cross-hair marker",
    "destinations": "number of destinations (1..N)",
    "camera_url": "the remote camera's base URL (`/capture` is added unless the URL has a "
    "path); `python -m edge --camera`",
    "camera_allow_list": "`host:port` entries the legacy `cameraHostname` may name "
    "(comma-separated in the variable); empty: none",
    "camera_connect_timeout_s": "name lookup and connect timeout of the camera fetch",
    "camera_read_timeout_s": "longest wait for one receive from the camera",
    "camera_total_timeout_s": "bound on the camera's whole answer, headers and body",
    "max_image_bytes": "largest image accepted, uploaded or fetched",
    "max_image_pixels": "largest width x height a header may declare",
    "weights_path": "marker model weights; empty: the shipped `unet_markers.pt`",
    "torch_threads": "torch threads per process (0 or less: torch's own choice); gunicorn "
    "workers use 1",
    "detect_width_px": "width of the reduced image the U-Net sees",
    "decode_min_side_px": "a JPEG is decoded at the largest DCT reduction (1/2, 1/4, 1/8) that "
    "keeps its longer side this long (3280 px: at 1640 px); 0: always at full size",
    "warm_markers": "re-check the last request's markers in small windows first (a fixed "
    "camera); the full search runs when any of them fails",
    "tile_px": "side of the U-Net's tiles",
    "tile_overlap_px": "overlap of neighbouring tiles",
    "heatmap_threshold": "heat-map level that makes a marker candidate",
    "max_candidates": "most marker candidates kept",
    "min_markers_fit": "fewest markers that fit the layout (fewer: 422 markers_not_found)",
    "fit_distortion": "fit radial lens distortion to the markers",
    "min_markers_distortion": "fewest markers needed to fit the distortion",
    "topview_px_per_mm": "resolution of a destination's top view",
    "destination_threads": "destinations analysed in parallel; gunicorn workers use 1",
    "topview_margin_mm": "margin around the square in the top view",
    "edge_margin_mm": "band inside the square's edge left out of the drop area",
    "marker_exclusion_mm": "radius around each marker left out of the drop area",
    "morph_kernel_mm": "size of the morphological clean-up of the segmented area",
    "min_area_mm2": "smallest dark area that counts as a drop area",
    "min_hole_mm2": "smallest hole kept in the drop area's polygon",
    "polygon_epsilon_mm": "tolerance of the polygon approximation",
    "drop_tolerance_mm": "centres whose clearance is within this of the best radius are "
    "near-optimal; the drop point is their middle",
    "object_radius_mm": "radius of the object; a smaller inscribed radius is 422 area_too_small",
    "min_contrast": "least contrast of a drop area against the floor around it (a darker "
    "patch of floor is no drop area)",
    "min_confidence": "an answer whose confidence (the estimated probability that its drop "
    "point lies within 4 mm of the truth, [confidence.md](confidence.md)) is below this is a "
    "422 `low_confidence`; 0: none refused",
    "request_log_size": "requests kept in the log (`/v1/requests`, the page); at least 1",
    "request_log_path": "empty: the log lives in memory, one per process; a path: a SQLite "
    "file that all processes of one server share (gunicorn makes a private one unless "
    "this is set); it must be writable by the server's user only",
    "max_query_bytes": "a longer query string is refused (414) before anything runs",
    "api_token": "shared token; when set, every route but `/healthz`, `/openapi.json` and the "
    "page's sign-in needs it; never shown or logged",
}


# ----------------------------------------------------------------------------- model of a table


@dataclass(frozen=True)
class Row:
    """One key of a section."""

    key: str  # dotted, from the top of the configuration
    kind: str
    default: str
    unit: str
    checked: str
    meaning: str


@dataclass(frozen=True)
class Section:
    """The keys of one dataclass, under its dotted name."""

    name: str
    summary: str
    rows: tuple[Row, ...]


def sections(config: Any, meanings: dict[str, str], ranges: Mapping[str, Rule]) -> list[Section]:
    """Every section of a configuration object (depth first, in field order)."""
    out: list[Section] = []
    _walk(config, "", meanings, ranges, out)
    return out


def _walk(
    obj: Any, prefix: str, meanings: dict[str, str], ranges: Mapping[str, Rule], out: list[Section]
) -> None:
    """Append obj's section (when it has plain keys) and then its nested sections."""
    hints = typing.get_type_hints(type(obj))
    comments = field_comments(type(obj))
    rows, nested = [], []
    for f in dataclasses.fields(obj):
        key = f"{prefix}{f.name}"
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            nested.append((value, f"{key}."))
            continue
        meaning = meanings.get(key) or comments.get(f.name, "")
        check = ranges.get(key)
        unit = unit_of(f.name)
        rows.append(
            Row(key, type_text(hints[f.name]), value_text(value, unit, f.name), unit,
                check.shown() if check else "", meaning)
        )  # fmt: skip
    if rows:
        out.append(Section(prefix.rstrip(".") or "(top)", summary_of(type(obj)), tuple(rows)))
    for value, name in nested:
        _walk(value, name, meanings, ranges, out)


def field_comments(cls: type) -> dict[str, str]:
    """The comment on each field's own lines in the class's source (empty if none)."""
    source = textwrap.dedent(inspect.getsource(cls))
    spans = {
        node.target.id: (node.lineno, node.end_lineno or node.lineno)
        for node in ast.parse(source).body[0].body  # type: ignore[attr-defined]
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
    }
    by_line: dict[int, str] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            by_line[token.start[0]] = token.string.lstrip("#").strip()
    return {
        name: " ".join(by_line[n] for n in range(first, last + 1) if n in by_line)
        for name, (first, last) in spans.items()
    }


def summary_of(cls: type) -> str:
    """The class docstring, on one line."""
    return " ".join((inspect.getdoc(cls) or "").split())


def unit_of(name: str) -> str:
    """The unit a key's name ends with ("" when it names none)."""
    return next((unit for suffix, unit in UNIT_SUFFIXES if name.endswith(suffix)), "")


def type_text(hint: Any) -> str:
    """A type as a reader writes it: float, tuple[float, float], Lighting | None."""
    if isinstance(hint, type) and typing.get_origin(hint) is None:
        return hint.__name__
    text = str(hint).replace("typing.", "")
    for module in ("agv.sim.lighting.", "arm.geometry.", "builtins."):
        text = text.replace(module, "")
    return text


def value_text(value: Any, unit: str = "", name: str = "") -> str:
    """A default as the table prints it (angles also in degrees, addresses also in hex)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, float):
        text = _number(value)
        if unit == "rad" and value != 0.0:
            text += f" ({_number(math.degrees(value))}°)"
        return text
    if isinstance(value, tuple):
        if value and all(dataclasses.is_dataclass(v) for v in value):
            return f"{len(value)} x {type(value[0]).__name__}"
        return "(" + ", ".join(value_text(v) for v in value) + ")"
    if isinstance(value, dict):
        return "{}" if not value else str(value)
    if isinstance(value, int) and "address" in name:
        return f"{value} ({value:#04x})"
    return str(value)


def _number(value: float | None) -> str:
    """A number with up to 6 significant digits."""
    return f"{value:.6g}" if value is not None else ""


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


# ----------------------------------------------------------------------------- range checks


def check_ranges(
    config: Any, ranges: Mapping[str, Rule], load: Callable[[Any, str, Any], Any]
) -> list[str]:
    """Problems where the configuration refuses what RANGES allows, or allows what it refuses."""
    problems = []
    leaves = dict(_numeric_leaves(config, ""))
    # rules of strings and tuples are tested in test_config_rules.py, not probed here
    others = {key for key, value in all_leaves(config, "") if isinstance(value, str | tuple)}
    for key in sorted(set(ranges) - set(leaves) - others):
        problems.append(f"{key}: in RANGES but not a numeric key of the configuration")
    for key, kind in leaves.items():
        declared = ranges.get(key)
        probes = [-1.0, 0.0, 1.0, 1e6] + (declared.probes() if declared else [])
        for probe in sorted(set(probes)):
            value: float | int = probe
            if kind is int:
                if probe != int(probe):
                    continue
                value = int(probe)
            expected = declared.accepts(value) if declared else True
            accepted = _loads(load, config, key, value)
            if accepted != expected:
                said = "accepts" if accepted else "refuses"
                problems.append(
                    f"{key}: the configuration {said} {value!r}, RANGES says "
                    f"{declared.shown() if declared else 'any value'}"
                )
    return problems


def _loads(load: Callable[[Any, str, Any], Any], config: Any, key: str, value: Any) -> bool:
    """True when the configuration takes value for key."""
    try:
        load(config, key, value)
    except (ValueError, TypeError):
        return False
    return True


def _numeric_leaves(obj: Any, prefix: str) -> Iterator[tuple[str, type]]:
    """(dotted key, int or float) of every numeric key."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from _numeric_leaves(value, f"{prefix}{f.name}.")
        elif hints[f.name] in (int, float):
            yield f"{prefix}{f.name}", hints[f.name]


def load_robot_value(config: AgvConfig, key: str, value: Any) -> AgvConfig:
    """The robot configuration with one key set as a configuration file sets it."""
    nested: dict[str, Any] = {}
    cursor = nested
    *path, last = key.split(".")
    for part in path:
        cursor = cursor.setdefault(part, {})
    cursor[last] = value
    return update_from_dict(config, nested)


def load_edge_value(config: EdgeConfig, key: str, value: Any) -> EdgeConfig:
    """The edge configuration with one key set as a configuration file sets it."""
    return config.replace(**{key: value})


# ----------------------------------------------------------------------------- rendering


def robot_defaults() -> AgvConfig:
    """The robot configuration's defaults, whatever the environment holds (no token shown)."""
    with _without_env(EDGE_TOKEN_ENV), _without_env(EDGE_MIN_CONFIDENCE_ENV):
        return AgvConfig()


@contextlib.contextmanager
def _without_env(name: str) -> Iterator[None]:
    """The environment without one variable, for the duration."""
    saved = os.environ.pop(name, None)
    try:
        yield
    finally:
        if saved is not None:
            os.environ[name] = saved


def robot_tables() -> str:
    """The tables of the robot configuration, one per section."""
    parts = []
    for section in sections(robot_defaults(), MEANINGS, ROBOT_RANGES):
        lines = [
            f"### `{section.name}`",
            "",
            section.summary,
            "",
            "| key | type | default | unit | checked | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for row in section.rows:
            cells = (f"`{row.key}`", row.kind, row.default, row.unit, row.checked, row.meaning)
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def edge_table() -> str:
    """The table of the edge server's configuration, with each key's environment variable."""
    (section,) = sections(EdgeConfig(), EDGE_MEANINGS, EDGE_RANGES)
    lines = [
        "| key | environment variable | type | default | unit | checked | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in section.rows:
        env = f"`{ENV_PREFIX}{row.key.upper()}`"
        cells = (f"`{row.key}`", env, row.kind, row.default, row.unit, row.checked, row.meaning)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def generated_blocks() -> dict[str, str]:
    """Each generated block's text by name; RuntimeError when a declared range is wrong."""
    problems = check_ranges(robot_defaults(), ROBOT_RANGES, load_robot_value)
    problems += check_ranges(EdgeConfig(), EDGE_RANGES, load_edge_value)
    for name, config, meanings in (
        ("MEANINGS", robot_defaults(), MEANINGS),
        ("EDGE_MEANINGS", EdgeConfig(), EDGE_MEANINGS),
    ):
        problems += [f"{key}: in {name} but not a key" for key in _stale(config, meanings)]
    if problems:
        raise RuntimeError("tools/gen_config_docs.py is out of date:\n  " + "\n  ".join(problems))
    return {"robot": robot_tables(), "edge": edge_table()}


def _stale(config: Any, meanings: dict[str, str]) -> list[str]:
    """Keys of meanings that the configuration does not have."""
    keys = {row.key for s in sections(config, {}, {}) for row in s.rows}
    return sorted(set(meanings) - keys)


def render(text: str, blocks: dict[str, str]) -> str:
    """text with the lines between each block's BEGIN and END markers replaced."""
    for name, body in blocks.items():
        begin, end = BEGIN.format(name=name), END.format(name=name)
        head, found, rest = text.partition(begin + "\n")
        _, found_end, tail = rest.partition(end)
        if not found or not found_end:
            raise ValueError(f"{DOC_PATH.name} lacks the markers {begin!r} ... {end!r}")
        text = f"{head}{begin}\n{body}\n{end}{tail}"
    return text


def main(argv: list[str] | None = None) -> int:
    """Rewrite docs/configuration.md's tables, or with --check say whether they are current."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if the file is out of date")
    p.add_argument("--path", type=Path, default=DOC_PATH, help="the Markdown file")
    args = p.parse_args(argv)
    current = args.path.read_text(encoding="utf-8")
    wanted = render(current, generated_blocks())
    if args.check:
        if wanted != current:
            print(f"{args.path} is out of date: run python tools/gen_config_docs.py")
            return 1
        return 0
    if wanted != current:
        args.path.write_text(wanted, encoding="utf-8")
        print(f"wrote {args.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
