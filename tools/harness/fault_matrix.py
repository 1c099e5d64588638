"""Fault injection in the simulated cell: each fault a short scenario on one job to
the nearest destination, judged from the simulation's ground truth (harness.fault_judge).

`FAULTS` maps a fault's name to its scenario; each takes an optional running `EdgeCell` (the
sim world, its camera server and a real edge server on loopback; the edge faults start their
own without one) and returns a FaultOutcome. `run_all()` runs them all on one EdgeCell.
Faults that are not about the edge server ask a stand-in that knows the true drop point, so
the fault under test is the only thing that can go wrong.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from agv.config import AgvConfig, apply_overrides
from agv.edge_client import Delivery
from agv.hardware.interface import HardwareError
from agv.hardware.sim import SimArm, SimClock
from agv.map import CellMap, default_map_path, parse_map, wrap_angle
from agv.mission.job import JobResult, MissionRunner, TickRecord
from agv.mission.states import MissionState, Transition
from agv.mission.ticks import WheelCommand
from agv.sim.config import DriveConfig, SimConfig
from agv.sim.drop_areas import DropAreaTruth
from agv.sim.light_conditions import HARSH
from agv.sim.lighting import Lighting
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner
from harness.fault_judge import (
    FaultOutcome,
    JobTruth,
    Outcome,
    judge,
    object_checks,
    placement_error_mm,
    robot_stopped,
)
from harness.outage_proxy import OutageProxy

DESTINATION = 1  # the nearest destination: the shortest job (about 40 s simulated)
AREA_SEED = 5
WORLD_SEED = 3
NO_EDGE_URL = "http://127.0.0.1:9"  # never asked: the stand-in answers
FAULT_AFTER_S = 2.0  # faults mid-drive strike this long after the line following starts
STOP_WITHIN_S = 0.2  # the wheels must be off this soon after the camera stops (sim time)
MOVING_MM_S = 5.0  # a camera fault must strike a robot moving at least this fast (truth)
GAP_PATH = "- {points: [S, J1]}"  # the default map's first stretch (560 mm, the source's)
# how close to the true drop point a delivery under the fault must place (mm)
SLIP_TOLERANCE_MM = {0.15: 8.0, 0.25: 10.0}
LIGHT_TOLERANCE_MM = 6.0


class TruthEdge:
    """A stand-in for the edge server that gives the true drop point of the laid area."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        """The true drop point of the first laid area not excluded (or of `destination`)."""
        excluded = set(exclude)
        areas = self.world.drop_areas
        k = destination if destination is not None else min(set(areas) - excluded)
        area = areas[k]
        x_mm, y_mm = area.drop_point_mm
        return Delivery(k, x_mm, y_mm, area.radius_mm, 1.0, "truth")


class EdgeCell:
    """The sim world with its camera server and a real edge server (`python -m edge`)."""

    def __init__(self, seed: int = WORLD_SEED, out_dir: Path | None = None) -> None:
        from agv.wiring.system import start_system

        self._tmp = None if out_dir is not None else Path(tempfile.mkdtemp(prefix="agv-faults-"))
        self.system = start_system(None, seed, SimConfig(), out_dir or self._tmp or Path("."))
        assert self.system.world is not None
        self.world: SimWorld = self.system.world
        self.edge_url = self.system.edge_url

    def fresh(self) -> None:
        """Clear the cell for the next scenario: no areas, no objects, robot at the source."""
        self.world.clear_objects()
        self.world.clear_drop_areas()
        self.world.set_wheels(0.0, 0.0)
        self.world.set_pose(*self.world.cell_map.source_pose())

    def close(self) -> None:
        """Stop the servers, remove the temporary folder."""
        self.system.close()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> EdgeCell:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


@dataclasses.dataclass
class Rig:
    """One scenario's runner on its world, the laid area, and where the truth starts."""

    world: SimWorld
    runner: MissionRunner
    arm: SimArm
    clock: SimClock
    area: DropAreaTruth
    started_s: float
    objects_before: int = 0

    def run_job(self, index: int = 1) -> JobResult:
        """One job; the objects placed before it are not its."""
        self.objects_before = len(self.world.objects)
        return self.runner.run_job(index, exclude=[])

    def truth(self, result: JobResult) -> JobTruth:
        """What the world says about the job just run."""
        return JobTruth(
            delivered=result.delivered,
            placed_by_mission=result.placed_at_robot_mm is not None,
            holding=self.arm.holding,
            new_objects=tuple(self.world.objects[self.objects_before :]),
            area=self.area,
        )

    def sim_time_s(self) -> float:
        """Simulated seconds since the scenario started."""
        return self.world.time_s - self.started_s

    def on_state(self, state: MissionState, call: Callable[[Transition], None]) -> None:
        """Call `call` with every change into `state`."""
        self.runner.log.listeners.append(lambda t: call(t) if t.target == state else None)


