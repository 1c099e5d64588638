"""Several robots in one SimWorld: each drives on its own, sees the others, and the truth
measures how close their footprints come."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agv.sim.config import DriveConfig, OnboardEffects, SimConfig
from agv.sim.kinematics import Pose
from agv.sim.robot_body import (
    BODY_LENGTH_MM,
    BODY_WIDTH_MM,
    HULL_SIDE_BGR,
    fill_polygons,
    onboard_polygons,
)
from agv.sim.separation import footprint, min_separation_mm
from agv.sim.world import SimWorld

SMALL = 820
NOISY = SimConfig(drive=DriveConfig(speed_noise=0.05, yaw_noise_rad_s=0.05, slip=0.02))
PLAIN = SimConfig(onboard=OnboardEffects(glare=0.0, noise_sigma=0.0, motion_blur=False))


def drive(world: SimWorld, commands: dict[int, tuple[float, float]], seconds: float) -> None:
    """Hold each robot's command for `seconds`, stepping at 30 Hz."""
    for index, (left, right) in commands.items():
        world.robot(index).set_wheels(left, right)
    for _ in range(round(seconds * 30)):
        world.step(1 / 30)


def test_robot_zero_is_the_world_itself_and_others_are_added_by_index():
    w = SimWorld(seed=3)
    assert w.robot_count == 1 and w.robot(0).pose == w.pose
    assert w.add_robot(0.0, -400.0, 0.0) == 1
    assert w.add_robot(420.0, -200.0, math.pi / 2) == 2
    assert w.robot_count == 3
    assert w.robot(2).pose == Pose(420.0, -200.0, math.pi / 2)
    assert w.poses == [w.pose, w.robot(1).pose, w.robot(2).pose]
    w.robot(1).set_pose(10.0, -390.0, 0.5)
    assert w.robot(1).pose == Pose(10.0, -390.0, 0.5) and w.pose == Pose(-420.0, -400.0, 0.0)


def test_a_missing_robot_and_a_bad_pose_are_refused_by_value():
    w = SimWorld(seed=3)
    with pytest.raises(IndexError, match=r"robot index 1: the cell holds robots 0\.\.0"):
        w.robot(1)
    with pytest.raises(ValueError, match=r"heading_rad=nan must be finite"):
        w.add_robot(0.0, 0.0, math.nan)
    w.add_robot(0.0, -400.0, 0.0)
    with pytest.raises(ValueError, match=r"wheel command right=1\.5"):
        w.robot(1).set_wheels(0.0, 1.5)


def test_each_robot_drives_on_its_own_command():
    w = SimWorld(seed=3)
    w.add_robot(0.0, -800.0, 0.0)
    drive(w, {0: (0.0, 0.0), 1: (0.6, 0.6)}, 1.0)
    assert w.pose == Pose(-420.0, -400.0, 0.0)
    assert w.robot(1).pose.x_mm == pytest.approx(150.0 - 250.0 * 0.6 * 0.08, abs=2.0)
    assert w.robot(1).track_speeds_mm_s == pytest.approx((150.0, 150.0), abs=0.5)
    assert w.robot(1).wheel_commands == (0.6, 0.6) and w.wheel_commands == (0.0, 0.0)


def test_adding_robots_leaves_robot_zero_exactly_as_it_was():
    """Each robot draws its slip noise from its own stream: robot 0's run is the single-robot
    run, bit for bit, whatever the others do."""
    alone, crowded = SimWorld(seed=4, config=NOISY), SimWorld(seed=4, config=NOISY)
    crowded.add_robot(0.0, -800.0, 0.0)
    crowded.add_robot(0.0, -1200.0, 0.0)
    drive(alone, {0: (0.7, 0.6)}, 2.0)
    drive(crowded, {0: (0.7, 0.6), 1: (0.7, 0.6), 2: (0.2, 0.5)}, 2.0)
    assert crowded.pose == alone.pose
    # the same command, another noise stream: robot 1 ends elsewhere than robot 0 would
    shifted = crowded.robot(1).pose
    assert (shifted.x_mm - 420.0, shifted.y_mm + 400.0) != (alone.pose.x_mm, alone.pose.y_mm)


