"""Route execution: follow a leg of the route plan through its junctions to its terminal.

Junctions and terminals are found by the camera (debounced over frames) inside a window that
the dead reckoning predicts; each detection corrects the dead reckoning at that known map point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agv.config import AgvConfig
from agv.map import Action, Leg, RouteStep
from agv.mission.curve_reference import CurveReference
from agv.mission.dead_reckoning import DeadReckoning
from agv.mission.junction_debounce import Debouncer, slip_extra_mm
from agv.mission.line_follow import LineFollower
from agv.mission.speed_profile import CurveSpeedLimit, approach_speed_mm_s
from agv.mission.states import MissionState, StateLog
from agv.mission.ticks import (
    STAND_AND_LOOK,
    STOP,
    Behaviour,
    MissionAbortError,
    TickInput,
    WheelCommand,
    frame_overdue,
)
from agv.mission.turns import search_line, settle, turn_to_line
from agv.vision import JunctionType, LineObservation


@dataclass
class DriveContext:
    """What the behaviours of one job share."""

    config: AgvConfig
    follower: LineFollower
    dr: DeadReckoning
    log: StateLog
    job: int
    now_s: Callable[[], float]
    fix_s_mm: float | None = None  # arc position of the last map fix on the current leg
    fix_travelled_mm: float = 0.0  # dead-reckoning travel at that fix

    def change(self, state: MissionState, reason: str) -> None:
        """Log a state change of this job with its reason."""
        self.log.change(self.now_s(), self.job, state, reason)


def turned_since(dr: DeadReckoning) -> Callable[[], float]:
    """How far the dead reckoning's heading has turned since now (unwrapped), as a callable."""
    start_rad = dr.pose.heading_rad
    last = [start_rad, 0.0]

    def turned() -> float:
        step = math.atan2(
            math.sin(dr.pose.heading_rad - last[0]), math.cos(dr.pose.heading_rad - last[0])
        )
        last[0] = dr.pose.heading_rad
        last[1] += step
        return last[1]

    return turned


def _project_onto_polyline(
    polyline_mm: np.ndarray, x_mm: float, y_mm: float
) -> tuple[int, float, np.ndarray, np.ndarray]:
    """Index i and parameter t of the nearest segment, the nearest point and the segment vectors."""
    a, b = polyline_mm[:-1], polyline_mm[1:]
    d = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
    t = np.clip(np.einsum("ij,ij->i", np.array([x_mm, y_mm]) - a, d) / length2, 0.0, 1.0)
    nearest = a + d * t[:, None]
    i = int(np.argmin(np.hypot(nearest[:, 0] - x_mm, nearest[:, 1] - y_mm)))
    return i, float(t[i]), nearest[i], d


def arc_position_mm(polyline_mm: np.ndarray, x_mm: float, y_mm: float) -> float:
    """Distance along the polyline of its point nearest to (x, y)."""
    i, t, _, d = _project_onto_polyline(polyline_mm, x_mm, y_mm)
    seg = np.hypot(d[:, 0], d[:, 1])
    return float(np.sum(seg[:i]) + t * seg[i])


def follow_leg(ctx: DriveContext, leg: Leg) -> Behaviour:
    """Drive a whole leg: each junction's action, then stop at the terminal. Returns None."""
    pose = ctx.dr.pose
    s_start_mm = arc_position_mm(leg.polyline_mm, pose.x_mm, pose.y_mm)
    s_origin = ctx.dr.travelled_mm - s_start_mm
    ctx.fix_s_mm, ctx.fix_travelled_mm = s_start_mm, ctx.dr.travelled_mm
    control = ctx.config.control
    curve = CurveSpeedLimit(
        leg.polyline_mm,
        control.max_curve_rate_rad_s,
        control.cruise_speed_mm_s,
        control.brake_decel_mm_s2,
    )
    reference = curve_reference(ctx.config, leg)
    for step in leg.steps:
        if step.distance_mm < ctx.dr.travelled_mm - s_origin:
            continue
        s_origin = yield from _to_junction(ctx, leg, step, s_origin, curve, reference)
        if step.action == Action.STRAIGHT:
            yield from _pass_straight(ctx, step, s_origin)
        else:
            s_origin = yield from _turn_at(ctx, step)
    yield from _to_terminal(ctx, leg, s_origin, curve, reference)
    return None