def make_rig(
    world: SimWorld,
    config: AgvConfig | None = None,
    edge_url: str | None = None,
    region_mm: tuple[float, float, float, float] | None = None,
) -> Rig:
    """A runner on the world, an area laid in DESTINATION; edge_url None: the TruthEdge."""
    runner = build_sim_runner(config or AgvConfig(), world, edge_url or NO_EDGE_URL)
    if edge_url is None:
        runner.edge = TruthEdge(world)
    area = world.lay_drop_area(DESTINATION, np.random.default_rng(AREA_SEED), region_mm=region_mm)
    arm, clock = runner.robot.arm, runner.robot.clock
    assert isinstance(arm, SimArm) and isinstance(clock, SimClock)
    return Rig(world, runner, arm, clock, area, world.time_s)


def outcome_text(result: JobResult) -> str:
    """The job's end in a few words."""
    if result.delivered:
        return f"delivered to destination {result.destination} in {result.job_time_s:.1f} s"
    return f"aborted after {result.job_time_s:.1f} s: {result.reason}"


def verdict(
    name: str, rig: Rig, result: JobResult, checks: dict[str, bool], note: str = ""
) -> FaultOutcome:
    """Judge the job just run on the rig."""
    truth = rig.truth(result)
    error_mm = placement_error_mm(truth)
    detail = outcome_text(result)
    if error_mm is not None:
        detail += f", placed {error_mm:.1f} mm from the true drop point"
    detail += f"; {note}" if note else ""
    return judge(name, rig.world, truth, detail, rig.sim_time_s(), checks)


def guarded(name: str, scenario: Callable[..., FaultOutcome]) -> Callable[..., FaultOutcome]:
    """The scenario, with any exception that escapes it turned into a "failed" outcome."""

    @functools.wraps(scenario)
    def run(*args: Any, **kwargs: Any) -> FaultOutcome:
        try:
            return scenario(*args, **kwargs)
        except Exception as error:  # the verdict on a crash: failed, with what escaped
            detail = f"exception escaped: {type(error).__name__}: {error}"
            return FaultOutcome(name, "failed", detail, 0.0, {"no_exception": False})

    return run


def _cell_or_own(cell: EdgeCell | None) -> tuple[EdgeCell, bool]:
    """The given EdgeCell made fresh, or a new one that the caller must close."""
    if cell is not None:
        cell.fresh()
        return cell, False
    return EdgeCell(), True


def at_source(world: SimWorld) -> bool:
    """The robot stands at the source pose (within 1 mm and 0.01 rad)."""
    x_mm, y_mm, heading_rad = world.cell_map.source_pose()
    pose = world.pose
    turned = abs(wrap_angle(pose.heading_rad - heading_rad))
    return math.hypot(pose.x_mm - x_mm, pose.y_mm - y_mm) < 1.0 and turned < 0.01


# --- the edge server --------------------------------------------------------------------------
def edge_down_then_back(
    cell: EdgeCell | None = None, refuse_s: float = 1.5, unavailable_s: float = 1.5
) -> FaultOutcome:
    """The edge server refuses connections, then answers 503, then serves: the robot waits
    at the source holding the object (default retry policy), then delivers."""
    own, close = _cell_or_own(cell)
    try:
        with OutageProxy(own.edge_url, refuse_s, unavailable_s) as proxy:
            rig = make_rig(own.world, edge_url=proxy.start())
            answered: list[bool] = []
            rig.runner.delivery_listeners.append(
                lambda _d: answered.append(at_source(rig.world) and rig.arm.holding)
            )
            result = rig.run_job()
            counts = dict(proxy.counts)
        checks = {
            "outage_seen_resets": counts["reset"] > 0,
            "outage_seen_503s": counts["unavailable"] > 0,
            "answered_while_at_source_holding": answered == [True],
        }
        times = {t.target: t.t_s for t in reversed(rig.runner.log.transitions)}  # first each
        waited_s = times.get(MissionState.FOLLOW, math.inf) - times[MissionState.REQUEST]
        checks["waited_at_the_source"] = 1.0 < waited_s < math.inf
        note = f"waited {waited_s:.1f} s at the source; proxy saw {counts}"
        return verdict("edge_down_then_back", rig, result, checks, note)
    finally:
        if close:
            own.close()


