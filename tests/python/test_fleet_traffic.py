"""Traffic control by block reservation: never two robots on one node or edge, stretches
released only to safe stops, blocks freed behind a robot, and deadlocks found. A seeded
discrete run on the default map drives robots block by block and checks it all the way."""

from __future__ import annotations

import random

import pytest

from agv.fleet.traffic import Traffic, TrafficError, blocks_of, edge_block
from agv.map import load_map, plan_route
from agv.map.format import default_map_path

CELL = load_map(default_map_path())
SAFE = [n for n in CELL.nodes if len(CELL.edges_at(n)) == 1]  # S and the four terminals


def path_to(destination: int) -> list[str]:
    return [
        CELL.source,
        *[s.junction for s in plan_route(CELL, destination).outbound.steps],
        CELL.destinations[destination],
    ]


def test_blocks_are_nodes_and_edges_in_driving_order() -> None:
    assert blocks_of(["S", "J1", "T1"]) == ["S", "J1|S", "J1", "J1|T1", "T1"]
    assert edge_block("T1", "J1") == edge_block("J1", "T1")
    assert SAFE == ["S", "T1", "T2", "T3", "T4"]
    assert path_to(2) == ["S", "J1", "J2", "T2"]


def test_a_stretch_is_released_to_a_safe_stop_only_when_free() -> None:
    t = Traffic(SAFE)
    t.place("a", "S")
    t.place("b", "T1")
    t.want("a", path_to(2))
    t.want("b", ["T1", "J1", "S"])
    assert t.release("a") == ["S", "J1", "J2", "T2"]
    assert t.release("b") is None and t.blocked_by("b") == {"a"}
    t.passed("a", "J1")
    assert t.release("b") is None  # a still holds J1 and the edge beyond it
    t.passed("a", "J2")
    assert t.release("b") == ["T1", "J1", "S"]
    assert t.holder["S"] == "b" and t.holder["J2"] == "a" and "J1|S" not in t.robots["a"].held


def test_head_on_waits_are_a_deadlock() -> None:
    t = Traffic(SAFE)
    t.place("a", "S")
    t.place("b", "T1")
    t.want("a", path_to(1))
    t.want("b", ["T1", "J1", "S"])
    assert t.release("a") is None and t.release("b") is None
    assert t.deadlocked() == [["a", "b"]]


def test_requests_that_make_no_sense_are_refused_by_name() -> None:
    t = Traffic(SAFE)
    t.place("a", "S")
    with pytest.raises(TrafficError, match="holds"):
        t.place("b", "S")
    with pytest.raises(TrafficError, match="must start there"):
        t.want("a", ["J1", "T1"])
    with pytest.raises(TrafficError, match="unknown robot"):
        t.release("zz")
    t.want("a", path_to(1))
    t.release("a")
    with pytest.raises(TrafficError, match="not on its released path"):
        t.passed("a", "T2")
    with pytest.raises(TrafficError, match="still on its way"):
        t.want("a", ["S"])


@pytest.mark.parametrize("robots", [1, 2, 3, 4])
def test_a_seeded_run_on_the_default_map_never_shares_a_block_and_never_deadlocks(
    robots: int,
) -> None:
    rng = random.Random(robots)
    t = Traffic(SAFE)
    starts = ["S", "T4", "T3", "T2"][:robots]
    where: dict[str, list[str]] = {}  # the released stretch still to drive, per robot
    for i, node in enumerate(starts):
        t.place(f"r{i}", node)
    carrying = {f"r{i}": False for i in range(robots)}
    delivered, steps = 0, 0
    while delivered < 12:
        steps += 1
        assert steps < 2000, f"no progress: {t.deadlocked()}"
        for robot, state in t.robots.items():
            if where.get(robot):
                continue  # driving
            if state.released_to < len(state.path) - 1:
                stretch = t.release(robot)  # waiting for a block to come free
                if stretch:
                    where[robot] = stretch[1:]
                continue
            if state.at == "S" and not carrying[robot]:
                free = [d for d in range(1, 5) if t.holder.get(CELL.destinations[d]) is None]
                if free:  # the job goes only to a free spur: nobody can be shut in
                    t.want(robot, path_to(rng.choice(free)))
                    carrying[robot] = True
            elif state.at != "S" and carrying[robot]:
                carrying[robot] = False  # placed the object at the terminal
                delivered += 1
            elif state.at != "S" and t.holder.get("S") is None:
                t.want(robot, list(reversed(path_to(int(state.at[1:])))))
        for robot in list(where):
            if where[robot]:
                t.passed(robot, where[robot].pop(0))  # one node per step
        occupied = [t.robots[r].at for r in t.robots]
        assert len(set(occupied)) == len(occupied)
        assert not t.deadlocked()
