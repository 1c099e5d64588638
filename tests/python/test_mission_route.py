"""Route planning on both shipped maps, as the mission uses it, and one leg driven on each."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv.config import AgvConfig
from agv.map import Action, default_map_path, load_map, plan_route, second_map_path
from agv.mission.job import JobResult
from agv.mission.polyline import arc_position_mm
from agv.mission.route_runner import follow_leg
from agv.mission.speed_profile import CurveSpeedLimit
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner

MIRROR = {Action.LEFT: Action.RIGHT, Action.RIGHT: Action.LEFT, Action.STRAIGHT: Action.STRAIGHT}
MAPS = [default_map_path(), second_map_path()]


@pytest.mark.parametrize("map_path", MAPS, ids=["default", "second"])
@pytest.mark.parametrize("destination", [1, 2, 3, 4])
def test_every_destination_has_an_outbound_and_a_mirrored_way_back(map_path, destination) -> None:
    cell_map = load_map(map_path)
    route = plan_route(cell_map, destination)
    out, back = route.outbound, route.back
    assert out.start == cell_map.source and out.end == cell_map.destinations[destination]
    assert back.start == out.end and back.end == out.start
    assert out.length_mm == pytest.approx(back.length_mm)
    # the way back meets the same junctions in reverse order with the mirrored actions
    assert [s.junction for s in back.steps] == [s.junction for s in out.steps][::-1]
    assert [s.action for s in back.steps] == [MIRROR[s.action] for s in out.steps][::-1]
    for step in out.steps:
        turn = math.degrees(math.remainder(step.heading_out_rad - step.heading_in_rad, math.tau))
        expected = {Action.STRAIGHT: 0.0, Action.RIGHT: 90.0, Action.LEFT: -90.0}[step.action]
        assert turn == pytest.approx(expected, abs=1.0)
        # the step's distance is where the junction lies on the leg's polyline
        x, y = step.position_mm
        assert arc_position_mm(out.polyline_mm, x, y) == pytest.approx(step.distance_mm, abs=0.5)


def test_the_two_maps_need_different_actions() -> None:
    def actions(map_path, destination: int) -> list[Action]:
        return [s.action for s in plan_route(load_map(map_path), destination).outbound.steps]

    assert actions(MAPS[0], 1) == [Action.RIGHT]
    assert actions(MAPS[0], 4) == [Action.STRAIGHT] * 3  # then the rounded corner
    assert actions(MAPS[1], 4) == [Action.LEFT]  # the source is on the other side
    assert actions(MAPS[1], 1) == [Action.STRAIGHT] * 3


def test_curve_speed_limit_slows_for_the_rounded_corner_only() -> None:
    leg = plan_route(load_map(MAPS[0]), 4).outbound  # J3 -> (980, -400) r = 150 -> T4
    limit = CurveSpeedLimit(leg.polyline_mm, max_rate_rad_s=0.5, cruise_mm_s=150.0,
                            decel_mm_s2=150.0)  # fmt: skip
    assert limit.at(500.0) == 150.0  # straight, far from the corner
    in_corner_mm = 1120.0 + 280.0 - 150.0 + 0.5 * math.pi * 150.0 / 2.0
    assert limit.at(in_corner_mm) == pytest.approx(0.5 * 150.0, rel=0.05)  # v = rate x radius


@pytest.mark.parametrize("destination", [1, 4])
def test_a_leg_is_driven_on_the_second_map(destination: int) -> None:
    world = SimWorld(second_map_path(), seed=2)
    config = AgvConfig()
    runner = build_sim_runner(config, world, "http://127.0.0.1:9")
    ctx = runner.context(1)
    leg = plan_route(world.cell_map, destination).outbound
    runner.drive(follow_leg(ctx, leg), JobResult(index=1, started_s=world.time_s))
    end = np.asarray(leg.polyline_mm[-1])
    heading = leg.end_heading_rad
    stop = end - 89.8 * np.array([math.cos(heading), math.sin(heading)])
    assert math.dist((world.pose.x_mm, world.pose.y_mm), stop) < 10.0
    assert runner.log.transitions[-1].reason.startswith(f"path ends at T{destination}") or (
        "by dead reckoning" in runner.log.transitions[-1].reason
    )