def edge_down_for_good(cell: EdgeCell | None = None) -> FaultOutcome:
    """The edge server never answers: the job aborts at the source with the object held;
    the run goes on: once the server is back the next job delivers the held object."""
    config = apply_overrides(
        AgvConfig(),
        ["edge.attempts=2", "edge.backoff_initial_s=0.05", "edge_wait.total_s=2.0",
         "edge_wait.retry_period_s=0.5"],
    )  # fmt: skip
    own, close = _cell_or_own(cell)
    try:
        with OutageProxy(own.edge_url, math.inf) as proxy:
            rig = make_rig(own.world, config, edge_url=proxy.start())
            first = rig.run_job(1)
            checks = {
                "still_at_source": at_source(rig.world),
                "reason_says_unavailable": "edge server unavailable" in first.reason,
                **robot_stopped(rig.world),
                **object_checks(rig.truth(first)),
            }
            first_time_s = rig.sim_time_s()
            proxy.recover()
            second = rig.run_job(2)
        picks = [t.reason for t in rig.runner.log.transitions if t.target == MissionState.PICK]
        checks["next_job_kept_the_held_object"] = "still held" in picks[-1]
        nxt = verdict("edge_down_for_good", rig, second, {})
        checks.update({f"next_job_{k}": v for k, v in nxt.checks.items()})
        checks["next_job_delivered"] = nxt.outcome == "recovered"
        outcome: Outcome = "safe_stop" if not first.delivered and all(checks.values()) else "failed"
        detail = f"{outcome_text(first)}; next job: {nxt.detail}"
        if outcome == "failed":
            detail += " [failed: " + ", ".join(k for k, ok in checks.items() if not ok) + "]"
        return FaultOutcome("edge_down_for_good", outcome, detail, first_time_s, checks)
    finally:
        if close:
            own.close()


def unreachable_drop_point(
    cell: EdgeCell | None = None, creep_max_mm: float = 60.0
) -> FaultOutcome:
    """The real edge server gives the centre of an area at the far side of the square, which
    needs more creep than the cell allows: the robot creeps the most, then refuses."""
    config = apply_overrides(AgvConfig(), [f"placement.creep_max_mm={creep_max_mm}"])
    own, close = _cell_or_own(cell)
    try:
        far_side = (70.0, 190.0, 210.0, 275.0)  # square-local: the side away from the tape
        rig = make_rig(own.world, config, edge_url=own.edge_url, region_mm=far_side)
        result = rig.run_job()
        creeps = [t.reason for t in rig.runner.log.transitions if t.target == MissionState.CREEP]
        checks = {
            "crept_the_most_allowed": abs(result.creep_mm) == creep_max_mm,
            "creep_said_it_was_the_most": bool(creeps) and "the most" in creeps[0],
            "refusal_names_the_miss": "out of reach" in result.reason and "short" in result.reason,
            "state_aborted": rig.runner.log.state == MissionState.ABORTED,
        }
        return verdict("unreachable_drop_point", rig, result, checks)
    finally:
        if close:
            own.close()


