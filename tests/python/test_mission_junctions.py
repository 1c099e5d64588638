"""Junction handling, terminals and turns on frames rendered by the simulator, through the C++
pipeline, the ruckig turn profiles and the mission runner (the sim clock drives the loop)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv import _core
from agv.config import AgvConfig, apply_overrides
from agv.map import plan_route
from agv.mission.job import JobResult
from agv.mission.route_runner import follow_leg, turned_since
from agv.mission.states import MissionState
from agv.mission.ticks import MissionAbortError
from agv.mission.turns import turn_to_line
from agv.sim.config import DriveConfig, SimConfig
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner

UNUSED_EDGE = "http://127.0.0.1:9"  # these tests never ask the edge server


def first_distance_mm(world: SimWorld, target: tuple[float, float], heading: float, seen) -> float:
    """Approach target along heading in 0.25 mm steps; the distance at the first frame `seen`."""
    pipeline = _core.LinePipeline(_core.LineParams())
    for d_mm in np.arange(170.0, 60.0, -0.25):
        x = target[0] - d_mm * math.cos(heading)
        y = target[1] - d_mm * math.sin(heading)
        world.set_pose(x, y, heading)
        if seen(pipeline.process(world.render_onboard())):
            return float(d_mm)
    raise AssertionError("never seen")


def test_calibrated_lookaheads_match_the_rendered_camera_and_pipeline() -> None:
    """The config's look-ahead distances are what the shipped camera and pipeline see."""
    world = SimWorld(None, seed=3)
    junction = AgvConfig().junction
    branch_mm = first_distance_mm(world, (140.0, -400.0), 0.0, lambda o: o.right_exit)
    left_mm = first_distance_mm(world, (420.0, -400.0), math.pi, lambda o: o.left_exit)
    end_mm = first_distance_mm(world, (420.0, -20.0), math.pi / 2, lambda o: o.terminal)
    assert branch_mm == pytest.approx(junction.lookahead_mm, abs=1.0)
    assert left_mm == pytest.approx(junction.lookahead_mm, abs=1.0)
    assert end_mm == pytest.approx(junction.terminal_lookahead_mm, abs=1.0)


def drive_leg(world: SimWorld, config: AgvConfig, destination: int, back: bool = False):
    """Drive one leg of the route with a fresh runner; returns the runner and the context."""
    runner = build_sim_runner(config, world, UNUSED_EDGE)
    route = plan_route(world.cell_map, destination)
    leg = route.back if back else route.outbound
    if back:
        # start on the tape before the terminal, facing away from it (after the U-turn)
        x, y = route.terminal_mm[0], route.terminal_mm[1] - 90.0
        heading = math.atan2(*(leg.polyline_mm[1] - leg.polyline_mm[0])[::-1])
        world.set_pose(x, y, heading)
        runner.reset_pose(x, y, heading)
    ctx = runner.context(1)
    runner.drive(follow_leg(ctx, leg), JobResult(index=1, started_s=world.time_s))
    return runner, leg


def test_right_turn_at_a_junction_then_stop_at_the_terminal() -> None:
    world = SimWorld(None, seed=4)
    runner, leg = drive_leg(world, AgvConfig(), destination=1)
    reasons = [(t.target, t.reason) for t in runner.log.transitions]
    assert (MissionState.JUNCTION, "J1 seen, action right") in reasons
    assert (MissionState.FOLLOW, "line re-acquired after the turn at J1") in reasons
    assert reasons[-1] == (MissionState.TERMINAL, "path ends at T1")
    pose = world.pose
    # stopped on the tape, about the look-ahead before its end (plus the debounce frames),
    # facing the destination
    assert pose.x_mm == pytest.approx(140.0, abs=4.0)
    assert -20.0 - 89.8 <= pose.y_mm <= -20.0 - 89.8 + 8.0
    assert math.degrees(pose.heading_rad) == pytest.approx(90.0, abs=4.0)
    # and the dead reckoning knows where it is
    assert runner.dr.pose.x_mm == pytest.approx(pose.x_mm, abs=3.0)
    assert runner.dr.pose.y_mm == pytest.approx(pose.y_mm, abs=3.0)


