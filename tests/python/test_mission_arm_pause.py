"""The operator's pause and stop reach the arm: pick and place hold at every safe point between
two arm motions (the arm at rest), so a pause or stop pressed while placing holds the object."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import pytest

from agv.config import AgvConfig
from agv.edge_client import Delivery
from agv.mission.job import MissionRunner
from agv.mission.placement import ArmPlanner
from agv.mission.states import MissionState
from agv.mission.ticks import MissionAbortError
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner
from arm.trajectory import JointTrajectory

UNUSED_EDGE = "http://127.0.0.1:9"  # the runner's edge is replaced by a stand-in below


class RecordingArm:
    """An Arm that notes each step (follow, gripper) in one list shared with the pause."""

    def __init__(self, steps: list[str]) -> None:
        self.steps = steps
        self.joints_rad: Sequence[float] = (0.0, 0.0, 0.0)

    def follow(self, trajectory: JointTrajectory) -> None:
        self.steps.append("move")
        self.joints_rad = list(trajectory.final_rad)

    def joint_positions_rad(self) -> Sequence[float]:
        return self.joints_rad

    def set_gripper(self, closed: bool) -> None:
        self.steps.append("close" if closed else "open")


def planner() -> ArmPlanner:
    config = AgvConfig()
    return ArmPlanner(config.arm, config.placement)


def test_place_offers_a_pause_before_every_arm_step() -> None:
    steps: list[str] = []
    planner().place(RecordingArm(steps), 150.0, 0.0, lambda: steps.append("pause"))
    assert steps == ["pause", "move", "pause", "move", "pause", "open", "pause", "move"] + [
        "pause",
        "move",
    ]


def test_pick_offers_a_pause_before_every_arm_step() -> None:
    steps: list[str] = []
    planner().pick(RecordingArm(steps), lambda: steps.append("pause"))
    assert steps == ["pause", "open", "pause", "move", "pause", "close", "pause", "move"]


def test_a_stop_at_a_pause_point_ends_the_place_before_the_release() -> None:
    steps: list[str] = []

    def pause() -> None:
        steps.append("pause")
        if steps.count("pause") == 2:  # above the drop point, before going down
            raise MissionAbortError("stopped by the operator")

    with pytest.raises(MissionAbortError):
        planner().place(RecordingArm(steps), 150.0, 0.0, pause)
    assert steps == ["pause", "move", "pause"] and "open" not in steps


class StandInEdge:
    """The edge server's answer: the true drop point of the area laid."""

    def __init__(self, delivery: Delivery) -> None:
        self.answer = delivery

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        return self.answer


def runner_with_area(seed: int = 5, k: int = 3) -> tuple[MissionRunner, SimWorld]:
    world = SimWorld(None, seed=seed)
    area = world.lay_drop_area(k, seed)
    runner = build_sim_runner(AgvConfig(), world, UNUSED_EDGE)
    runner.reset_pose(*world.cell_map.source_pose())
    x_mm, y_mm = (float(v) for v in area.drop_point_mm)
    runner.edge = StandInEdge(Delivery(k, x_mm, y_mm, float(area.radius_mm), 0.95, "r-1"))
    return runner, world


@pytest.mark.slow
def test_a_pause_while_placing_holds_the_arm_with_the_object_until_it_ends() -> None:
    """Before: the hold was asked only in the drive loop and at stands, so a pause pressed as
    the place began came into effect after the object was down (the hold never ran in PLACE)."""
    runner, world = runner_with_area()
    seen: list[tuple[int, float]] = []  # (objects placed, clock) at each hold in PLACE

    def hold() -> float:
        if runner.log.state is MissionState.PLACE:
            seen.append((len(world.objects), runner.robot.clock.now_s()))
        elif seen:  # the place is over: end the job here, the rest is not under test
            raise MissionAbortError("enough")
        return 0.0

    runner.set_hold(hold)
    result = runner.run_job(1, exclude=())
    assert result.reason == "enough" and len(world.objects) == 1
    # five safe points: above, down, release (object not yet down), up, home
    assert [placed for placed, _ in seen] == [0, 0, 0, 1, 1]
    gaps_s = [b - a for (_, a), (_, b) in zip(seen, seen[1:], strict=False)]
    assert 0.5 < max(gaps_s) < 2.5  # one arm motion (at most ~2.4 s) between two safe points


@pytest.mark.slow
def test_a_stop_while_placing_keeps_the_object_in_the_gripper() -> None:
    """Before: a stop pressed as the place began was seen only after the object was down."""
    runner, world = runner_with_area()

    def hold() -> float:
        if runner.log.state is MissionState.PLACE:
            raise MissionAbortError("stopped by the operator (dashboard)")
        return 0.0

    runner.set_hold(hold)
    result = runner.run_job(1, exclude=())
    assert not result.delivered and "stopped by the operator" in result.reason
    assert runner.log.transitions[-2].target is MissionState.PLACE
    assert world.objects == [] and runner.holding  # never released
    assert world.wheel_commands == (0.0, 0.0)