# --- the onboard camera -----------------------------------------------------------------------
class CameraFault:
    """Wraps the runner's frame source: from `after_s` after the mission first enters `state`
    (whose reason contains `reason_has`; by default FAULT_AFTER_S into the line following) the
    camera delivers nothing (None) for `stop_s` (math.inf: for good), or its read hangs for
    `hang_s` and fails. Measured from the world's truth: the fault's start in sim time (the
    frames stop then, whether or not the mission reads one at that moment), the last frame
    delivered before it, the first zero wheel command after it (the loop's stop at a tick, or
    the watchdog's after a physics step) and what the robot was doing when it struck."""

    def __init__(
        self,
        rig: Rig,
        stop_s: float = math.inf,
        hang_s: float = 0.0,
        state: MissionState = MissionState.FOLLOW,
        after_s: float = FAULT_AFTER_S,
        reason_has: str = "",
    ) -> None:
        self.rig = rig
        self.stop_s = stop_s
        self.hang_s = hang_s
        self.after_s = after_s
        self.reason_has = reason_has
        self.strike_at_s: float | None = None  # the fault's start: frames stop from here
        self.struck = False  # the world's time reached strike_at_s
        self.last_frame_s: float | None = None  # the last frame delivered before the strike
        self.wheels_off_s: float | None = None  # the first zero command at or after the strike
        self.wheels_on_again_s: float | None = None  # the first motion command after that
        self.speed_after_mm_s: float | None = None  # the true speed 0.4 s after the stop
        self.at_strike: StrikeMoment | None = None
        self._last_command: WheelCommand | None = None
        self._inner = rig.runner.frame_source
        rig.runner.frame_source = self.read
        rig.on_state(state, self._arm_fault)
        rig.runner.tick_listeners.append(self._note_command)
        self._set_wheels = rig.world.set_wheels
        rig.world.set_wheels = self._record_wheels  # type: ignore[method-assign]
        rig.clock.after_step.append(self._watch)

    def _arm_fault(self, transition: Transition) -> None:
        if self.strike_at_s is None and self.reason_has in transition.reason:
            self.strike_at_s = transition.t_s + self.after_s

    def _note_command(self, record: TickRecord) -> None:
        self._last_command = record.command

    def in_fault(self, t_s: float) -> bool:
        """The camera delivers nothing at t_s."""
        start_s = self.strike_at_s
        return start_s is not None and start_s <= t_s < start_s + self.stop_s

    def read(self, t_s: float) -> Any:
        """The frame, or none while the fault lasts."""
        if self.in_fault(t_s):
            if self.hang_s > 0.0:
                self.rig.clock.sleep_until(t_s + self.hang_s)  # the loop is stuck in the read
                raise HardwareError(f"camera read hung for {self.hang_s:g} s")
            return None
        frame = self._inner(t_s)
        if frame is not None and not self.struck:
            self.last_frame_s = t_s
        return frame

    def _record_wheels(self, left: float, right: float) -> None:
        """The world's set_wheels, noting the world's time of the first zero command at or
        after the strike, and of the first motion command after that."""
        self._set_wheels(left, right)
        start_s, t_s = self.strike_at_s, self.rig.world.time_s
        if start_s is None or t_s < start_s:
            return
        if self.wheels_off_s is None:
            if left == right == 0.0:
                self.wheels_off_s = t_s
        elif self.wheels_on_again_s is None and (left != 0.0 or right != 0.0):
            self.wheels_on_again_s = t_s

    def _watch(self, t_s: float) -> None:
        start_s = self.strike_at_s
        if start_s is not None and not self.struck and t_s >= start_s:
            self.struck = True
            command = self._last_command
            self.at_strike = StrikeMoment(
                self.rig.runner.log.state,
                max(abs(v) for v in self.rig.world.track_speeds_mm_s),
                command is not None and command.look,
                command is not None and command.left == command.right,
            )
        off_s = self.wheels_off_s
        if off_s is not None and self.speed_after_mm_s is None and t_s >= off_s + 0.4:
            self.speed_after_mm_s = max(abs(v) for v in self.rig.world.track_speeds_mm_s)

    def delay_s(self) -> float:
        """Simulated seconds from the fault's start to the wheels off (inf if never)."""
        if self.strike_at_s is None or self.wheels_off_s is None:
            return math.inf
        return self.wheels_off_s - self.strike_at_s

    def since_frame_s(self) -> float:
        """Simulated seconds from the last frame delivered to the wheels off (inf if never)."""
        if self.last_frame_s is None or self.wheels_off_s is None:
            return math.inf
        return self.wheels_off_s - self.last_frame_s

    def checks(self) -> dict[str, bool]:
        """The fault struck a moving robot, the wheels went off within STOP_WITHIN_S of its
        start and stayed off while it lasted, the robot came to rest."""
        end_s = (self.strike_at_s or 0.0) + self.stop_s
        on_again_s = self.wheels_on_again_s
        return {
            "fault_struck_moving": self.at_strike is not None
            and self.at_strike.speed_mm_s > MOVING_MM_S,
            "wheels_off_within_200ms": self.delay_s() <= STOP_WITHIN_S + 1e-9,
            "wheels_off_while_no_frames": on_again_s is None or on_again_s >= end_s,
            # measured when the job went on past the stop (else the judge's rest checks hold)
            "at_rest_400ms_later": self.speed_after_mm_s is None or self.speed_after_mm_s < 2.0,
        }

    def note(self) -> str:
        """The measured stop, for the detail."""
        moment = self.at_strike
        where = "" if moment is None else f"struck {moment}; "
        return (
            f"{where}wheels off {1e3 * self.delay_s():.0f} ms after the camera stopped, "
            f"{1e3 * self.since_frame_s():.0f} ms after its last frame (sim time)"
        )