def test_the_same_seed_and_commands_give_the_same_fleet():
    a, b = SimWorld(seed=5, config=NOISY), SimWorld(seed=5, config=NOISY)
    for w in (a, b):
        w.add_robot(140.0, -300.0, 0.0)
        w.add_robot(700.0, -300.0, math.pi)
        drive(w, {0: (0.5, 0.55), 1: (0.4, 0.3), 2: (0.6, 0.6)}, 1.5)
    assert a.poses == b.poses
    assert np.array_equal(a.robot(2).render_onboard(), b.robot(2).render_onboard())


def test_each_robot_places_with_its_own_random_error():
    a, b = SimWorld(seed=6), SimWorld(seed=6)
    b.add_robot(0.0, -800.0, 0.0)
    other = b.robot(1).place_object(400.0, 100.0)
    assert a.place_object(700.0, 150.0) == b.place_object(700.0, 150.0)
    assert other.placed_mm != a.objects[0].placed_mm and math.dist(other.placed_mm, (400, 100)) < 5


def body_view(others: list[Pose]) -> tuple[SimWorld, np.ndarray, np.ndarray]:
    """Robot 0 at (-300, -400) facing +x: its frame with the other robots and without them."""
    empty = SimWorld(seed=7, config=PLAIN)
    crowded = SimWorld(seed=7, config=PLAIN)
    for w in (empty, crowded):
        w.set_pose(-300.0, -400.0, 0.0)
    for p in others:
        crowded.add_robot(p.x_mm, p.y_mm, p.heading_rad)
    return crowded, crowded.render_onboard(), empty.render_onboard()


def test_a_robot_ahead_fills_the_onboard_frame_where_the_camera_model_puts_it():
    world, frame, bare = body_view([Pose(0.0, -400.0, 0.0)])  # 300 mm straight ahead
    cam = world.config.onboard_camera
    # the hull's back face (x 205 mm in robot 0's frame), 50 mm up, on the tape's line
    u, v = np.round(cam.project(np.array([[205.0, 0.0, 50.0]]))[0]).astype(int)
    bgr = frame[v, u].astype(int)
    assert max(bgr) - min(bgr) <= 6 and 20 < bgr.mean() < HULL_SIDE_BGR[0] + 10  # grey
    assert not np.array_equal(bare[v, u], frame[v, u])
    # nothing else changes: the changed pixels are the projected body's, and it is all changed
    drawn = np.zeros(frame.shape[:2], np.uint8)
    faces = onboard_polygons(cam, world.pose, [world.robot(1).pose])
    fill_polygons(drawn, [(px, (255, 255, 255)) for px, _ in faces])
    changed = (frame != bare).any(axis=2)
    inside = cv2.erode(drawn, np.ones((3, 3), np.uint8)) > 0
    near = cv2.dilate(drawn, np.ones((3, 3), np.uint8)) > 0
    assert changed[inside].mean() > 0.97 and not changed[~near].any()
    assert 3000 < inside.sum() < 300 * 300 / 2


def test_a_robot_beside_the_tape_shows_on_its_side_of_the_frame():
    """A robot ahead on the cell's +y side is on robot 0's right (the cell frame's z is down)."""
    _, frame, bare = body_view([Pose(100.0, -250.0, math.pi / 2)])
    columns = np.flatnonzero((frame != bare).any(axis=2).any(axis=0))
    assert columns.min() > 150


def test_a_robot_behind_the_camera_changes_nothing():
    _, frame, bare = body_view([Pose(-600.0, -400.0, 0.0), Pose(-300.0, -100.0, 0.0)])
    assert np.array_equal(frame, bare)


def test_the_remote_camera_sees_every_robot_on_its_floor():
    w = SimWorld(seed=8)
    w.set_pose(420.0, -20.0, math.pi / 2)  # robot 0 at terminal 2, facing the markers
    w.add_robot(700.0, -200.0, math.pi / 2)  # robot 1 in destination 3's spur
    empty = SimWorld(seed=8)
    empty.set_pose(-2000.0, -2000.0, 0.0)
    cam = w.remote_camera(SMALL)
    photo, bare = w.render_remote(SMALL), empty.render_remote(SMALL)
    for x, y in ((420.0, 40.0), (700.0, -140.0)):  # hull tops beside the tape, 100 mm up
        u, v = np.round(cam.project(np.array([[x, y, -100.0]]))[0]).astype(int)
        bgr, wood = photo[v, u].astype(int), bare[v, u].astype(int)
        assert max(bgr) - min(bgr) < 15 and bgr.mean() < 100 < wood[2] - wood[0]
    # the body covers the floor only there: far from both robots the photos agree
    assert np.abs(photo[:, 600:].astype(int) - bare[:, 600:].astype(int)).max() < 40