def test_straight_through_three_junctions_and_round_the_corner() -> None:
    world = SimWorld(None, seed=5)
    runner, _ = drive_leg(world, AgvConfig(), destination=4)
    seen = [t.reason for t in runner.log.transitions if t.target == MissionState.JUNCTION]
    assert seen == [f"J{i} seen, action straight" for i in (1, 2, 3)]
    assert runner.log.transitions[-1].reason == "path ends at T4"
    assert world.pose.x_mm == pytest.approx(980.0, abs=4.0)
    assert -109.8 <= world.pose.y_mm <= -109.8 + 8.0


def test_left_turn_on_the_way_back() -> None:
    world = SimWorld(None, seed=6)
    runner, _ = drive_leg(world, AgvConfig(), destination=2, back=True)
    reasons = [t.reason for t in runner.log.transitions]
    assert "J2 seen, action left" in reasons
    assert "J1 seen, action straight" in reasons
    assert reasons[-1] == "path ends at S"
    assert -420.0 + 89.8 - 8.0 <= world.pose.x_mm <= -420.0 + 89.8
    assert math.degrees(world.pose.heading_rad) == pytest.approx(180.0, abs=4.0) or (
        math.degrees(world.pose.heading_rad) == pytest.approx(-180.0, abs=4.0)
    )


def slipping_world(grip: float) -> SimWorld:
    config = SimConfig(drive=DriveConfig(slip=1.0 - grip))
    return SimWorld(None, seed=7, config=config)


def run_turn(world: SimWorld, angle_rad: float):
    config = AgvConfig()
    runner = build_sim_runner(config, world, UNUSED_EDGE)
    x, y, h = world.pose.x_mm, world.pose.y_mm, world.pose.heading_rad
    runner.reset_pose(x, y, h)
    behaviour = turn_to_line(angle_rad, config.turn, config.vehicle, turned_since(runner.dr))
    return runner.drive(behaviour, JobResult(index=1, started_s=world.time_s))


def test_turn_closes_on_the_line_even_when_the_tracks_slip() -> None:
    """With 15 % slip the profile alone turns too little: the turn goes on until the line."""
    world = slipping_world(grip=0.85)
    world.set_pose(140.0, -400.0, 0.0)  # on J1, facing +x; the branch to T1 is at +90 deg
    closed, turned_rad = run_turn(world, math.pi / 2)
    assert closed
    assert turned_rad > math.pi / 2  # it turned on past the planned profile
    assert math.degrees(world.pose.heading_rad) == pytest.approx(90.0, abs=12.0)


def test_turn_without_a_branch_does_not_close() -> None:
    """No line where the turn should end: the turn reports failure instead of finishing by time."""
    world = SimWorld(None, seed=8)
    world.set_pose(-200.0, -400.0, 0.0)  # on the straight from S to J1: no branch at +90 deg
    closed, _ = run_turn(world, math.pi / 2)
    assert not closed
    world.step(0.5)  # the tracks' lag dies out: the wheels were commanded to stop
    assert world.track_speeds_mm_s == pytest.approx((0.0, 0.0), abs=1.0)


def test_line_lost_ends_in_a_search_then_a_safe_abort() -> None:
    world = SimWorld(None, seed=9)
    config = AgvConfig()
    runner = build_sim_runner(config, world, UNUSED_EDGE)
    world.set_pose(-300.0, -250.0, 0.0)  # bare floor, 150 mm beside the tape
    runner.reset_pose(-300.0, -400.0, 0.0)  # the robot believes it is on the tape
    with pytest.raises(MissionAbortError, match="line lost"):
        drive_leg_from_here(world, config, runner)
    states = [t.target for t in runner.log.transitions]
    assert MissionState.SEARCH in states
    world.step(0.5)
    assert world.track_speeds_mm_s == pytest.approx((0.0, 0.0), abs=1.0)


def drive_leg_from_here(world: SimWorld, config: AgvConfig, runner) -> None:
    ctx = runner.context(1)
    leg = plan_route(world.cell_map, 1).outbound
    runner.drive(follow_leg(ctx, leg), JobResult(index=1, started_s=world.time_s))


def blind_straight(runner, ticks: int | None = None):
    """A blind phase (no frame wanted): straight on at the approach speed, for ever or `ticks`."""
    command = runner.follower.straight(60.0, look=False)
    k = 0
    while ticks is None or k < ticks:
        yield command
        k += 1
    return "done"