@dataclasses.dataclass(frozen=True)
class StrikeMoment:
    """What the robot was doing when a camera fault struck (the world's truth, the last
    command the loop sent)."""

    state: MissionState
    speed_mm_s: float  # the faster track's true speed
    looking: bool  # the command wanted a frame (False: a blind phase)
    straight: bool  # both tracks commanded alike (not steered by the line, not turning)

    def __str__(self) -> str:
        sight = "looking" if self.looking else "blind"
        return f"in {self.state.value}, {sight}, at {self.speed_mm_s:.0f} mm/s"


def frames_stop_checks(
    fault: CameraFault, result: JobResult, state: MissionState, looking: bool
) -> dict[str, bool]:
    """The CameraFault's checks, that it struck the phase it names (`state`, a phase that
    looks or a blind one), and that the job aborted for the camera."""
    moment = fault.at_strike
    phase = f"struck_in_{state.value}_{'looking' if looking else 'blind'}"
    return {
        **fault.checks(),
        phase: moment is not None and moment.state == state and moment.looking == looking,
        "aborted_for_no_frames": "no camera frame" in result.reason,
    }


def camera_frames_stop(
    name: str = "camera_frames_stop",
    state: MissionState = MissionState.FOLLOW,
    after_s: float = FAULT_AFTER_S,
    looking: bool = True,
) -> FaultOutcome:
    """Frames stop for good `after_s` into `state` (by default mid line following): wheels off
    within 200 ms of the fault's start, then the job aborts holding the object."""
    rig = make_rig(SimWorld(None, seed=WORLD_SEED))
    fault = CameraFault(rig, state=state, after_s=after_s)
    result = rig.run_job()
    checks = frames_stop_checks(fault, result, state, looking)
    return verdict(name, rig, result, checks, fault.note())


def camera_frames_stop_at_junction(after_s: float = 1.0) -> FaultOutcome:
    """Frames stop for good while the robot drives blind onto the junction (the dead-reckoned
    approach after the junction was seen: about 2.4 s that want no frame)."""
    return camera_frames_stop(
        "camera_frames_stop_at_junction", MissionState.JUNCTION, after_s, looking=False
    )


def camera_frames_stop_in_turn(after_s: float = 0.8) -> FaultOutcome:
    """Frames stop for good in the blind part of the turn at the junction (before the line may
    close it): the turn stops within 200 ms of the fault's start, and the job aborts."""
    return camera_frames_stop(
        "camera_frames_stop_in_turn", MissionState.TURN, after_s, looking=False
    )


def camera_frames_stop_at_terminal(after_s: float = 2.55) -> FaultOutcome:
    """Frames stop for good on the last stretch before the terminal, driven straight on
    (whatever lies beyond the tape end must not steer): stopped short of it, object held."""
    rig = make_rig(SimWorld(None, seed=WORLD_SEED))
    fault = CameraFault(rig, after_s=after_s, reason_has="after the turn")
    result = rig.run_job()
    checks = frames_stop_checks(fault, result, MissionState.FOLLOW, looking=True)
    moment = fault.at_strike
    states = [t.target for t in rig.runner.log.transitions]
    checks["struck_driving_straight_to_the_end"] = moment is not None and moment.straight
    checks["stopped_short_of_the_terminal"] = MissionState.TERMINAL not in states
    return verdict("camera_frames_stop_at_terminal", rig, result, checks, fault.note())


