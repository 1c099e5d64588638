"""Route execution: follow a leg of the route plan through its junctions to its terminal.

Junctions and terminals are found by the camera (debounced over frames, landmark_watch.py)
inside a window that the dead reckoning predicts; each detection corrects the dead reckoning at
that known map point. Each phase of a leg gets the leg's last map fix and returns the new one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from agv.config import AgvConfig, ControlConfig, JunctionConfig, VehicleConfig
from agv.map import Action, Leg, RouteStep, cell_to_robot, wrap_angle
from agv.mission.curve_reference import CurveReference
from agv.mission.dead_reckoning import DeadReckoning
from agv.mission.junction_debounce import slip_extra_mm
from agv.mission.landmark_watch import LandmarkKind, LandmarkWatch, Sighting, TapeCoverage
from agv.mission.line_follow import LineFollower
from agv.mission.polyline import arc_position_mm, nearest_on_polyline
from agv.mission.speed_profile import CurveSpeedLimit, approach_speed_mm_s
from agv.mission.states import MissionState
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
from agv.vision import LineObservation

UNUSABLE_MAX_MM = 400.0  # the longest stretch of all-dark views driven through on the map
BLIND_CLOSE_FRAMES = 3  # frames without a path that close a turn the dead reckoning completed
DEPARTURE_MM = 25.0  # the dead reckoning this far off the leg's tape: the line is not the tape
RETURNED_MM = 10.0  # ... and back on it this close


@dataclass(frozen=True)
class DriveContext:
    """The parts the behaviours of one job drive with, the same for the whole job: the
    configuration, the line follower, the dead reckoning, and `change`, which logs a state
    change of this job with its reason. What a leg's phases learn (the map fix) they pass on."""

    config: AgvConfig
    follower: LineFollower
    dr: DeadReckoning
    change: Callable[[MissionState, str], None]


@dataclass(frozen=True)
class MapFix:
    """The leg's last map fix: the arc position of a known map point and the dead reckoning's
    travel there. Every later arc position follows from the travel since."""

    s_mm: float
    travelled_mm: float

    def s_at(self, travelled_mm: float) -> float:
        """The arc position on the leg after travelled_mm of dead-reckoned travel."""
        return travelled_mm - (self.travelled_mm - self.s_mm)


@dataclass(frozen=True)
class LegGuide:
    """A leg with what following it needs: its curve speed limit and its curve reference."""

    leg: Leg
    speed_limit: CurveSpeedLimit
    reference: CurveReference | None

    @classmethod
    def of(cls, leg: Leg, control: ControlConfig) -> LegGuide:
        """The guide of one leg under the control section's limits."""
        speed_limit = CurveSpeedLimit(
            leg.polyline_mm,
            control.max_curve_rate_rad_s,
            control.cruise_speed_mm_s,
            control.brake_decel_mm_s2,
        )
        return cls(leg, speed_limit, curve_reference(control, leg))


def turned_since(dr: DeadReckoning) -> Callable[[], float]:
    """How far the dead reckoning's heading has turned since now (unwrapped), as a callable."""
    start_rad = dr.pose.heading_rad
    last = [start_rad, 0.0]

    def turned() -> float:
        step = wrap_angle(dr.pose.heading_rad - last[0])
        last[0] = dr.pose.heading_rad
        last[1] += step
        return last[1]

    return turned


def curve_reference(control: ControlConfig, leg: Leg) -> CurveReference | None:
    """The leg's curve reference for the follower; None when control.curve_lookahead_mm is 0."""
    if control.curve_lookahead_mm <= 0.0:
        return None
    return CurveReference(
        leg.polyline_mm, control.curve_lookahead_mm, control.curve_lateral_mm_per_error
    )


