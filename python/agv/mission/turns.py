"""Turns in place closed by re-acquiring the line, and the search when the line is lost."""

from __future__ import annotations

from collections.abc import Callable

from agv.config import TurnConfig, VehicleConfig
from agv.mission.line_follow import rotation_command
from agv.mission.ticks import STOP, Behaviour, TickInput
from agv.mission.turn_profile import TurnLimits, TurnProfile


def on_line(observation: object, error_max: float) -> bool:
    """The observation shows the path close to the image's axis."""
    if observation is None or not observation.path_found:  # type: ignore[attr-defined]
        return False
    return abs(float(observation.error)) <= error_max  # type: ignore[attr-defined]


def centred(observation: object, direction: float, turn: TurnConfig) -> bool:
    """The path is on the line and at most centred_error_max ahead in the turn's direction.

    A path just past the axis counts too; one far past it (beyond reacquire_error_max) is
    another line at the image's edge, not the branch."""
    if not on_line(observation, turn.reacquire_error_max):
        return False
    return direction * float(observation.error) <= turn.centred_error_max  # type: ignore[attr-defined]


def turn_to_line(
    angle_rad: float,
    turn: TurnConfig,
    vehicle: VehicleConfig,
    turned_rad: Callable[[], float],
    blind_close_frames: int = 0,
) -> Behaviour:
    """Turn by angle_rad on a ruckig profile; the line closes the turn. Returns (closed, turned).

    From reacquire_after_fraction of the profile on, and once the dead reckoning (turned_rad())
    has turned to within reacquire_within_rad of the angle, the turn ends on the first frame
    that shows the path centred: no more than centred_error_max still ahead in the turn's
    direction (or already past the axis). The first sighting (|error| <= reacquire_error_max)
    comes about 10 degrees early, since the camera looks ahead of the track centre.
    If the profile ends first, the turn goes on slowly until the dead reckoning has turned up
    to search_extra_rad past the angle. With blind_close_frames > 0, once the dead reckoning has
    turned the angle, that many frames in a row without any path (a hard shadow over the
    view) close the turn too: the dead reckoning says where the line is.
    `closed` is False when the line never came back (the caller stops safely). The camera's
    silence is the drive loop's to notice (MissionRunner.drive), blind or looking.
    """
    limits = TurnLimits(turn.max_rate_rad_s, turn.max_accel_rad_s2, turn.max_jerk_rad_s3)
    profile = TurnProfile(angle_rad, limits)
    direction = 1.0 if angle_rad >= 0.0 else -1.0
    elapsed_s = 0.0
    command = rotation_command(0.0, vehicle, look=False)
    while elapsed_s < profile.duration_s:
        tick: TickInput = yield command
        elapsed_s += tick.dt_s
        done_rad, rate_rad_s = profile.at(elapsed_s)
        fraction = abs(done_rad) / max(abs(angle_rad), 1e-9)
        close_enough = abs(angle_rad - turned_rad()) <= turn.reacquire_within_rad
        if (
            fraction >= turn.reacquire_after_fraction
            and close_enough
            and centred(tick.observation, direction, turn)
        ):
            return True, done_rad
        look_from = turn.reacquire_after_fraction - 0.1
        command = rotation_command(rate_rad_s, vehicle, look=fraction >= look_from)
    # on slipping tracks the profile turns less than planned: go on slowly until the dead
    # reckoning (whose grip knows the slip) has turned search_extra_rad past the angle, within
    # a time that the nominal rate would need three times over
    command = rotation_command(direction * turn.search_rate_rad_s, vehicle)
    extra_rad = direction * (turned_rad() - angle_rad)
    budget_s = 3.0 * (turn.search_extra_rad - extra_rad) / turn.search_rate_rad_s
    searched_s = 0.0
    blind = 0
    while extra_rad < turn.search_extra_rad and searched_s < budget_s:
        tick = yield command
        searched_s += tick.dt_s
        extra_rad = direction * (turned_rad() - angle_rad)
        if centred(tick.observation, direction, turn):
            return True, angle_rad + direction * extra_rad
        obs = tick.observation
        blind = blind + 1 if obs is not None and not obs.path_found and extra_rad >= 0 else 0
        if blind_close_frames > 0 and blind >= blind_close_frames:
            return True, angle_rad + direction * extra_rad
    return False, angle_rad + direction * extra_rad


def search_line(
    sweep_rad: float,
    rate_rad_s: float,
    error_max: float,
    vehicle: VehicleConfig,
) -> Behaviour:
    """Sweep left, then right, then back to the start; returns True as soon as the line shows."""
    plan = [(-1.0, sweep_rad), (1.0, 2.0 * sweep_rad), (-1.0, sweep_rad)]
    for direction, span_rad in plan:
        turned_rad = 0.0
        command = rotation_command(direction * rate_rad_s, vehicle)
        while turned_rad < span_rad:
            tick: TickInput = yield command
            turned_rad += rate_rad_s * tick.dt_s
            if on_line(tick.observation, error_max):
                return True
    yield STOP
    return False


def settle(ticks: int) -> Behaviour:
    """Hold still for a number of ticks (lets the tracks' lag die out before a turn)."""
    for _ in range(ticks):
        yield STOP
    return None
