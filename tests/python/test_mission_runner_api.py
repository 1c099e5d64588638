"""The mission runner's inner API (MissionRunner.tune, set_hold, observe), the dead
reckoning's soft correction toward the tape, and the map fix a leg's phases pass on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv.config import AgvConfig, ConfigError
from agv.edge_client import Delivery
from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.job import JobResult, MissionRunner
from agv.mission.observer import SeenFrame, TickRecord
from agv.mission.route_runner import MapFix
from agv.mission.states import MissionState, Transition
from agv.mission.ticks import STAND_AND_LOOK, STOP, Behaviour, MissionAbortError
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner

UNUSED_EDGE = "http://127.0.0.1:9"  # these tests never ask the edge server


def sim_runner() -> MissionRunner:
    world = SimWorld(None, seed=2)
    runner = build_sim_runner(AgvConfig(), world, UNUSED_EDGE)
    runner.reset_pose(*world.cell_map.source_pose())  # on the tape at the source
    return runner


def look_twice() -> Behaviour:
    """Two ticks standing and looking, then one blind, then done."""
    yield STAND_AND_LOOK
    yield STAND_AND_LOOK
    yield STOP
    return "looked"


class Recorder:
    """A MissionObserver that keeps what it is shown."""

    def __init__(self) -> None:
        self.ticks: list[TickRecord] = []
        self.frames: list[SeenFrame] = []
        self.states: list[Transition] = []
        self.deliveries: list[Delivery] = []

    def on_tick(self, record: TickRecord) -> None:
        self.ticks.append(record)

    def on_frame(self, frame: SeenFrame) -> None:
        self.frames.append(frame)

    def on_state(self, transition: Transition) -> None:
        self.states.append(transition)

    def on_delivery(self, delivery: Delivery) -> None:
        self.deliveries.append(delivery)


def test_tune_sets_the_gains_and_the_cruise_speed_and_keeps_what_is_not_given() -> None:
    runner = sim_runner()
    runner.tune(kp=1.5, kd=0.25)
    control = runner.config.control
    assert (control.kp, control.ki, control.kd) == (1.5, 0.0, 0.25)
    assert runner.follower.gains == (1.5, 0.0, 0.25)
    runner.tune(cruise_speed_mm_s=90.0)
    assert control.cruise_speed_mm_s == 90.0 and runner.follower.gains == (1.5, 0.0, 0.25)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"kp": 5.5}, r"control\.kp=5\.5 is outside \[0, 5\]"),
        ({"kp": 1.2, "cruise_speed_mm_s": 300.0}, r"control\.cruise_speed_mm_s=300\.0 is outside"),
        ({"ki": math.nan}, r"control\.ki=nan must be a finite number in \[0, 2\]"),
    ],
)
def test_tune_refuses_a_value_outside_its_range_and_then_changes_nothing(
    values: dict[str, float], message: str
) -> None:
    runner = sim_runner()
    with pytest.raises(ConfigError, match=message):
        runner.tune(**values)
    control = runner.config.control
    assert (control.kp, control.ki, control.cruise_speed_mm_s) == (1.0, 0.0, 150.0)
    assert runner.follower.gains == (1.0, 0.0, 1.0)


def test_an_observer_gets_each_tick_each_looked_at_frame_and_each_state_change() -> None:
    runner = sim_runner()
    recorder = Recorder()
    runner.observe(recorder)
    outcome = runner.drive(look_twice(), JobResult(index=1, started_s=0.0))
    assert outcome == "looked"
    assert [tick.command for tick in recorder.ticks] == [STAND_AND_LOOK, STOP]
    assert len(recorder.frames) == 2  # the blind tick's frame was not looked at
    frame = recorder.frames[0]
    assert frame.t_s == recorder.ticks[0].t_s and frame.observation.path_found
    assert frame.observation is recorder.ticks[0].observation
    overlay = frame.overlay_bgr()
    assert overlay.shape == frame.image_bgr.shape and not np.array_equal(overlay, frame.image_bgr)
    runner.context(7).change(MissionState.PICK, "at the source")
    assert [(t.job, t.target, t.reason) for t in recorder.states] == [
        (7, MissionState.PICK, "at the source")
    ]


def test_the_hold_is_asked_every_tick_and_its_stop_aborts_the_drive() -> None:
    runner = sim_runner()
    asked: list[int] = []

    def hold() -> float:
        asked.append(1)
        if len(asked) == 2:
            raise MissionAbortError("stopped by the operator")
        return 0.0

    runner.set_hold(hold)
    with pytest.raises(MissionAbortError, match="stopped by the operator"):
        runner.drive(look_twice(), JobResult(index=1, started_s=0.0))
    assert len(asked) == 2
    runner.set_hold(None)
    assert runner.drive(look_twice(), JobResult(index=1, started_s=0.0)) == "looked"
    assert len(asked) == 2


def test_pull_toward_moves_a_fraction_of_the_way_and_turns_the_short_way() -> None:
    dr = DeadReckoning(Pose(0.0, 10.0, 0.3), 250.0, 150.0, lag_s=0.0)
    dr.pull_toward(0.0, 0.0, 0.0, 0.5)
    assert (dr.pose.x_mm, dr.pose.y_mm, dr.pose.heading_rad) == pytest.approx((0.0, 5.0, 0.15))
    dr.correct(0.0, 0.0, 3.1)
    dr.pull_toward(0.0, 0.0, -3.1, 0.5)  # across +-pi: 0.083 rad further, not 6.2 rad back
    assert dr.pose.heading_rad == pytest.approx(3.1 + 0.5 * (2.0 * math.pi - 6.2))
    assert dr.travelled_mm == 0.0


def test_a_map_fix_gives_the_arc_position_of_later_travel() -> None:
    fix = MapFix(s_mm=300.0, travelled_mm=1250.0)
    assert fix.s_at(1250.0) == 300.0 and fix.s_at(1400.0) == 450.0