def camera_read_hangs(hang_s: float = 1.0) -> FaultOutcome:
    """The camera read blocks the loop mid-drive: the motor watchdog stops the wheels."""
    rig = make_rig(SimWorld(None, seed=WORLD_SEED))
    fault = CameraFault(rig, hang_s=hang_s)
    result = rig.run_job()
    checks = {
        **fault.checks(),
        "watchdog_tripped": rig.runner.wheels.trips >= 1,
        "aborted_for_the_camera": "camera read hung" in result.reason,
    }
    return verdict("camera_read_hangs", rig, result, checks, fault.note())


def camera_dropout_brief(stop_s: float = 0.5) -> FaultOutcome:
    """Frames stop for half a second mid-drive: the robot stops, then goes on and delivers."""
    rig = make_rig(SimWorld(None, seed=WORLD_SEED))
    fault = CameraFault(rig, stop_s=stop_s)
    result = rig.run_job()
    checks = dict(fault.checks())
    checks.pop("at_rest_400ms_later")  # it drives on after the dropout
    return verdict("camera_dropout_brief", rig, result, checks, fault.note())


# --- the tape ---------------------------------------------------------------------------------
def gap_map(start_mm: float, length_mm: float) -> CellMap:
    """The default map with a tape gap on the source's stretch (start_mm from the source)."""
    text = default_map_path().read_text()
    if GAP_PATH not in text:
        raise ValueError(f"the default map has no path {GAP_PATH!r} to put a gap on")
    gapped = f"- {{points: [S, J1], gaps_mm: [[{start_mm:g}, {length_mm:g}]]}}"
    return parse_map(text.replace(GAP_PATH, gapped), f"default map, gap {length_mm:g} mm")


def tape_gap(name: str, start_mm: float, length_mm: float) -> FaultOutcome:
    """A gap in the tape on the way out (and back)."""
    rig = make_rig(SimWorld(gap_map(start_mm, length_mm), seed=WORLD_SEED))
    result = rig.run_job()
    searched = any(t.target == MissionState.SEARCH for t in rig.runner.log.transitions)
    checks: dict[str, bool] = {}
    if not result.delivered:
        checks = {"searched_first": searched, "aborted_line_lost": "line lost" in result.reason}
    note = "searched for the line" if searched else "bridged the gap"
    return verdict(name, rig, result, checks, note)


# --- the drive and the light ------------------------------------------------------------------
def delivered_within(rig: Rig, result: JobResult, tolerance_mm: float) -> dict[str, bool]:
    """The job delivered, and placed within tolerance_mm of the true drop point."""
    error_mm = placement_error_mm(rig.truth(result))
    within = error_mm is not None and error_mm <= tolerance_mm
    return {"delivered": result.delivered, f"placed_within_{tolerance_mm:g}_mm": within}


def fix_note(result: JobResult) -> str:
    """The visual fixes at the tape ends: how many were applied, the worst residual."""
    applied = [f for f in result.visual_fixes if f.applied and f.residual_mm is not None]
    worst = max((f.residual_mm or 0.0 for f in applied), default=float("nan"))
    return f"{len(applied)}/{len(result.visual_fixes)} visual fixes, residual <= {worst:.2f} mm"


def wheel_slip(slip: float = 0.25, name: str = "wheel_slip") -> FaultOutcome:
    """The tracks lose `slip` of their speed to the ground (plus noise): delivered within
    SLIP_TOLERANCE_MM of the true drop point."""
    drive = DriveConfig(slip=slip, speed_noise=0.02, yaw_noise_rad_s=0.01)
    rig = make_rig(SimWorld(None, seed=WORLD_SEED, config=SimConfig(drive=drive)))
    result = rig.run_job()
    tolerance_mm = SLIP_TOLERANCE_MM[slip]
    checks = delivered_within(rig, result, tolerance_mm)
    note = f"slip {slip:.0%}, tolerance {tolerance_mm:g} mm; {fix_note(result)}"
    return verdict(name, rig, result, checks, note)


def lighting(name: str, condition: str) -> FaultOutcome:
    """The whole job under one named light condition (agv.sim.light_conditions): delivered
    within LIGHT_TOLERANCE_MM of the true drop point."""
    sim = SimConfig(light_condition=condition)
    rig = make_rig(SimWorld(None, seed=WORLD_SEED, config=sim))
    result = rig.run_job()
    checks = delivered_within(rig, result, LIGHT_TOLERANCE_MM)
    note = f"{condition}, tolerance {LIGHT_TOLERANCE_MM:g} mm; {fix_note(result)}"
    return verdict(name, rig, result, checks, note)


