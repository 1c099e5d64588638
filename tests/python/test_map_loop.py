"""One-way paths and the fleet's loop map: planning drives one-way paths their way only, the
way back from a terminal goes on round the loop, the file format refuses a bad flag and a map
whose source cannot be reached again, and the mission drives a leg of the loop in the sim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv.config import AgvConfig
from agv.map import (
    MapError,
    RouteError,
    default_map_path,
    leg_along,
    load_map,
    loop_map_path,
    parse_map,
    plan_path,
    plan_route,
)
from agv.mission.job import JobResult
from agv.mission.route_runner import follow_leg
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner

LOOP = load_map(loop_map_path())


def test_the_loop_map_has_a_one_way_loop_and_two_way_spurs() -> None:
    one_way = [e for e in LOOP.edges if e.one_way]
    assert len(one_way) == 9 and len(LOOP.edges) == 18
    dead_ends = sorted(n for n in LOOP.nodes if len(LOOP.edges_at(n)) == 1)
    assert dead_ends == ["P1", "P2", "P3", "P4", "S", "T1", "T2", "T3", "T4"]


@pytest.mark.parametrize("destination", [1, 2, 3, 4])
def test_the_way_back_goes_on_round_the_loop(destination: int) -> None:
    route = plan_route(LOOP, destination)
    out = [route.outbound.start, *[s.junction for s in route.outbound.steps], route.outbound.end]
    back = [route.back.start, *[s.junction for s in route.back.steps], route.back.end]
    assert out[0] == "S" and out[-1] == back[0] == f"T{destination}" and back[-1] == "S"
    assert back != out[::-1]  # not the same way back: the loop is one-way
    full = out + back[1:]
    for a, b in zip(full, full[1:], strict=False):
        edge = next(e for e in LOOP.edges_at(a) if e.other(a) == b)
        assert edge.leads_from(a), f"{a}->{b} drives a one-way path the wrong way"
    assert route.outbound.length_mm + route.back.length_mm == pytest.approx(4862.0, abs=5.0)


def test_a_one_way_path_is_not_driven_backwards() -> None:
    with pytest.raises(RouteError, match="one-way"):
        leg_along(LOOP, ["J2", "J1"])
    assert plan_path(LOOP, "J2", "J1")[-2:] == ["Q4", "J1"]  # the long way round
    with pytest.raises(RouteError, match="not in map"):
        plan_path(LOOP, "S", "X9")


def test_the_tree_maps_are_planned_as_before() -> None:
    cell = load_map(default_map_path())
    route = plan_route(cell, 3)
    assert [s.junction for s in route.back.steps] == [s.junction for s in route.outbound.steps][
        ::-1
    ]


LOOP_TEXT = loop_map_path().read_text(encoding="utf-8")


def test_a_bad_one_way_flag_is_refused_with_its_place() -> None:
    text = LOOP_TEXT.replace(
        "{points: [J1, J2], one_way: true}", "{points: [J1, J2], one_way: yes please}"
    )
    with pytest.raises(MapError, match=r"paths\[0\]\.one_way.*expected true or false"):
        parse_map(text, "loop-bad.yaml")


def test_a_map_whose_source_cannot_be_reached_again_is_refused() -> None:
    # the source spur made one-way out of the source: no robot could ever come back
    text = LOOP_TEXT.replace("  - {points: [Q0, S]}", "  - {points: [S, Q0], one_way: true}")
    with pytest.raises(MapError, match="the source is not reachable from terminal"):
        parse_map(text, "loop-trap.yaml")


@pytest.mark.slow
def test_a_leg_round_the_loop_is_driven_in_the_sim() -> None:
    world = SimWorld(LOOP, seed=4)
    runner = build_sim_runner(AgvConfig(), world, "http://127.0.0.1:9")
    leg = plan_route(LOOP, 2).outbound  # right at Q0, straight past two spurs, the corner, J1
    runner.drive(follow_leg(runner.context(1), leg), JobResult(index=1, started_s=world.time_s))
    end = np.asarray(leg.polyline_mm[-1])
    heading = leg.end_heading_rad
    stop = end - 89.8 * np.array([math.cos(heading), math.sin(heading)])
    assert math.dist((world.pose.x_mm, world.pose.y_mm), stop) < 10.0