def test_a_blind_phase_stops_within_the_frame_timeout_when_the_camera_goes_silent() -> None:
    """Before: a phase that wanted no frames read none, so it drove on blind for as long as it
    lasted (here until the job timeout) without noticing the dead camera."""
    world = SimWorld(None, seed=3)
    config = AgvConfig()
    runner = build_sim_runner(config, world, UNUSED_EDGE)
    runner.reset_pose(*world.cell_map.source_pose())
    inner = runner.frame_source
    reads: list[float] = []

    def dies_at_1_s(t_s: float):
        reads.append(t_s)
        return inner(t_s) if t_s < 1.0 else None

    runner.frame_source = dies_at_1_s
    off_s: list[float] = []
    set_wheels = world.set_wheels

    def record(left: float, right: float) -> None:
        set_wheels(left, right)
        if left == right == 0.0 and not off_s and world.time_s >= 1.0:
            off_s.append(world.time_s)

    world.set_wheels = record  # type: ignore[method-assign]
    ctx = runner.context(1)
    ctx.change(MissionState.CREEP, "a test's blind phase")
    started_s = world.time_s
    with pytest.raises(MissionAbortError) as aborted:
        runner.drive(blind_straight(runner), JobResult(index=1, started_s=started_s))
    assert str(aborted.value).startswith(
        "no camera frame for 0.20 s while driving blind in creep (a test's blind phase): stopped at"
    )
    last_frame_s = max(t for t in reads if t < 1.0)
    assert np.diff(reads) == pytest.approx(1.0 / 30.0)  # a read every tick, blind as it is
    assert off_s and off_s[0] - last_frame_s == pytest.approx(0.2, abs=1e-6)
    world.step(0.5)
    assert world.track_speeds_mm_s == pytest.approx((0.0, 0.0), abs=1.0)


def test_a_healthy_blind_phase_reads_every_frame_and_ends_normally() -> None:
    world = SimWorld(None, seed=3)
    runner = build_sim_runner(AgvConfig(), world, UNUSED_EDGE)
    runner.reset_pose(*world.cell_map.source_pose())
    inner = runner.frame_source
    reads: list[float] = []

    def counted(t_s: float):
        reads.append(t_s)
        return inner(t_s)

    runner.frame_source = counted
    outcome = runner.drive(blind_straight(runner, 60), JobResult(index=1, started_s=0.0))
    assert outcome == "done" and len(reads) == 60  # 60 commands: 60 ticks, each with a read


def test_heavy_slip_j1_is_seen_late_inside_the_widened_window() -> None:
    """25 % slip: the dead reckoning runs ~135 mm ahead at J1's first sight (the old +-80 mm
    window closed first and the robot turned short of J1, where there is no branch)."""
    slip = DriveConfig(slip=0.25, speed_noise=0.02, yaw_noise_rad_s=0.01)
    world = SimWorld(None, seed=4, config=SimConfig(drive=slip))
    runner, _ = drive_leg(world, AgvConfig(), destination=1)
    reasons = [(t.target, t.reason) for t in runner.log.transitions]
    assert (MissionState.JUNCTION, "J1 seen, action right") in reasons
    assert (MissionState.FOLLOW, "line re-acquired after the turn at J1") in reasons
    assert reasons[-1][0] == MissionState.TERMINAL
    assert runner.dr.grip == pytest.approx(0.75, abs=0.01)  # learnt at J1 (0.75 true)
    assert world.pose.x_mm == pytest.approx(140.0, abs=4.0)  # on the branch to T1


def test_heavy_slip_with_the_old_window_acts_on_dead_reckoning_and_aborts() -> None:
    slip = DriveConfig(slip=0.25, speed_noise=0.02, yaw_noise_rad_s=0.01)
    world = SimWorld(None, seed=4, config=SimConfig(drive=slip))
    old = apply_overrides(AgvConfig(), ["junction.slip_allowance=0"])
    # short of J1 no branch shows: the turn closes on the dead reckoning (blind_close_frames),
    # then no line comes and the search gives up
    with pytest.raises(MissionAbortError, match="line lost near .* searched"):
        drive_leg(world, old, destination=1)
    assert world.pose.x_mm < 140.0 - 100.0  # turned well short of J1
