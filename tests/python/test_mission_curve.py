"""Curves: the error the tape shows from on it, the curvature feed-forward, and the corner driven.

Before the curve reference the follower steered the raw line error toward zero: on the rounded
corner to destination 4 (r = 150 mm, driven at 75 mm/s by the curve speed limit) the P term
could only turn the robot by cutting inside, up to 18 mm off the tape.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from agv import _core
from agv.config import AgvConfig, apply_overrides
from agv.map import default_map_path, load_map, plan_route, second_map_path
from agv.mission.curve_reference import CurveReference
from agv.mission.job import JobResult
from agv.mission.line_follow import LineFollower
from agv.mission.route_runner import follow_leg
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner


def _arc_polyline(radius_mm: float, sign: float) -> np.ndarray:
    """200 mm straight along +x, a quarter circle (sign > 0: toward +y, a right turn), 200 mm."""
    straight_in = np.array([[-200.0, 0.0], [0.0, 0.0]])
    a = np.linspace(0.0, math.pi / 2.0, 91)[1:]
    arc = np.stack([radius_mm * np.sin(a), sign * radius_mm * (1.0 - np.cos(a))], axis=1)
    end = arc[-1] + np.array([0.0, sign * 200.0])
    return np.vstack([straight_in, arc, end])


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["right", "left"])
def test_on_an_arc_the_reference_is_the_chord_offset_and_the_curvature_one_over_r(sign) -> None:
    radius_mm, lookahead_mm, mm_per_error = 150.0, 120.0, 90.0
    ref = CurveReference(_arc_polyline(radius_mm, sign), lookahead_mm, mm_per_error)
    on_arc_mm = 200.0 + 0.5 * (0.5 * math.pi * radius_mm - lookahead_mm)  # both on the arc
    chord_mm = radius_mm * (1.0 - math.cos(lookahead_mm / radius_mm))
    assert ref.expected_error(on_arc_mm) == pytest.approx(sign * chord_mm / mm_per_error, rel=0.01)
    assert ref.curvature_per_mm(on_arc_mm) == pytest.approx(sign / radius_mm, rel=0.01)
    # on the straight before the curve comes into view both are zero
    assert ref.expected_error(50.0) == 0.0 and ref.curvature_per_mm(50.0) == 0.0
    # the camera sees the curve before the track centre reaches it
    assert sign * ref.expected_error(150.0) > 0.0 and ref.curvature_per_mm(150.0) == 0.0


def test_a_turn_in_place_at_a_junction_is_no_curve() -> None:
    # S -> J1 -> T1 of the default map: the robot turns in place at J1, it never drives the corner
    leg = plan_route(load_map(default_map_path()), 1).outbound
    ref = CurveReference(leg.polyline_mm, 120.0, 90.0)
    assert len(leg.polyline_mm) == 3
    for s_mm in np.arange(0.0, leg.length_mm, 1.0):
        assert ref.expected_error(s_mm) == pytest.approx(0.0, abs=1e-9)
        assert ref.curvature_per_mm(s_mm) == pytest.approx(0.0, abs=1e-9)


def test_the_heading_keeps_a_long_straight_up_to_the_arc() -> None:
    ref = CurveReference(_arc_polyline(150.0, 1.0), 120.0, 90.0)
    assert ref.curvature_per_mm(195.0) == 0.0  # the arc starts at 200 mm
    assert ref.curvature_per_mm(206.0) == pytest.approx(1.0 / 150.0, rel=0.01)
    assert ref.expected_error(79.0) == 0.0  # 120 mm ahead is still on the straight


def test_bad_curve_reference_parameters_name_the_values() -> None:
    with pytest.raises(ValueError, match="lookahead_mm = 0"):
        CurveReference(_arc_polyline(150.0, 1.0), 0.0, 90.0)
    with pytest.raises(ValueError, match="lateral_mm_per_error = -1"):
        CurveReference(_arc_polyline(150.0, 1.0), 120.0, -1.0)
    with pytest.raises(ValueError, match=">= 2 points"):
        CurveReference(np.array([[0.0, 0.0], [0.0, 0.0]]), 120.0, 90.0)


def test_the_feed_forward_turns_at_speed_times_curvature_with_the_line_where_expected() -> None:
    config = AgvConfig()
    follower = LineFollower(config.control, config.vehicle)
    speed_mm_s, radius_mm = 75.0, 150.0
    command = follower.command(0.5, speed_mm_s, 1.0 / 30.0, 0.5, 1.0 / radius_mm)
    v = config.vehicle
    turn_rate_rad_s = (command.left - command.right) * v.top_speed_mm_s / v.track_width_mm
    assert turn_rate_rad_s == pytest.approx(speed_mm_s / radius_mm)
    assert 0.5 * (command.left + command.right) == pytest.approx(speed_mm_s / v.top_speed_mm_s)


@pytest.mark.parametrize(
    ("map_path", "destination"), [(default_map_path(), 4), (second_map_path(), 1)]
)
def test_the_config_constants_match_what_the_pipeline_reads_from_on_the_tape(
    map_path, destination
) -> None:
    """control.curve_lookahead_mm and curve_lateral_mm_per_error, measured: the robot placed on
    the tape along the rounded corner, the pipeline's error against the reference's."""
    world = SimWorld(map_path, seed=2)
    leg = plan_route(world.cell_map, destination).outbound
    c = AgvConfig().control
    ref = CurveReference(leg.polyline_mm, c.curve_lookahead_mm, c.curve_lateral_mm_per_error)
    line = LineString(leg.polyline_mm)
    pipeline = _core.LinePipeline()
    corner_s_mm = [s for s in np.arange(0.0, leg.length_mm - 100.0, 8.0)]
    corner_s_mm = [s for s in corner_s_mm if abs(ref.expected_error(s)) > 0.02]
    assert len(corner_s_mm) > 20
    peak = max(abs(ref.expected_error(s)) for s in corner_s_mm)
    assert peak > 0.4  # a curve the raw error would misread by more than 30 mm
    residuals = []
    for s in corner_s_mm:
        p, ahead, behind = line.interpolate(s), line.interpolate(s + 0.5), line.interpolate(s - 0.5)
        world.set_pose(p.x, p.y, math.atan2(ahead.y - behind.y, ahead.x - behind.x))
        observation = pipeline.process(world.render_onboard())
        residuals.append(observation.error - ref.expected_error(s))
    assert np.max(np.abs(residuals)) < 0.04  # 3.6 mm across at the look-ahead
    assert np.sqrt(np.mean(np.square(residuals))) < 0.015


def _corner_offsets_mm(overrides: list[str]) -> np.ndarray:
    """The true track centre's distance from the tape while driving S -> T4 (default map)."""
    world = SimWorld(default_map_path(), seed=2)
    config = apply_overrides(AgvConfig(), overrides)
    runner = build_sim_runner(config, world, "http://127.0.0.1:9")
    ctx = runner.context(1)
    leg = plan_route(world.cell_map, 4).outbound
    tape = LineString(leg.polyline_mm)
    offsets: list[float] = []
    runner.tick_listeners.append(
        lambda _r: offsets.append(tape.distance(Point(world.pose.x_mm, world.pose.y_mm)))
    )
    runner.drive(follow_leg(ctx, leg), JobResult(index=1, started_s=world.time_s))
    assert runner.log.transitions[-1].reason.startswith("path ends at T4")
    return np.array(offsets)


def test_the_robot_stays_on_the_tape_through_the_rounded_corner_to_destination_4() -> None:
    offsets = _corner_offsets_mm([])
    assert np.max(offsets) < 5.0
    assert np.sqrt(np.mean(offsets**2)) < 1.5
    # the same run steering the raw error to zero (no curve reference) cuts the corner
    old = _corner_offsets_mm(["control.curve_lookahead_mm=0"])
    assert np.max(old) > 15.0
    assert np.sqrt(np.mean(old**2)) > 5.0