def _junction_seen(observation: LineObservation | None, step: RouteStep) -> bool:
    """The frame shows a junction that has the exit the planned action needs."""
    if observation is None or not observation.path_found:
        return False
    if observation.junction == JunctionType.none:
        return False
    if step.action == Action.LEFT:
        return bool(observation.left_exit)
    if step.action == Action.RIGHT:
        return bool(observation.right_exit)
    return bool(observation.left_exit or observation.right_exit)


def nearest_on_polyline(
    polyline_mm: np.ndarray, x_mm: float, y_mm: float
) -> tuple[float, float, float]:
    """The point of the polyline nearest to (x, y) and the polyline's heading there."""
    i, _, nearest, d = _project_onto_polyline(polyline_mm, x_mm, y_mm)
    return float(nearest[0]), float(nearest[1]), math.atan2(float(d[i, 1]), float(d[i, 0]))


def curve_reference(config: AgvConfig, leg: Leg) -> CurveReference | None:
    """The leg's curve reference for the follower; None when control.curve_lookahead_mm is 0."""
    c = config.control
    if c.curve_lookahead_mm <= 0.0:
        return None
    return CurveReference(leg.polyline_mm, c.curve_lookahead_mm, c.curve_lateral_mm_per_error)


class _Follow:
    """Per-tick line following with the line-lost counter and the stand for a silent camera.

    While the line stays centred the track centre is on the tape: the dead reckoning's
    position is pulled toward the leg's polyline (a known map line) a little every tick.
    On a leg with curves the follower steers on the error the tape shows from on it (curve).
    """

    def __init__(
        self, ctx: DriveContext, leg: Leg | None = None, curve: CurveReference | None = None
    ) -> None:
        self.ctx = ctx
        self.leg = leg
        self.curve = curve
        self.lost_frames = 0
        self.command: WheelCommand = STAND_AND_LOOK

    def step(self, tick: TickInput, speed_mm_s: float, s_mm: float = 0.0) -> bool:
        """Update self.command (s_mm: the arc position on the leg); False when the line has
        been lost long enough to search."""
        obs = tick.observation
        control = self.ctx.config.control
        if obs is None:
            # stand (and look) before the drive loop's frame timeout would pass: a camera back
            # within frame_lost_abort_s lets the following go on
            if frame_overdue(tick, control.frame_timeout_s):
                self.command = STAND_AND_LOOK
            if tick.no_frame_s > control.frame_lost_abort_s:
                raise MissionAbortError(
                    f"no camera frame for {tick.no_frame_s:.1f} s (frame_lost_abort_s = "
                    f"{control.frame_lost_abort_s:g}): stopped at ({self.ctx.dr.pose.x_mm:.0f}, "
                    f"{self.ctx.dr.pose.y_mm:.0f}) mm"
                )
            return True
        if not obs.path_found:
            self.lost_frames += 1
            self.command = self.ctx.follower.straight(control.creep_speed_mm_s)
            return self.lost_frames < self.ctx.config.line_lost.lost_frames
        self.lost_frames = 0
        reference, curvature = 0.0, 0.0
        if self.curve is not None:
            reference = self.curve.expected_error(s_mm)
            curvature = self.curve.curvature_per_mm(s_mm)
        self.command = self.ctx.follower.command(
            float(obs.error), speed_mm_s, tick.dt_s, reference, curvature
        )
        if self.leg is not None and abs(float(obs.error)) <= control.snap_error_max:
            pose = self.ctx.dr.pose
            x_mm, y_mm, heading_rad = nearest_on_polyline(
                self.leg.polyline_mm, pose.x_mm, pose.y_mm
            )
            gain = control.snap_gain_per_tick
            pose.x_mm += gain * (x_mm - pose.x_mm)
            pose.y_mm += gain * (y_mm - pose.y_mm)
            turn_rad = math.atan2(
                math.sin(heading_rad - pose.heading_rad), math.cos(heading_rad - pose.heading_rad)
            )
            pose.heading_rad += gain * turn_rad
        return True