def test_footprints_side_by_side_and_turned_are_measured_exactly():
    assert min_separation_mm([Pose(0, 0, 0), Pose(0, 200, 0)]) == pytest.approx(40.0)
    turned = Pose(300.0, 0.0, math.pi / 2)  # its 160 mm width now along x
    assert min_separation_mm([Pose(0, 0, 0), turned]) == pytest.approx(300 - 80 - 110)
    three = [Pose(0, 0, 0), Pose(1000, 0, 0), Pose(1000, 190, math.pi)]
    assert min_separation_mm(three) == pytest.approx(190 - BODY_WIDTH_MM)
    assert min_separation_mm([Pose(0, 0, 0), Pose(BODY_LENGTH_MM - 5, 0, 0.3)]) == 0.0
    assert min_separation_mm([Pose(0, 0, 0)]) == math.inf


poses = st.builds(
    Pose,
    st.floats(-600, 600),
    st.floats(-600, 600),
    st.floats(-math.pi, math.pi),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(poses, min_size=2, max_size=6))
def test_the_pruned_minimum_is_the_minimum_over_every_pair(fleet):
    brute = min(
        footprint(a).distance(footprint(b)) for i, a in enumerate(fleet) for b in fleet[i + 1 :]
    )
    assert min_separation_mm(fleet) == pytest.approx(brute, abs=1e-9)


def test_the_closest_approach_is_the_minimum_after_every_physics_step():
    w = SimWorld(seed=9)
    w.set_pose(0.0, -400.0, 0.0)
    w.add_robot(400.0, -380.0, math.pi)  # head on, 20 mm to the side
    w.add_robot(0.0, -1400.0, 0.0)
    per_step = []
    for k in range(180):
        speed = 0.5 if k < 100 else -0.5  # close in, then back off
        w.set_wheels(speed, speed)
        w.robot(1).set_wheels(speed, speed)
        w.step(w.config.physics_dt_s)
        per_step.append(w.min_separation_mm())
    assert w.closest_approach_mm == min(per_step)
    assert 0.0 < w.closest_approach_mm < 100.0 and w.contacts == []


def test_overlapping_footprints_are_one_contact_until_they_part():
    w = SimWorld(seed=9)
    w.set_pose(0.0, -400.0, 0.0)
    w.add_robot(300.0, -400.0, math.pi)  # 80 mm apart, facing each other
    drive(w, {0: (0.5, 0.5), 1: (0.5, 0.5)}, 0.6)
    assert w.closest_approach_mm == 0.0 and w.min_separation_mm() == 0.0
    assert len(w.contacts) == 1
    t_s, i, j = w.contacts[0]
    assert (i, j) == (0, 1) and 0.3 < t_s < 0.5  # 80 mm at 2 x 125 mm/s after the lag
    w.robot(1).set_pose(600.0, -400.0, math.pi)
    drive(w, {0: (0.0, 0.0), 1: (0.0, 0.0)}, 0.1)
    drive(w, {1: (0.8, 0.8)}, 2.0)
    assert len(w.contacts) == 2


@pytest.mark.parametrize("gap_mm", [280.0, 500.0])
def test_a_robot_ahead_on_the_tape_leaves_the_line_follower_s_view_alone(gap_mm):
    """The line pipeline looks at the floor just ahead: a robot one block ahead (centres 280 mm
    apart, 60 mm between the footprints) is above the rows it reads."""
    from agv import _core

    pipeline = _core.LinePipeline()
    _, frame, bare = body_view([Pose(-300.0 + gap_mm, -400.0, 0.0)])
    assert not np.array_equal(frame, bare)  # it is in the picture, above the rows read
    seen = [pipeline.process(f) for f in (bare, frame)]
    assert len({(o.error, o.junction, o.far_exit, o.dark_px) for o in seen}) == 1
