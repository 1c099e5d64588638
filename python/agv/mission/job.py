"""One delivery job end to end: pick, ask the edge server, drive, place, U-turn, return."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from agv.config import AgvConfig, check_tuning
from agv.edge_client import RETRY_STATUSES, Delivery, EdgeError
from agv.hardware.interface import HardwareError, Robot
from agv.map import CellMap, Leg, cell_to_robot, plan_route
from agv.mission.camera_watch import CameraWatch
from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.line_follow import LineFollower
from agv.mission.observer import Hold, MissionObserver, SeenFrame, TickRecord
from agv.mission.placement import ArmPlanner, PlacementError
from agv.mission.route_runner import BLIND_CLOSE_FRAMES, DriveContext, follow_leg, turned_since
from agv.mission.states import MissionState, StateLog
from agv.mission.terminal_fix import FixRecord, apply_terminal_fix
from agv.mission.ticks import STOP, Behaviour, MissionAbortError, TickInput, WheelCommand
from agv.mission.turns import settle, turn_to_line
from agv.mission.visual_fix import TapeEndFixer
from agv.runtime.rate_loop import FixedRateLoop, LoopStats
from agv.runtime.watchdog import MotorWatchdog
from agv.vision import LineObservation, LinePipeline

LOG = logging.getLogger("agv.mission")
SEE_TAPE_MM = 30.0  # at a tape end, back up until the view shows this much tape for the fix
FIX_ATTEMPTS = 3  # frames looked at for the fix, backing up between them


class DeliverySource(Protocol):
    """Where a job's delivery information comes from: the EdgeClient (or a test's stand-in)."""

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        """The delivery information for the next job; EdgeError when there is none."""


@dataclass
class JobResult:
    """The outcome of one job, with everything the report shows."""

    index: int
    destination: int | None = None
    delivered: bool = False
    reason: str = ""
    drop_point_mm: tuple[float, float] | None = None
    placed_at_robot_mm: tuple[float, float] | None = None
    creep_mm: float = 0.0
    job_time_s: float = 0.0
    edge_confidence: float = 0.0
    started_s: float = 0.0
    held_s: float = 0.0  # clock seconds the operator's pause held the job (not in its timeout)
    path_mm: list[tuple[float, float, float]] = field(default_factory=list)  # t, x, y (DR)
    error_samples: list[float] = field(default_factory=list)
    visual_fixes: list[FixRecord] = field(default_factory=list)  # at the tape ends, in order
    placement_fix: FixRecord | None = None  # the visual fix the arm's reach was computed from


class MissionRunner:
    """Drives jobs on one robot backend with the C++ pipeline, one fixed-rate loop per motion."""

    def __init__(
        self,
        robot: Robot,
        wheels: MotorWatchdog,
        config: AgvConfig,
        cell_map: CellMap,
        edge: DeliverySource,
        pipeline: LinePipeline,
        arm: ArmPlanner,
        frame_source: Callable[[float], Any],
        edge_latency_s: float | None = None,
    ) -> None:
        self.robot = robot
        self.wheels = wheels
        self.config = config
        self.cell_map = cell_map
        self.edge = edge
        self.pipeline = pipeline
        self.arm = arm
        self.frame_source = frame_source
        # None: asking the edge server takes the clock time it takes (hardware); a number: the
        # clock advances by exactly this much per request (the sim, so runs repeat exactly)
        self.edge_latency_s = edge_latency_s
        # called every tick with what the loop did (a recorder subscribes here; a display
        # subscribes to everything at once with observe)
        self.tick_listeners: list[Callable[[TickRecord], None]] = []
        # called after the tick's listeners with the frame the pipeline looked at, if any
        self.frame_listeners: list[Callable[[SeenFrame], None]] = []
        # called with each delivery the edge server gives (the dashboard fetches its drawing)
        self.delivery_listeners: list[Callable[[Delivery], None]] = []
        self._hold: Hold | None = None  # the operator's pause and stop: set_hold
        # in the sim the edge server is a real process: a wait for it to come back must pass
        # on the wall clock as well as on the sim clock (on hardware the clock is the wall)
        self.wall_sleep_s: Callable[[float], None] = time.sleep
        self.log = StateLog()
        # the gripper holds the object (picked, not yet placed): a job aborted before placing
        # keeps it, and the next job must not open the gripper to pick (it would drop it)
        self.holding = False
        self.loop_stats = LoopStats(1.0 / config.control.rate_hz)
        x_mm, y_mm, heading_rad = cell_map.source_pose()
        v = config.vehicle
        self.dr = DeadReckoning(
            Pose(x_mm, y_mm, heading_rad), v.top_speed_mm_s, v.track_width_mm, v.motor_lag_s
        )
        self.follower = LineFollower(config.control, config.vehicle)
        # the final approach and the arm's reach come from the camera, not the wheels
        self.fixer = TapeEndFixer(config.sim.onboard_camera, cell_map.tape_width_mm)

    def observe(self, observer: MissionObserver) -> None:
        """Show the observer every tick, looked-at frame, state change and delivery from now on."""
        self.tick_listeners.append(observer.on_tick)
        self.frame_listeners.append(observer.on_frame)
        self.log.listeners.append(observer.on_state)
        self.delivery_listeners.append(observer.on_delivery)

    def set_hold(self, hold: Hold | None) -> None:
        """Ask hold at the start of every tick and every stand (None: never hold)."""
        self._hold = hold

    def tune(
        self,
        *,
        kp: float | None = None,
        ki: float | None = None,
        kd: float | None = None,
        cruise_speed_mm_s: float | None = None,
    ) -> None:
        """New PID gains (a fresh PID) and cruise speed from the next tick on; the values not
        given stay. A value outside its tuning range (config.TUNING_RANGES) is a ConfigError,
        and then nothing changes."""
        given = {"kp": kp, "ki": ki, "kd": kd, "cruise_speed_mm_s": cruise_speed_mm_s}
        values = {name: value for name, value in given.items() if value is not None}
        for name, value in values.items():
            check_tuning(name, value)
        control = self.config.control
        for name, value in values.items():
            setattr(control, name, value)
        if values.keys() & {"kp", "ki", "kd"}:
            self.follower.set_gains(control.kp, control.ki, control.kd)

    def reset_pose(self, x_mm: float, y_mm: float, heading_rad: float) -> None:
        """The robot was put down at a known pose (by a person): restart the dead reckoning."""
        self.wheels.stop()
        self.dr.correct(x_mm, y_mm, heading_rad)
        self.follower.reset()

    def context(self, index: int) -> DriveContext:
        """The parts the behaviours of job `index` drive with; their state changes go to the
        log as this job's, at the clock's time."""
        now_s = self.robot.clock.now_s

        def change(state: MissionState, reason: str) -> None:
            self.log.change(now_s(), index, state, reason)

        return DriveContext(self.config, self.follower, self.dr, change)

    def run_job(self, index: int, exclude: Iterable[int]) -> JobResult:
        """Carry out one job; every failure ends in a stopped robot and a reason, never a raise."""
        clock = self.robot.clock
        result = JobResult(index=index, started_s=clock.now_s())
        ctx = self.context(index)
        try:
            self._job(ctx, result, exclude)
            result.delivered = True
            ctx.change(MissionState.DONE, "back at the source")
        except (MissionAbortError, EdgeError, PlacementError, HardwareError) as error:
            self.wheels.stop()
            result.reason = str(error)
            ctx.change(MissionState.ABORTED, str(error))
        result.job_time_s = clock.now_s() - result.started_s
        return result

    def _job(self, ctx: DriveContext, result: JobResult, exclude: Iterable[int]) -> None:
        if self.holding:
            ctx.change(MissionState.PICK, "at the source, the object still held from before")
        else:
            ctx.change(MissionState.PICK, "at the source")
            self.pick_up(result)
        ctx.change(MissionState.REQUEST, "object held")
        delivery = self._ask_edge(exclude)
        self.accept_delivery(result, delivery)
        route = plan_route(self.cell_map, delivery.destination)
        ctx.change(MissionState.FOLLOW, f"route to destination {delivery.destination} planned")
        self.drive(follow_leg(ctx, route.outbound), result)
        self.place_and_back(ctx, result, delivery, route.outbound)
        ctx.change(MissionState.UTURN, "object placed, on the path")
        self.turn_onto(_start_heading_rad(route.back), result)
        ctx.change(MissionState.RETURN, "turned toward the source")
        self.drive(follow_leg(ctx, route.back), result)
        self._fix_at_end(result, route.back, SEE_TAPE_MM)
        ctx.change(MissionState.UTURN, "at the source")
        self.turn_onto(_start_heading_rad(route.outbound), result)

    # --- the steps of a job, also driven one by one from outside (a VDA 5050 order) ----------

    def pick_up(self, result: JobResult) -> None:
        """Take the object at the source with the arm (a pause or stop holds between motions)."""
        self.arm.pick(self.robot.arm, lambda: self._pause_point(result))
        self.holding = True

    def place_and_back(
        self, ctx: DriveContext, result: JobResult, delivery: Delivery, leg: Leg
    ) -> None:
        """At the end of `leg`: place the object at the delivery's drop point (visual fix at the
        tape end, creep, arm), then creep back onto the path."""
        self._place(ctx, result, delivery, leg)
        if result.creep_mm != 0.0:
            ctx.change(
                MissionState.CREEP, f"object placed: back {result.creep_mm:+.0f} mm to the path"
            )
            self.drive(self._creep(-result.creep_mm), result)

    def turn_onto(self, heading_rad: float, result: JobResult) -> None:
        """A U-turn onto heading_rad (the start of the next leg), closed by the line."""
        self.drive(self._u_turn(heading_rad), result)

    def _ask_edge(self, exclude: Iterable[int]) -> Delivery:
        """Ask, and while the server is unavailable (unreachable, timed out, 502/503/504) ask
        again every edge_wait.retry_period_s for up to edge_wait.total_s, standing at the source
        with the object; any other refusal (a 4xx: no drop area) ends the job at once."""
        wait = self.config.edge_wait
        clock = self.robot.clock
        first_s = clock.now_s()
        give_up_s = first_s + wait.total_s
        asked = 0
        while True:
            asked += 1
            try:
                return self._ask_edge_once(exclude)
            except EdgeError as error:
                retryable = error.status is None or error.status in RETRY_STATUSES
                if not retryable or clock.now_s() + wait.retry_period_s > give_up_s:
                    if asked == 1:
                        raise
                    raise EdgeError(
                        f"edge server unavailable for {clock.now_s() - first_s:.1f} s ({asked} "
                        f"requests, the robot waited at the source holding the object): {error}",
                        status=error.status,
                        code=error.code,
                    ) from error
                LOG.warning(
                    "edge server unavailable (%s): again in %.1f s", error, wait.retry_period_s
                )
            self._stand(wait.retry_period_s)

    def _stand(self, duration_s: float) -> None:
        """Stand still for duration_s (clock time; in the sim also wall time, see wall_sleep_s),
        the operator's pause and stop still honoured."""
        clock = self.robot.clock
        self.wheels.stop()
        if self._hold is not None:
            self._hold()
        started_s = clock.now_s()
        if self.edge_latency_s is not None:
            self.wall_sleep_s(duration_s)
        clock.sleep_until(started_s + duration_s)

    def _ask_edge_once(self, exclude: Iterable[int]) -> Delivery:
        """Ask once; the robot stands still while it waits, so its clock runs on meanwhile
        (on hardware the wall clock has run already; in the sim the world steps by the fixed
        edge latency, not by the request's wall-clock time, so a seeded run repeats exactly)."""
        clock = self.robot.clock
        asked_s, wall_s = clock.now_s(), time.perf_counter()
        try:
            return self.edge.delivery(exclude=exclude)
        finally:
            waited_s = self.edge_latency_s
            if waited_s is None:
                waited_s = time.perf_counter() - wall_s
            clock.sleep_until(asked_s + waited_s)

    def accept_delivery(self, result: JobResult, delivery: Delivery) -> None:
        """Take the edge server's answer for this job (MissionAbortError if not on the map)."""
        if delivery.destination not in self.cell_map.destinations:
            raise MissionAbortError(
                f"edge server chose destination {delivery.destination}: not on map"
            )
        result.destination = delivery.destination
        result.drop_point_mm = (delivery.drop_point_x_mm, delivery.drop_point_y_mm)
        result.edge_confidence = delivery.confidence
        for listener in self.delivery_listeners:
            listener(delivery)

    def _u_turn(self, heading_rad: float) -> Behaviour:
        """Turn (rightwards) onto heading_rad, the start of the next leg, closed by the line.

        Aiming at the leg's heading rather than at a fixed 180 degrees takes out whatever
        heading the robot stopped with (the dead reckoning knows it)."""
        yield from settle(self.config.turn.settle_ticks)
        angle_rad = (heading_rad - self.dr.pose.heading_rad) % math.tau
        angle_rad = angle_rad if angle_rad > 0.5 * math.pi else angle_rad + math.tau
        closed, turned_rad = yield from turn_to_line(
            angle_rad,
            self.config.turn,
            self.config.vehicle,
            turned_since(self.dr),
            BLIND_CLOSE_FRAMES,
        )
        if not closed:
            raise MissionAbortError(
                f"U-turn of {math.degrees(angle_rad):.0f} deg did not find the line again"
            )
        self.follower.reset()
        return turned_rad

    def _fix_at_end(self, result: JobResult, leg: Leg, see_mm: float = 0.0) -> None:
        """Stand still, then correct the dead reckoning from the tape end seen in a fresh frame
        (mission/terminal_fix.py); with less than see_mm of tape in view, back up and look
        again. Without a usable frame the dead reckoning stays."""
        for attempt in range(FIX_ATTEMPTS):
            self.drive(settle(2 * self.config.turn.settle_ticks), result)
            frame = self.frame_source(self.robot.clock.now_s())
            record = FixRecord(None, None, None, "no frame")
            if frame is not None:
                record = apply_terminal_fix(
                    self.fixer, frame.image_bgr, self.dr, leg, self.config.vehicle
                )
            result.visual_fixes.append(record)
            if attempt == FIX_ATTEMPTS - 1 or record.seen_mm >= see_mm or frame is None:
                return
            self.drive(self._creep(record.seen_mm - see_mm), result)

    def _place(self, ctx: DriveContext, result: JobResult, delivery: Delivery, leg: Leg) -> None:
        self._fix_at_end(result, leg, SEE_TAPE_MM)
        if not any(f.applied for f in result.visual_fixes):  # the wheels alone place cm off
            why = "; ".join(f.refused for f in result.visual_fixes)
            raise MissionAbortError(f"no visual fix at the tape end {leg.end} ({why}): object kept")
        target = (delivery.drop_point_x_mm, delivery.drop_point_y_mm)
        x_r, y_r = cell_to_robot(*target, self.dr.pose)
        creep_mm = self.arm.creep_wanted_mm(x_r, y_r)
        if creep_mm != 0.0:
            limit_mm = self.config.placement.creep_max_mm
            bounded_mm = math.copysign(min(abs(creep_mm), limit_mm), creep_mm)
            ctx.change(
                MissionState.CREEP,
                f"drop point {x_r:.0f} mm ahead: creep {bounded_mm:+.0f} mm"
                + ("" if bounded_mm == creep_mm else f" (of {creep_mm:+.0f} mm needed, the most)"),
            )
            self.drive(self._creep(bounded_mm), result)
            result.creep_mm = bounded_mm
            self._fix_at_end(result, leg)  # the tape end still in view: the creep measured
            x_r, y_r = cell_to_robot(*target, self.dr.pose)
            if bounded_mm != creep_mm:  # crept as far as allowed: refuse if still out of reach
                self.arm.refuse_if_out_of_reach(x_r, y_r, bounded_mm)
        result.placement_fix = next((f for f in reversed(result.visual_fixes) if f.applied), None)
        ctx.change(MissionState.PLACE, f"drop point at ({x_r:.0f}, {y_r:.0f}) mm in robot frame")
        self.arm.place(self.robot.arm, x_r, y_r, lambda: self._pause_point(result))
        self.holding = False
        result.placed_at_robot_mm = (x_r, y_r)

    def _pause_point(self, result: JobResult) -> None:
        """A safe point between two arm motions (the arm at rest, the wheels off): the
        operator's pause holds here and a stop ends the job (MissionAbortError)."""
        if self._hold is not None:
            result.held_s += self._hold()

    def _creep(self, distance_mm: float) -> Behaviour:
        speed_mm_s = math.copysign(self.config.control.creep_speed_mm_s, distance_mm)
        start_mm = self.dr.travelled_mm
        command = self.follower.straight(speed_mm_s, look=False)
        lag_mm = abs(speed_mm_s) * self.config.vehicle.motor_lag_s
        while abs(self.dr.travelled_mm - start_mm) < abs(distance_mm) - lag_mm:
            yield command
        yield from settle(self.config.turn.settle_ticks)
        return None

    def drive(self, behaviour: Behaviour, result: JobResult) -> Any:
        """Run a behaviour in the fixed-rate loop until it returns; the wheels stop after it.

        Every tick takes the newest frame, whether the behaviour looks at it or not (a blind
        phase throws it away unprocessed): a command that would turn the wheels on past
        control.frame_timeout_s since the last fresh frame aborts the job instead, in every
        phase alike (line following stands and waits for the camera instead: zero command)."""
        clock = self.robot.clock
        loop = FixedRateLoop(clock, 1.0 / self.config.control.rate_hz, time.perf_counter)
        outcome: dict[str, Any] = {}
        command = next(behaviour)
        last_t_s = clock.now_s()
        deadline_s = result.started_s + result.held_s + self.config.run.job_timeout_s
        camera = CameraWatch(self.config.control.frame_timeout_s, last_t_s)

        def tick(t_s: float) -> bool:
            nonlocal command, last_t_s, deadline_s
            held_s = self._hold() if self._hold is not None else 0.0
            if held_s > 0.0:  # paused (on hardware the clock ran on): the robot stood still
                last_t_s += held_s
                deadline_s += held_s
                result.held_s += held_s
                camera.held(held_s)
                t_s = clock.now_s()
            dt_s = t_s - last_t_s
            last_t_s = t_s
            self.dr.update(command.left, command.right, dt_s)
            frame = self.frame_source(t_s)
            no_frame_s = camera.saw(t_s, frame is not None)
            observation = self._observe(frame) if command.look and frame is not None else None
            tick_in = TickInput(
                t_s, dt_s, observation, self.dr.pose, self.dr.travelled_mm, no_frame_s
            )
            try:
                command = behaviour.send(tick_in)
            except StopIteration as stop:
                outcome["value"] = stop.value
                self.wheels.stop()
                return False
            if t_s > deadline_s:
                raise MissionAbortError(f"job exceeded {self.config.run.job_timeout_s:.0f} s")
            if camera.must_stop(tick_in, command):
                self.wheels.stop()
                raise MissionAbortError(self._camera_lost(tick_in, command))
            self.wheels.set(command.left, command.right)
            self._record_tick(result, t_s, command, observation, frame)
            return True

        try:
            loop.run(tick)
        finally:
            self.wheels.stop()
            self.loop_stats.merge(loop.stats)
        return outcome.get("value")

    def _observe(self, frame: Any) -> LineObservation:
        """The pipeline's observation of a frame (a glare-split view is no path and no terminal:
        line.max_dark_fraction)."""
        return self.pipeline.process(frame.image_bgr)

    def _camera_lost(self, tick: TickInput, command: WheelCommand) -> str:
        """The abort reason when the camera went silent in a motion: how long, in which phase."""
        motion = "turning" if command.left * command.right < 0.0 else "driving"
        sight = "looking" if command.look else "blind"
        last = self.log.transitions[-1].reason if self.log.transitions else ""
        pose = self.dr.pose
        return (
            f"no camera frame for {tick.no_frame_s:.2f} s while {motion} {sight} in "
            f"{self.log.state.value} ({last}): stopped at ({pose.x_mm:.0f}, {pose.y_mm:.0f}) mm"
        )

    def _record_tick(
        self,
        result: JobResult,
        t_s: float,
        command: WheelCommand,
        observation: LineObservation | None,
        frame: Any,
    ) -> None:
        """The driven path and tracking errors into the result; the tick (and the frame looked
        at) to the listeners."""
        pose = self.dr.pose
        result.path_mm.append((t_s, pose.x_mm, pose.y_mm))
        if observation is not None and observation.path_found:
            result.error_samples.append(float(observation.error))
        if self.tick_listeners:
            record = TickRecord(t_s, pose, command, observation)
            for listener in self.tick_listeners:
                listener(record)
        if observation is not None and self.frame_listeners:
            seen = SeenFrame(t_s, frame.image_bgr, observation, self.pipeline.draw_overlay)
            for frame_listener in self.frame_listeners:
                frame_listener(seen)


def _start_heading_rad(leg: Leg) -> float:
    """The heading of a leg's first segment."""
    d = leg.polyline_mm[1] - leg.polyline_mm[0]
    return math.atan2(float(d[1]), float(d[0]))


__all__ = ["STOP", "JobResult", "MissionRunner", "TickInput", "TickRecord"]
