"""Mission building blocks: turn profiles, debouncing, speed profile, dead reckoning, frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from agv.map.frames import cell_to_robot, robot_to_cell
from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.junction_debounce import Debouncer
from agv.mission.speed_profile import approach_speed_mm_s
from agv.mission.turn_profile import TurnLimits, TurnProfile, TurnProfileError

LIMITS = TurnLimits(max_rate_rad_s=1.2, max_accel_rad_s2=2.5, max_jerk_rad_s3=10.0)


@pytest.mark.parametrize("angle_rad", [math.pi / 2, -math.pi / 2, math.pi])
def test_turn_profile_reaches_the_angle_at_rest_within_the_limits(angle_rad: float) -> None:
    profile = TurnProfile(angle_rad, LIMITS)
    times = np.linspace(0.0, profile.duration_s, 400)
    samples = np.array([profile.at(t) for t in times])
    assert samples[-1, 0] == pytest.approx(angle_rad, abs=1e-9)
    assert samples[0, 1] == pytest.approx(0.0, abs=1e-9)
    assert samples[-1, 1] == pytest.approx(0.0, abs=1e-9)
    assert np.max(np.abs(samples[:, 1])) <= LIMITS.max_rate_rad_s + 1e-9
    accel = np.diff(samples[:, 1]) / np.diff(times)
    assert np.max(np.abs(accel)) <= LIMITS.max_accel_rad_s2 * 1.01
    jerk = np.diff(accel) / np.diff(times)[1:]
    assert np.max(np.abs(jerk)) <= LIMITS.max_jerk_rad_s3 * 1.05  # smooth: no acceleration steps
    # monotone: a turn never swings back
    assert np.all(np.diff(samples[:, 0]) * math.copysign(1.0, angle_rad) >= -1e-12)


def test_turn_profile_duration_grows_with_the_angle_and_rejects_bad_limits() -> None:
    assert TurnProfile(math.pi, LIMITS).duration_s > TurnProfile(math.pi / 2, LIMITS).duration_s
    with pytest.raises(TurnProfileError, match="max_jerk_rad_s3 = 0"):
        TurnProfile(1.0, TurnLimits(1.0, 1.0, 0.0))


def test_debouncer_needs_consecutive_frames_and_fires_once() -> None:
    debounce = Debouncer(3)
    seen = [True, True, False, True, True, True, True, True, False, True, True, True]
    fired = [i for i, s in enumerate(seen) if debounce.update(s)]
    assert fired == [5, 11]


def test_speed_profile_brakes_into_the_approach_speed() -> None:
    args = {"cruise_mm_s": 150.0, "approach_mm_s": 60.0, "decel_mm_s2": 150.0, "slow_zone_mm": 60.0}
    assert approach_speed_mm_s(10.0, **args) == 60.0
    assert approach_speed_mm_s(60.0, **args) == 60.0
    assert approach_speed_mm_s(1000.0, **args) == 150.0
    # v^2 = 60^2 + 2 * 150 * 20 -> 103.9 mm/s at 20 mm into the braking zone
    assert approach_speed_mm_s(80.0, **args) == pytest.approx(math.sqrt(3600 + 6000))


def test_dead_reckoning_straight_run_and_turn_in_place_match_closed_form() -> None:
    dr = DeadReckoning(Pose(0.0, 0.0, 0.0), top_speed_mm_s=250.0, track_width_mm=150.0, lag_s=0.0)
    for _ in range(100):
        dr.update(0.4, 0.4, 0.01)  # 100 mm/s for 1 s
    assert (dr.pose.x_mm, dr.pose.y_mm) == pytest.approx((100.0, 0.0))
    assert dr.travelled_mm == pytest.approx(100.0)
    for _ in range(100):
        dr.update(0.3, -0.3, 0.01)  # left faster: heading grows (a right turn) at 1 rad/s
    assert dr.pose.heading_rad == pytest.approx(1.0)
    assert (dr.pose.x_mm, dr.pose.y_mm) == pytest.approx((100.0, 0.0))


def test_dead_reckoning_lag_delays_the_speed_like_a_first_order_motor() -> None:
    dr = DeadReckoning(Pose(0.0, 0.0, 0.0), 250.0, 150.0, lag_s=0.08)
    for _ in range(8):
        dr.update(1.0, 1.0, 0.01)
    assert dr.speed_mm_s == pytest.approx(250.0 * (1 - math.exp(-1.0)), rel=1e-6)


def test_cell_to_robot_follows_the_frames_of_design_section_4() -> None:
    # facing +y (toward the destinations): the cell's +x is to the robot's left
    pose = Pose(100.0, -100.0, math.pi / 2)
    assert cell_to_robot(100.0, 0.0, pose) == pytest.approx((100.0, 0.0))
    assert cell_to_robot(150.0, -100.0, pose) == pytest.approx((0.0, 50.0))


@given(
    st.floats(-1000, 1000), st.floats(-1000, 1000), st.floats(-math.pi, math.pi),
    st.floats(-500, 500), st.floats(-500, 500),
)  # fmt: skip
def test_robot_to_cell_inverts_cell_to_robot(
    x: float, y: float, heading: float, px: float, py: float
) -> None:
    pose = Pose(x, y, heading)
    assert robot_to_cell(*cell_to_robot(px, py, pose), pose) == pytest.approx((px, py), abs=1e-6)


def test_camera_watch_stops_a_moving_command_at_most_its_timeout_after_the_last_frame() -> None:
    from agv.mission.camera_watch import CameraWatch
    from agv.mission.ticks import STAND_AND_LOOK, TickInput, WheelCommand

    dt_s = 1.0 / 30.0
    pose = Pose(0.0, 0.0, 0.0)
    blind = WheelCommand(0.2, 0.2, look=False)
    watch = CameraWatch(0.2, started_s=0.0)

    def tick(k: int, fresh: bool) -> TickInput:
        t_s = k * dt_s
        return TickInput(t_s, dt_s, None, pose, 0.0, watch.saw(t_s, fresh))

    # the drive's start counts as a frame: 5 ticks without one, the 6th would be at 200 ms
    assert not any(watch.must_stop(tick(k, fresh=False), blind) for k in range(1, 6))
    assert watch.must_stop(tick(6, fresh=False), blind)  # 200 ms since the start: stop now
    assert not watch.must_stop(tick(6, fresh=False), STAND_AND_LOOK)  # standing is no motion
    assert not watch.must_stop(tick(7, fresh=True), blind)  # a frame: the count starts again
    watch.held(10.0)  # paused for 10 s: not camera silence
    assert not watch.must_stop(tick(7 + 300 + 5, fresh=False), blind)
    assert watch.must_stop(tick(7 + 300 + 6, fresh=False), blind)
    with pytest.raises(ValueError, match="frame timeout 0.0 s"):
        CameraWatch(0.0, 0.0)
