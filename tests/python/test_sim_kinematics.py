"""Tracked drive against closed form: straight run, turn in place, lag, slip; the clock."""

import math

import pytest

from agv.sim.config import DriveConfig, SimConfig
from agv.sim.world import SimWorld

V, W, TAU = 250.0, 150.0, 0.08


def lagged_distance(v, t, tau=TAU):
    """Distance of a first-order lag toward speed v from rest after t seconds."""
    return v * (t - tau * (1.0 - math.exp(-t / tau)))


@pytest.fixture(scope="module")
def world():
    return SimWorld(seed=3)


def run(world, left, right, seconds, pose=(0.0, -400.0, 0.0), dt=1 / 30):
    world.set_pose(*pose)
    world.set_wheels(left, right)
    for _ in range(round(seconds / dt)):
        world.step(dt)
    return world.pose


def test_straight_run_matches_the_lagged_closed_form(world):
    pose = run(world, 1.0, 1.0, 2.0)
    assert pose.x_mm == pytest.approx(lagged_distance(V, 2.0), abs=0.5)
    assert pose.y_mm == pytest.approx(-400.0, abs=1e-9)
    assert pose.heading_rad == pytest.approx(0.0, abs=1e-12)


def test_half_speed_backwards(world):
    pose = run(world, -0.5, -0.5, 1.0, pose=(100.0, -400.0, math.pi / 2))
    assert pose.y_mm == pytest.approx(-400.0 - lagged_distance(V / 2, 1.0), abs=0.5)
    assert pose.x_mm == pytest.approx(100.0, abs=1e-9)


def test_turn_in_place_left_track_forward_turns_right_heading_grows(world):
    pose = run(world, 0.5, -0.5, 1.0)
    omega = 2 * 0.5 * V / W
    assert pose.heading_rad == pytest.approx(lagged_distance(omega, 1.0), abs=1e-3)
    assert math.hypot(pose.x_mm, pose.y_mm + 400.0) < 1e-6


def test_arc_radius_of_unequal_tracks(world):
    # Steady state: R = W (vl + vr) / (2 (vl - vr)); start from speed by a long warm-up circle.
    run(world, 1.0, 0.5, 3.0)
    start = world.pose
    world.set_wheels(1.0, 0.5)
    for _ in range(30):
        world.step(1 / 30)
    end = world.pose
    radius = W * (1.0 + 0.5) / (2 * (1.0 - 0.5))
    chord = math.hypot(end.x_mm - start.x_mm, end.y_mm - start.y_mm)
    dtheta = (end.heading_rad - start.heading_rad) % (2 * math.pi)
    assert dtheta == pytest.approx(V * 0.5 / W, abs=1e-3)
    assert chord == pytest.approx(2 * radius * math.sin(dtheta / 2), abs=0.05)


def test_slip_shortens_the_run():
    cfg = SimConfig(drive=DriveConfig(slip=0.1))
    w = SimWorld(seed=3, config=cfg)
    pose = run(w, 1.0, 1.0, 2.0)
    assert pose.x_mm == pytest.approx(0.9 * lagged_distance(V, 2.0), abs=0.5)


def test_step_size_does_not_change_the_result(world):
    a = run(world, 0.8, 0.3, 1.5, dt=1 / 30)
    b = run(world, 0.8, 0.3, 1.5, dt=1 / 60)
    assert a.x_mm == pytest.approx(b.x_mm, abs=0.2) and a.y_mm == pytest.approx(b.y_mm, abs=0.2)


def test_clock_and_bad_commands(world):
    t0 = world.time_s
    world.step(0.25)
    assert world.time_s == pytest.approx(t0 + 0.25)
    with pytest.raises(ValueError, match="left=1.5"):
        world.set_wheels(1.5, 0.0)
    with pytest.raises(ValueError, match="right=nan"):
        world.set_wheels(0.0, float("nan"))
    with pytest.raises(ValueError, match="dt_s=-1"):
        world.step(-1)


def test_a_standing_robot_does_not_turn_under_drive_noise():
    """Before: the yaw noise of a slipping drive turned a robot at rest (0.01 rad/s per step:
    the heading wandered by about 1 mrad per second with the wheels stopped)."""
    noisy = SimWorld(seed=4, config=SimConfig(drive=DriveConfig(slip=0.25, yaw_noise_rad_s=0.01)))
    before = noisy.pose
    run(noisy, 0.0, 0.0, 2.0, pose=(before.x_mm, before.y_mm, before.heading_rad))
    assert noisy.pose == before
    turned = run(noisy, 0.6, 0.6, 1.0)  # and it still wanders while it drives
    assert turned.heading_rad != 0.0 and abs(turned.heading_rad) < 0.05
