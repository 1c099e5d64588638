"""The line pipeline's settings in the robot configuration (`line.*`): the C++ defaults, one
conversion to LineParams, the C++ range checks as configuration errors; and the other settings
of the line's rules (the search's settling, the tape's coverage near a terminal)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agv.config import AgvConfig, ConfigError, LineConfig, apply_overrides
from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.line_follow import LineFollower
from agv.mission.route_runner import DriveContext, _Follow, _recover_line
from agv.mission.ticks import STOP, TickInput
from agv.vision import LineParams, LinePipeline
from agv.vision import synthetic_frames as sf
from agv.wiring.run import make_pipeline


def test_the_defaults_are_the_pipelines() -> None:
    core, line = LineParams(), AgvConfig().line
    for name, value in dataclasses.asdict(line).items():
        assert getattr(core, name) == value, name
    params = line.to_params()
    names = [n for n in dir(core) if not n.startswith("_") and not callable(getattr(core, n))]
    assert [getattr(params, n) for n in names] == [getattr(core, n) for n in names]


def test_a_setting_reaches_the_pipeline() -> None:
    config = apply_overrides(AgvConfig(), ["line.roi_y_px=200", "line.erode_iterations=6"])
    params = make_pipeline(config.line).params
    assert (params.roi_y_px, params.erode_iterations) == (200, 6)
    assert (params.roi_x_px, params.roi_height_px) == (40, 90)  # the others keep the defaults


def test_the_glare_rule_is_line_max_dark_fraction() -> None:
    """One rule for a glare-split view: the pipeline's max_dark_fraction, set as line.*."""
    rng = np.random.default_rng(21)
    spec = sf.with_glare(rng, sf.random_spec(rng, sf.FrameKind.straight))
    frame = sf.render(spec).image
    guarded = make_pipeline(AgvConfig().line).process(frame)
    plain_params = apply_overrides(AgvConfig(), ["line.max_dark_fraction=1"]).line.to_params()
    plain_params.shading_radius_px = 0  # one Otsu threshold for the ROI: where the rule applies
    fooled = LinePipeline(plain_params).process(frame)
    assert guarded.path_found and abs(guarded.centroid_x_px - sf.render(spec).centre_x_px) < 5.0
    assert fooled.coverage > 0.6  # plain Otsu took the floor for the path
    assert repr(guarded) == repr(LinePipeline().process(frame))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("line.roi_y_px=250", r"line\.roi_y_px = 250 is invalid: the ROI"),
        ("line.roi_width_px=2", r"line\.roi_width_px = 2 is invalid: must be in \[3, 4096\]"),
        ("line.erode_iterations=51", r"line\.erode_iterations = 51 is invalid"),
        (
            "line.max_dark_fraction=0",
            r"line\.max_dark_fraction = 0 is invalid: must be in \(0, 1\]",
        ),
        ("line.min_contrast=300", r"line\.min_contrast = 300 is invalid"),
        ("line.roi_x_px=1.5", r"config key 'line\.roi_x_px' must be int, got 1\.5"),
        ("line.image_width_px=320", r"unknown config key 'line\.image_width_px'"),
        ("control.max_path_coverage=0.6", r"unknown config key 'control\.max_path_coverage'"),
        (
            "junction.tape_coverage_prior=0",
            r"junction\.tape_coverage_prior=0\.0 is outside \(0, 1\]",
        ),
        (
            "junction.tape_coverage_weight=1.5",
            r"junction\.tape_coverage_weight=1\.5 is outside \(0, 1\]",
        ),
        ("line_lost.settle_ticks=-1", r"line_lost\.settle_ticks=-1 must be >= 0"),
    ],
)
def test_bad_values_are_configuration_errors_naming_the_key(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        apply_overrides(AgvConfig(), [override])


def test_a_line_section_built_in_code_is_checked_too() -> None:
    with pytest.raises(ConfigError, match=r"line\.roi_x_px = 81 is invalid"):
        LineConfig(roi_x_px=81)  # 81 + 220 > 300
    assert LineConfig(roi_x_px=80).to_params().roi_x_px == 80


@pytest.mark.parametrize("settle_ticks", [0, 3, 5])
def test_the_search_first_stands_line_lost_settle_ticks(settle_ticks: int) -> None:
    config = apply_overrides(AgvConfig(), [f"line_lost.settle_ticks={settle_ticks}"])
    ctx = DriveContext(
        config,
        LineFollower(config.control, config.vehicle),
        DeadReckoning(Pose(0.0, 0.0, 0.0), 250.0, 150.0, lag_s=0.0),
        lambda _state, _reason: None,
    )
    behaviour = _recover_line(ctx, _Follow(ctx))
    no_line = TickInput(0.0, 1.0 / 30.0, None, Pose(0.0, 0.0, 0.0), 0.0)
    commands = [next(behaviour)]
    while commands[-1] == STOP:
        commands.append(behaviour.send(no_line))
    assert len(commands) - 1 == settle_ticks
    assert commands[-1].left == -commands[-1].right != 0.0  # then it turns in place