def follow_leg(ctx: DriveContext, leg: Leg) -> Behaviour:
    """Drive a whole leg: each junction's action, then stop at the terminal. Returns None."""
    pose = ctx.dr.pose
    fix = MapFix(arc_position_mm(leg.polyline_mm, pose.x_mm, pose.y_mm), ctx.dr.travelled_mm)
    guide = LegGuide.of(leg, ctx.config.control)
    for step in leg.steps:
        if step.distance_mm < fix.s_at(ctx.dr.travelled_mm):
            continue
        fix = yield from _to_junction(ctx, guide, step, fix)
        if step.action == Action.STRAIGHT:
            yield from _pass_straight(ctx, step, fix, guide.leg)
        else:
            fix = yield from _turn_at(ctx, step)
    yield from _to_terminal(ctx, guide, fix)
    return None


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
        self.unusable_from_mm: float | None = None  # travel where the view went all dark
        self.departed_from_mm: float | None = None  # travel where it left the map's tape

    def step(self, tick: TickInput, speed_mm_s: float, s_mm: float = 0.0) -> bool:
        """Update self.command (s_mm: the arc position on the leg); False when the line has
        been lost long enough to search."""
        obs = tick.observation
        control = self.ctx.config.control
        if obs is None:
            self._stand_for_the_camera(tick, control)
            return True
        if self._departed(tick):  # the camera led away from the map's tape: a shadow's edge
            self.command = self._map_command(tick)
            return True
        if not obs.path_found:
            if self._drive_through(tick, obs):
                return True
            self.lost_frames += 1
            self.command = self.ctx.follower.straight(control.creep_speed_mm_s)
            return self.lost_frames < self.ctx.config.line_lost.lost_frames
        self.lost_frames = 0
        self.unusable_from_mm = None
        reference, curvature = 0.0, 0.0
        if self.curve is not None:
            reference = self.curve.expected_error(s_mm)
            curvature = self.curve.curvature_per_mm(s_mm)
        self.command = self.ctx.follower.command(
            float(obs.error), speed_mm_s, tick.dt_s, reference, curvature
        )
        if self.leg is not None and abs(float(obs.error)) <= control.snap_error_max:
            pose = self.ctx.dr.pose
            on_tape = nearest_on_polyline(self.leg.polyline_mm, pose.x_mm, pose.y_mm)
            self.ctx.dr.pull_toward(*on_tape, control.snap_gain_per_tick)
        return True

    def _drive_through(self, tick: TickInput, obs: LineObservation) -> bool:
        """A view darker than any path with two clear light levels (a hard shadow across it;
        bare floor in a tape gap has no such contrast) says nothing of the line: the tape runs
        on as the map has it, so follow the map's line by the dead reckoning at the approach
        speed until the path shows again, for at most UNUSABLE_MAX_MM; True while so."""
        line = self.ctx.config.line
        all_dark = obs.coverage >= line.max_dark_fraction and obs.contrast >= line.min_contrast
        if self.leg is None or (self.unusable_from_mm is None and not all_dark):
            return False  # (once under way, any view without the path: the shadow's edge)
        if self.unusable_from_mm is None:
            self.unusable_from_mm = tick.travelled_mm
        if tick.travelled_mm - self.unusable_from_mm > UNUSABLE_MAX_MM:
            return False
        self.command = self._map_command(tick)
        return True

    def _departed(self, tick: TickInput) -> bool:
        """The dead reckoning has left the leg's tape by DEPARTURE_MM (and not yet come back
        within RETURNED_MM, nor driven UNUSABLE_MAX_MM so): what the camera follows there, or
        does not see, is not the tape."""
        if self.leg is None:
            return False
        pose = self.ctx.dr.pose
        x_mm, y_mm, _ = nearest_on_polyline(self.leg.polyline_mm, pose.x_mm, pose.y_mm)
        off_mm = math.hypot(x_mm - pose.x_mm, y_mm - pose.y_mm)
        departed = off_mm > (RETURNED_MM if self.departed_from_mm is not None else DEPARTURE_MM)
        if not departed:
            self.departed_from_mm = None
            return False
        if self.departed_from_mm is None:
            self.departed_from_mm = tick.travelled_mm
        return tick.travelled_mm - self.departed_from_mm <= UNUSABLE_MAX_MM

    def _map_command(self, tick: TickInput) -> WheelCommand:
        """Steer at the approach speed toward the leg's line as the map and the dead reckoning
        say it lies: the error the tape would show from a point curve_lookahead_mm along it."""
        assert self.leg is not None
        control = self.ctx.config.control
        pose = self.ctx.dr.pose
        x_mm, y_mm, heading = nearest_on_polyline(self.leg.polyline_mm, pose.x_mm, pose.y_mm)
        ahead_mm = control.curve_lookahead_mm
        ahead = (x_mm + ahead_mm * math.cos(heading), y_mm + ahead_mm * math.sin(heading))
        _, left_mm = cell_to_robot(*ahead, pose)
        error = -left_mm / control.curve_lateral_mm_per_error
        return self.ctx.follower.command(
            max(-1.0, min(1.0, error)), control.approach_speed_mm_s, tick.dt_s
        )

    def _stand_for_the_camera(self, tick: TickInput, control: ControlConfig) -> None:
        """No frame: stand (and look) before the drive loop's frame timeout would pass (a
        camera back within frame_lost_abort_s lets the following go on), then abort."""
        if frame_overdue(tick, control.frame_timeout_s):
            self.command = STAND_AND_LOOK
        if tick.no_frame_s > control.frame_lost_abort_s:
            pose = self.ctx.dr.pose
            raise MissionAbortError(
                f"no camera frame for {tick.no_frame_s:.1f} s (frame_lost_abort_s = "
                f"{control.frame_lost_abort_s:g}): stopped at ({pose.x_mm:.0f}, "
                f"{pose.y_mm:.0f}) mm"
            )