def _recover_line(ctx: DriveContext, follow: _Follow) -> Behaviour:
    """Stop, search for the line; abort the job safely when it stays lost."""
    ctx.change(MissionState.SEARCH, f"no path for {follow.lost_frames} frames")
    lost = ctx.config.line_lost
    yield from settle(lost.settle_ticks)
    turn = ctx.config.turn
    found = yield from search_line(
        lost.search_angle_rad,
        lost.search_rate_rad_s,
        turn.reacquire_error_max,
        ctx.config.vehicle,
    )
    if not found:
        raise MissionAbortError(
            f"line lost near ({ctx.dr.pose.x_mm:.0f}, {ctx.dr.pose.y_mm:.0f}) mm: "
            f"searched +-{math.degrees(lost.search_angle_rad):.0f} deg without finding it"
        )
    follow.lost_frames = 0
    ctx.follower.reset()
    ctx.change(MissionState.FOLLOW, "line found again")
    return None


def _to_junction(
    ctx: DriveContext,
    leg: Leg,
    step: RouteStep,
    s_origin: float,
    curve: CurveSpeedLimit,
    reference: CurveReference | None,
) -> Behaviour:
    """Follow the line until the junction is confirmed (or passed by dead reckoning)."""
    cfg = ctx.config
    lookahead_mm = cfg.junction.lookahead_mm
    debounce = Debouncer(cfg.junction.debounce_frames)
    follow = _Follow(ctx, leg, reference)
    first_seen_travelled_mm: float | None = None
    room_mm = slip_room_mm(cfg, leg, step)
    while True:
        tick: TickInput = yield follow.command
        to_go_mm = step.distance_mm - (tick.travelled_mm - s_origin)
        extra_mm = slip_extra_mm(
            tick.travelled_mm - ctx.fix_travelled_mm, cfg.junction.slip_allowance, room_mm
        )
        far_mm = cfg.junction.window_mm + extra_mm  # how far past the first sight it may come
        in_window = -far_mm <= to_go_mm - lookahead_mm <= cfg.junction.window_mm
        seen = in_window and _junction_seen(tick.observation, step)
        if seen and first_seen_travelled_mm is None:
            first_seen_travelled_mm = tick.travelled_mm
        elif not seen:
            first_seen_travelled_mm = None
        if debounce.update(seen) and first_seen_travelled_mm is not None:
            since_mm = tick.travelled_mm - first_seen_travelled_mm
            _learn_grip(ctx, step.distance_mm - lookahead_mm, first_seen_travelled_mm)
            _correct_before(ctx, step, lookahead_mm - since_mm)
            ctx.change(MissionState.JUNCTION, f"{step.junction} seen, action {step.action.value}")
            return first_seen_travelled_mm - (step.distance_mm - lookahead_mm)
        if to_go_mm < lookahead_mm - far_mm:
            ctx.change(MissionState.JUNCTION, f"{step.junction} not seen: acting on dead reckoning")
            return s_origin
        s_mm = tick.travelled_mm - s_origin
        speed = _approach_speed(cfg, to_go_mm - lookahead_mm, curve, s_mm)
        if not follow.step(tick, speed, s_mm):
            yield from _recover_line(ctx, follow)


def slip_room_mm(cfg: AgvConfig, leg: Leg, step: RouteStep) -> float:
    """How far step's window may grow past its far edge before it would reach the window of
    the next landmark on the leg (the next junction's, or the terminal's near edge)."""
    j = cfg.junction
    later = [s.distance_mm for s in leg.steps if s.distance_mm > step.distance_mm]
    if later:
        next_start_mm = min(later) - j.lookahead_mm - j.window_mm
    else:
        next_start_mm = leg.length_mm - j.terminal_lookahead_mm - j.window_mm
    far_edge_mm = step.distance_mm - j.lookahead_mm + j.window_mm
    return max(0.0, next_start_mm - far_edge_mm)