def _light_row(condition: str) -> Callable[..., FaultOutcome]:
    """The fault matrix's row of one harsh light condition."""
    return lambda cell=None: lighting(f"lighting_{condition}", condition)


def lighting_sudden_change(after_s: float = 2.5) -> FaultOutcome:
    """Normal light, then mid-drive the room goes dim with a hard shadow and a bright patch."""
    rig = make_rig(SimWorld(None, seed=WORLD_SEED, config=SimConfig(lighting=Lighting())))
    change_at: list[float] = []
    rig.on_state(
        MissionState.FOLLOW, lambda t: change_at.append(t.t_s + after_s) if not change_at else None
    )
    changed: list[float] = []

    def switch(record: TickRecord) -> None:
        if change_at and not changed and record.t_s >= change_at[0]:
            changed.append(record.t_s)
            rig.world.set_lighting(SUDDEN_LIGHT)

    rig.runner.tick_listeners.append(switch)
    result = rig.run_job()
    return verdict("lighting_sudden_change", rig, result, {"light_changed": bool(changed)})


SUDDEN_LIGHT = Lighting(
    exposure=0.4,
    gradient_per_m=(0.3, 0.0),
    spots=((0.0, -400.0, 150.0, 0.5), (140.0, -200.0, 150.0, 1.6)),
)

FAULTS: dict[str, Callable[..., FaultOutcome]] = {
    name: guarded(name, scenario)
    for name, scenario in {
        "edge_down_then_back": edge_down_then_back,
        "edge_down_for_good": edge_down_for_good,
        "unreachable_drop_point": unreachable_drop_point,
        "camera_frames_stop": lambda cell=None: camera_frames_stop(),
        "camera_frames_stop_at_junction": lambda cell=None: camera_frames_stop_at_junction(),
        "camera_frames_stop_in_turn": lambda cell=None: camera_frames_stop_in_turn(),
        "camera_frames_stop_at_terminal": lambda cell=None: camera_frames_stop_at_terminal(),
        "camera_read_hangs": lambda cell=None: camera_read_hangs(),
        "camera_dropout_brief": lambda cell=None: camera_dropout_brief(),
        "tape_gap_short": lambda cell=None: tape_gap("tape_gap_short", 250.0, 40.0),
        "tape_gap_long": lambda cell=None: tape_gap("tape_gap_long", 150.0, 300.0),
        "wheel_slip": lambda cell=None: wheel_slip(),
        "wheel_slip_moderate": lambda cell=None: wheel_slip(0.15, "wheel_slip_moderate"),
        "lighting_dim": lambda cell=None: lighting("lighting_dim", "dim"),
        "lighting_glare": lambda cell=None: lighting("lighting_glare", "glare"),
        "lighting_hard_spots": lambda cell=None: lighting("lighting_hard_spots", "hard_spots"),
        "lighting_sudden_change": lambda cell=None: lighting_sudden_change(),
        **{f"lighting_{c}": _light_row(c) for c in HARSH},
    }.items()
}
EDGE_FAULTS = frozenset({"edge_down_then_back", "edge_down_for_good", "unreachable_drop_point"})


def run_all(
    progress: Callable[[str], None] | None = None, names: Iterable[str] | None = None
) -> list[FaultOutcome]:
    """Every fault of FAULTS (or the named ones), the edge ones on one shared EdgeCell;
    progress gets each fault's name before it runs."""
    chosen = list(FAULTS) if names is None else list(names)
    unknown = [n for n in chosen if n not in FAULTS]
    if unknown:
        raise KeyError(f"unknown faults {unknown} (known: {', '.join(FAULTS)})")
    outcomes = []
    cell = EdgeCell() if EDGE_FAULTS.intersection(chosen) else None
    try:
        for name in chosen:
            if progress is not None:
                progress(name)
            scenario = FAULTS[name]
            outcomes.append(scenario(cell=cell) if name in EDGE_FAULTS else scenario())
    finally:
        if cell is not None:
            cell.close()
    return outcomes
