"""Mission building blocks: turn profiles, debouncing, speed profile, dead reckoning, frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.frames import cell_to_robot, robot_to_cell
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


def test_frame_watch_aborts_at_most_its_timeout_after_the_last_frame() -> None:
    from agv.mission.frame_watch import FrameWatch
    from agv.mission.ticks import MissionAbortError, TickInput

    dt_s = 1.0 / 30.0
    pose = Pose(0.0, 0.0, 0.0)

    def tick(observation: object) -> TickInput:
        return TickInput(0.0, dt_s, observation, pose, 0.0)

    watch = FrameWatch(0.2, "a test turn")
    for _ in range(100):
        watch.update(tick(None), asked=False)  # blind ticks never count
    watch.update(tick(object()), asked=True)
    for _ in range(5):  # 5 ticks without a frame: the next one would still be at 200 ms
        watch.update(tick(None), asked=True)
    watch.update(tick(object()), asked=True)  # a frame: the count starts again
    for _ in range(5):
        watch.update(tick(None), asked=True)
    with pytest.raises(MissionAbortError, match="no camera frame for 0.20 s during a test turn"):
        watch.update(tick(None), asked=True)  # the 6th: 200 ms after the last frame