def _approach_speed(cfg: AgvConfig, to_go_mm: float, curve: CurveSpeedLimit, s_mm: float) -> float:
    """Cruise, braking toward a point to_go_mm ahead, and never faster than the curve at s_mm."""
    c = cfg.control
    speed = approach_speed_mm_s(
        to_go_mm, c.cruise_speed_mm_s, c.approach_speed_mm_s, c.brake_decel_mm_s2, c.slow_zone_mm
    )
    return min(speed, curve.at(s_mm))


def _learn_grip(ctx: DriveContext, fix_s_mm: float, fix_travelled_mm: float) -> None:
    """Compare the map length since the previous fix with the distance the DR drove."""
    cfg = ctx.config.vehicle
    if ctx.fix_s_mm is not None:
        map_mm = fix_s_mm - ctx.fix_s_mm
        driven_mm = fix_travelled_mm - ctx.fix_travelled_mm
        if map_mm >= cfg.grip_min_stretch_mm:
            ctx.dr.learn_grip(map_mm, driven_mm, cfg.grip_weight, (cfg.grip_min, cfg.grip_max))
    ctx.fix_s_mm = fix_s_mm
    ctx.fix_travelled_mm = fix_travelled_mm


def _correct_before(ctx: DriveContext, step: RouteStep, behind_mm: float) -> None:
    """Snap the dead reckoning to the point behind_mm before the junction, on the arrival line."""
    c, s = math.cos(step.heading_in_rad), math.sin(step.heading_in_rad)
    x_mm, y_mm = step.position_mm
    ctx.dr.correct(x_mm - behind_mm * c, y_mm - behind_mm * s, step.heading_in_rad)


def _pass_straight(ctx: DriveContext, step: RouteStep, s_origin: float) -> Behaviour:
    """Follow on across the junction until its branch has left the camera's view."""
    cfg = ctx.config
    end_mm = step.distance_mm - cfg.junction.junction_gone_mm + cfg.junction.window_mm / 4.0
    follow = _Follow(ctx)
    while True:
        tick: TickInput = yield follow.command
        if tick.travelled_mm - s_origin >= end_mm:
            break
        if not follow.step(tick, cfg.control.approach_speed_mm_s):
            yield from _recover_line(ctx, follow)
    ctx.change(MissionState.FOLLOW, f"passed {step.junction}")
    return None


def _turn_at(ctx: DriveContext, step: RouteStep) -> Behaviour:
    """Drive blind onto the junction, turn to the new branch; returns the new s origin."""
    cfg = ctx.config
    x_mm, y_mm = step.position_mm
    # blind from here: at a T the path ahead ends and the centroid would follow one branch
    command = ctx.follower.straight(cfg.control.approach_speed_mm_s, look=False)
    stop_early_mm = cfg.control.approach_speed_mm_s * cfg.vehicle.motor_lag_s
    while True:
        tick: TickInput = yield command
        pose = tick.pose
        ahead_mm = (x_mm - pose.x_mm) * math.cos(step.heading_in_rad) + (
            y_mm - pose.y_mm
        ) * math.sin(step.heading_in_rad)
        if ahead_mm <= stop_early_mm:
            break
    yield from settle(cfg.turn.settle_ticks)
    angle_rad = math.atan2(
        math.sin(step.heading_out_rad - step.heading_in_rad),
        math.cos(step.heading_out_rad - step.heading_in_rad),
    )
    ctx.change(MissionState.TURN, f"turning {math.degrees(angle_rad):+.0f} deg at {step.junction}")
    closed, _ = yield from turn_to_line(angle_rad, cfg.turn, cfg.vehicle, turned_since(ctx.dr))
    if not closed:
        raise MissionAbortError(f"turn at {step.junction} did not find the branch line")
    # position: the turn was in place on the junction; heading: the turn may have closed a little
    # early (the PID aligns the rest), so the dead reckoning keeps its own integrated heading
    ctx.dr.correct(x_mm, y_mm)
    ctx.fix_s_mm, ctx.fix_travelled_mm = step.distance_mm, ctx.dr.travelled_mm
    ctx.follower.reset()
    ctx.change(MissionState.FOLLOW, f"line re-acquired after the turn at {step.junction}")
    return ctx.dr.travelled_mm - step.distance_mm