def _recover_line(ctx: DriveContext, follow: _Follow) -> Behaviour:
    """Stop, search for the line; abort the job safely when it stays lost."""
    ctx.change(MissionState.SEARCH, f"no path for {follow.lost_frames} frames")
    lost = ctx.config.line_lost
    yield from settle(lost.settle_ticks)
    found = yield from search_line(
        lost.search_angle_rad,
        lost.search_rate_rad_s,
        ctx.config.turn.reacquire_error_max,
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


def _to_junction(ctx: DriveContext, guide: LegGuide, step: RouteStep, fix: MapFix) -> Behaviour:
    """Follow the line until the junction is confirmed (or passed by dead reckoning); returns
    the map fix after it (the junction's, or the one before when it went unseen)."""
    j = ctx.config.junction
    kind = LandmarkKind.junction(step.action, j, step.branches)
    watch = LandmarkWatch(kind, step.distance_mm, j.window_mm)
    follow = _Follow(ctx, guide.leg, guide.reference)
    room_mm = slip_room_mm(j, guide.leg, step)
    while True:
        tick: TickInput = yield follow.command
        s_mm = fix.s_at(tick.travelled_mm)
        extra_mm = slip_extra_mm(tick.travelled_mm - fix.travelled_mm, j.slip_allowance, room_mm)
        far_mm = j.window_mm + extra_mm  # how far past the first sight it may come
        sighting = watch.update(tick, s_mm, ctx.dr.speed_mm_s, far_mm)
        if sighting is not None:
            return _fix_at_junction(ctx, step, fix, sighting)
        if watch.left_behind(far_mm):
            ctx.change(MissionState.JUNCTION, f"{step.junction} not seen: acting on dead reckoning")
            return fix
        speed = _approach_speed(ctx.config.control, watch.ahead_mm, guide.speed_limit, s_mm)
        if not follow.step(tick, speed, s_mm):
            yield from _recover_line(ctx, follow)


def _fix_at_junction(ctx: DriveContext, step: RouteStep, fix: MapFix, sighting: Sighting) -> MapFix:
    """The junction confirmed: learn the grip, correct the dead reckoning; the new map fix."""
    lookahead_mm = ctx.config.junction.lookahead_mm
    new_fix = _refix(
        ctx.dr,
        ctx.config.vehicle,
        fix,
        step.distance_mm - lookahead_mm,
        sighting.first_travelled_mm,
    )
    _correct_before(ctx.dr, step, lookahead_mm - sighting.since_mm)
    ctx.change(MissionState.JUNCTION, f"{step.junction} seen, action {step.action.value}")
    return new_fix


def slip_room_mm(junction: JunctionConfig, leg: Leg, step: RouteStep) -> float:
    """How far step's window may grow past its far edge before it would reach the window of
    the next landmark on the leg (the next junction's, or the terminal's near edge)."""
    j = junction
    later = [s.distance_mm for s in leg.steps if s.distance_mm > step.distance_mm]
    if later:
        next_start_mm = min(later) - j.lookahead_mm - j.window_mm
    else:
        next_start_mm = leg.length_mm - j.terminal_lookahead_mm - j.window_mm
    far_edge_mm = step.distance_mm - j.lookahead_mm + j.window_mm
    return max(0.0, next_start_mm - far_edge_mm)


def _approach_speed(
    control: ControlConfig, to_go_mm: float, curve: CurveSpeedLimit, s_mm: float
) -> float:
    """Cruise, braking toward a point to_go_mm ahead, and never faster than the curve at s_mm."""
    c = control
    speed = approach_speed_mm_s(
        to_go_mm, c.cruise_speed_mm_s, c.approach_speed_mm_s, c.brake_decel_mm_s2, c.slow_zone_mm
    )
    return min(speed, curve.at(s_mm))


def _refix(
    dr: DeadReckoning, vehicle: VehicleConfig, fix: MapFix, s_mm: float, travelled_mm: float
) -> MapFix:
    """A new map fix at arc position s_mm, reached after travelled_mm; the stretch since the
    last fix (map length against the distance the dead reckoning drove) teaches the grip."""
    map_mm = s_mm - fix.s_mm
    driven_mm = travelled_mm - fix.travelled_mm
    if map_mm >= vehicle.grip_min_stretch_mm:
        dr.learn_grip(map_mm, driven_mm, vehicle.grip_weight, (vehicle.grip_min, vehicle.grip_max))
    return MapFix(s_mm, travelled_mm)


def _correct_before(dr: DeadReckoning, step: RouteStep, behind_mm: float) -> None:
    """Snap the dead reckoning to the point behind_mm before the junction, on the arrival line."""
    c, s = math.cos(step.heading_in_rad), math.sin(step.heading_in_rad)
    x_mm, y_mm = step.position_mm
    dr.correct(x_mm - behind_mm * c, y_mm - behind_mm * s, step.heading_in_rad)


def _pass_straight(ctx: DriveContext, step: RouteStep, fix: MapFix, leg: Leg) -> Behaviour:
    """Follow on across the junction until its branch has left the camera's view (the branch
    must not lead the robot off the leg's tape)."""
    cfg = ctx.config
    end_mm = step.distance_mm - cfg.junction.junction_gone_mm + cfg.junction.window_mm / 4.0
    follow = _Follow(ctx, leg)
    while True:
        tick: TickInput = yield follow.command
        if fix.s_at(tick.travelled_mm) >= end_mm:
            break
        if not follow.step(tick, cfg.control.approach_speed_mm_s):
            yield from _recover_line(ctx, follow)
    ctx.change(MissionState.FOLLOW, f"passed {step.junction}")
    return None


def _drive_onto(ctx: DriveContext, step: RouteStep) -> Behaviour:
    """Drive blind up to the junction (stopping early by the motors' lag), then settle."""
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
    return None


def _turn_at(ctx: DriveContext, step: RouteStep) -> Behaviour:
    """Drive blind onto the junction, turn to the new branch; returns the map fix there."""
    cfg = ctx.config
    yield from _drive_onto(ctx, step)
    angle_rad = wrap_angle(step.heading_out_rad - step.heading_in_rad)
    ctx.change(MissionState.TURN, f"turning {math.degrees(angle_rad):+.0f} deg at {step.junction}")
    closed, _ = yield from turn_to_line(
        angle_rad, cfg.turn, cfg.vehicle, turned_since(ctx.dr), BLIND_CLOSE_FRAMES
    )
    if not closed:
        raise MissionAbortError(f"turn at {step.junction} did not find the branch line")
    # position: the turn was in place on the junction; heading: the turn may have closed a little
    # early (the PID aligns the rest), so the dead reckoning keeps its own integrated heading
    ctx.dr.correct(*step.position_mm)
    ctx.follower.reset()
    ctx.change(MissionState.FOLLOW, f"line re-acquired after the turn at {step.junction}")
    return MapFix(step.distance_mm, ctx.dr.travelled_mm)


def _to_terminal(ctx: DriveContext, guide: LegGuide, fix: MapFix) -> Behaviour:
    """Follow to the end of the leg; stop when the ROI empties (debounced) near the tape end."""
    cfg, leg = ctx.config, guide.leg
    j = cfg.junction
    watch = LandmarkWatch(LandmarkKind.terminal(j), leg.length_mm, j.window_mm)
    follow = _Follow(ctx, leg, guide.reference)
    tape = TapeCoverage(j)
    while True:
        tick: TickInput = yield follow.command
        s_mm = fix.s_at(tick.travelled_mm)
        sighting = watch.update(tick, s_mm, ctx.dr.speed_mm_s)
        if sighting is not None:
            _stop_at_the_end(ctx, leg, watch, sighting, tick.dt_s)
            break
        if watch.left_behind(j.dr_stop_margin_mm) and not watch.sighted:
            # something dark continues the tape (a drop area laid right behind its end) or fills
            # the view: the dead reckoning, corrected at the last junction, says it ends here
            ctx.change(MissionState.TERMINAL, f"end of {leg.end} by dead reckoning (dark beyond)")
            break
        speed = _approach_speed(cfg.control, watch.ahead_mm, guide.speed_limit, s_mm)
        if watch.ahead_mm < j.window_mm / 2.0:
            speed = min(speed, cfg.control.terminal_speed_mm_s)
        dark_ahead = tape.dark_ahead(tick.observation, watch.in_window)
        if watch.seen or dark_ahead or watch.ahead_mm < j.terminal_blind_mm:
            # near the end the tape only shrinks in the view; more dark (or a side exit) is the
            # drop area beyond it, whose centroid must not steer: straight on, blind, as over
            # the last few centimetres of the (straight) tape end anyway
            follow.command = ctx.follower.straight(min(speed, cfg.control.terminal_speed_mm_s))
        elif not follow.step(tick, speed, s_mm) and not watch.in_window:
            yield from _recover_line(ctx, follow)
    yield STOP
    return None


def _stop_at_the_end(
    ctx: DriveContext, leg: Leg, watch: LandmarkWatch, sighting: Sighting, dt_s: float
) -> None:
    """The terminal confirmed: correct the dead reckoning to where the ROI emptied."""
    # the ROI emptied somewhere in the tick before the first terminal frame: half a tick
    half_tick_mm = 0.5 * sighting.first_speed_mm_s * dt_s
    behind_mm = watch.kind.lookahead_mm - half_tick_mm - sighting.since_mm
    c, s = math.cos(leg.end_heading_rad), math.sin(leg.end_heading_rad)
    x_mm, y_mm = (float(v) for v in leg.polyline_mm[-1])
    ctx.dr.correct(x_mm - behind_mm * c, y_mm - behind_mm * s, leg.end_heading_rad)
    ctx.change(MissionState.TERMINAL, f"path ends at {leg.end}")