def _to_terminal(
    ctx: DriveContext,
    leg: Leg,
    s_origin: float,
    curve: CurveSpeedLimit,
    reference: CurveReference | None,
) -> Behaviour:
    """Follow to the end of the leg; stop when the ROI empties (debounced) near the tape end."""
    cfg = ctx.config
    lookahead_mm = cfg.junction.terminal_lookahead_mm
    debounce = Debouncer(cfg.junction.terminal_frames)
    follow = _Follow(ctx, leg, reference)
    first_seen_travelled_mm: float | None = None
    first_seen_speed_mm_s = 0.0
    # running mean of what the tape alone covers, before the end's window
    tape_coverage = cfg.junction.tape_coverage_prior
    while True:
        tick: TickInput = yield follow.command
        to_go_mm = leg.length_mm - (tick.travelled_mm - s_origin)
        near = to_go_mm - lookahead_mm <= cfg.junction.window_mm
        obs = tick.observation
        seen = near and obs is not None and bool(obs.terminal)
        if seen and first_seen_travelled_mm is None:
            first_seen_travelled_mm = tick.travelled_mm
            first_seen_speed_mm_s = ctx.dr.speed_mm_s
        elif not seen and obs is not None:
            first_seen_travelled_mm = None
        if debounce.update(seen) and first_seen_travelled_mm is not None:
            # the ROI emptied somewhere in the tick before the first terminal frame: half a tick
            half_tick_mm = 0.5 * first_seen_speed_mm_s * tick.dt_s
            behind_mm = lookahead_mm - half_tick_mm - (tick.travelled_mm - first_seen_travelled_mm)
            _correct_before_end(ctx, leg, behind_mm)
            ctx.change(MissionState.TERMINAL, f"path ends at {leg.end}")
            break
        if (
            to_go_mm < lookahead_mm - cfg.junction.dr_stop_margin_mm
            and first_seen_travelled_mm is None
        ):
            # something dark continues the tape (a drop area laid right behind its end) or fills
            # the view: the dead reckoning, corrected at the last junction, says it ends here
            ctx.change(MissionState.TERMINAL, f"end of {leg.end} by dead reckoning (dark beyond)")
            break
        s_mm = tick.travelled_mm - s_origin
        speed = _approach_speed(cfg, to_go_mm - lookahead_mm, curve, s_mm)
        if to_go_mm - lookahead_mm < cfg.junction.window_mm / 2.0:
            speed = min(speed, cfg.control.terminal_speed_mm_s)
        dark_ahead = False
        if obs is not None and obs.path_found:
            if not near:
                tape_coverage += cfg.junction.tape_coverage_weight * (obs.coverage - tape_coverage)
            dark_ahead = near and (
                obs.coverage > cfg.junction.dark_ahead_factor * tape_coverage
                or bool(obs.left_exit or obs.right_exit)
            )
        blind_end = to_go_mm - lookahead_mm < cfg.junction.terminal_blind_mm
        if seen or dark_ahead or blind_end:
            # near the end the tape only shrinks in the view; more dark (or a side exit) is the
            # drop area beyond it, whose centroid must not steer: straight on, blind, as over
            # the last few centimetres of the (straight) tape end anyway
            follow.command = ctx.follower.straight(min(speed, cfg.control.terminal_speed_mm_s))
        elif not follow.step(tick, speed, s_mm):
            if near:
                continue
            yield from _recover_line(ctx, follow)
    yield STOP
    return None


def _correct_before_end(ctx: DriveContext, leg: Leg, behind_mm: float) -> None:
    """Snap the dead reckoning to behind_mm before the leg's end, on its last heading."""
    c, s = math.cos(leg.end_heading_rad), math.sin(leg.end_heading_rad)
    x_mm, y_mm = (float(v) for v in leg.polyline_mm[-1])
    ctx.dr.correct(x_mm - behind_mm * c, y_mm - behind_mm * s, leg.end_heading_rad)
