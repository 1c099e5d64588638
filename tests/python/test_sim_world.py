"""SimWorld: determinism, onboard frames, drop areas and objects seen by the remote camera."""

import math

import cv2
import numpy as np
import pytest

from agv.map import second_map_path
from agv.sim.config import SimConfig
from agv.sim.drop_areas import SHAPE_KINDS, lay_drop_area
from agv.sim.world import SimWorld

SMALL = 820


@pytest.fixture(scope="module")
def world():
    return SimWorld(seed=11)


def drive(world, seconds, left=0.8, right=0.75):
    world.set_wheels(left, right)
    frames = []
    for _ in range(round(seconds * 30)):
        world.step(1 / 30)
        frames.append(world.render_onboard())
    return frames


def test_same_seed_gives_identical_frames_and_jpegs():
    a, b = SimWorld(seed=5), SimWorld(seed=5)
    for w in (a, b):
        w.lay_drop_area(2)
    fa, fb = drive(a, 1.0), drive(b, 1.0)
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb, strict=True))
    assert a.pose == b.pose
    assert a.render_remote_jpeg(SMALL) == b.render_remote_jpeg(SMALL)
    assert a.drop_areas[2] == b.drop_areas[2]


def test_other_seed_gives_other_frames():
    a, b = SimWorld(seed=5), SimWorld(seed=6)
    assert not np.array_equal(a.render_onboard(), b.render_onboard())


def test_robot_starts_at_the_source_facing_along_the_path(world):
    world.set_pose(*world.cell_map.source_pose())
    assert (world.pose.x_mm, world.pose.y_mm, world.pose.heading_rad) == (-420.0, -400.0, 0.0)


def gray_at(world, robot_points):
    """Return the grey levels of the onboard frame where robot-frame floor points appear."""
    gray = cv2.cvtColor(world.render_onboard(), cv2.COLOR_BGR2GRAY)
    uv = np.round(world.config.onboard_camera.project(np.array(robot_points))).astype(int)
    return [int(gray[v, u]) for u, v in uv], gray


def test_onboard_frame_shows_the_tape_ahead_and_a_dark_horizon(world):
    world.set_pose(-300.0, -400.0, 0.0)
    (on_tape, beside), gray = gray_at(world, [[250.0, 0.0], [250.0, 45.0]])
    assert gray.shape == (300, 300)
    assert gray[:30].mean() < 50  # above the horizon
    assert on_tape < 60 < 100 < beside


def test_junction_branch_shows_on_the_physical_right(world):
    # Facing +x 100 mm before J1, destination 1's branch goes to +y: the robot's right (-y).
    world.set_pose(40.0, -400.0, 0.0)
    (right, left), _ = gray_at(world, [[100.0, -60.0], [100.0, 60.0]])
    assert right < 60 < 100 < left


def test_drop_area_shows_in_the_remote_image_and_clears(world):
    world.clear_drop_areas()
    before = world.render_remote(SMALL)
    area = world.lay_drop_area(3, 42)
    after = world.render_remote(SMALL)
    cam = world.remote_camera(SMALL)
    u, v = np.round(cam.project(np.array(area.drop_point_mm))[0]).astype(int)
    assert after[v, u].mean() < 70 < before[v, u].mean()
    assert world.drop_areas == {3: area}
    world.clear_drop_areas()
    assert abs(int(world.render_remote(SMALL)[v, u].mean()) - int(before[v, u].mean())) < 20


def test_laid_area_matches_the_generator_with_the_same_seed(world):
    assert world.lay_drop_area(1, 7) == lay_drop_area(1, np.random.default_rng(7))
    world.clear_drop_areas()


def test_placed_object_lands_near_its_target_and_is_visible(world):
    world.clear_objects()
    target = (700.0, 150.0)
    before = world.render_remote(SMALL)
    obj = world.place_object(*target)
    assert math.dist(obj.placed_mm, target) < 5.0
    after = world.render_remote(SMALL)
    u, v = np.round(world.remote_camera(SMALL).project(np.array(obj.placed_mm))[0]).astype(int)
    assert np.abs(after[v, u].astype(int) - before[v, u].astype(int)).sum() > 60
    assert world.objects == [obj]
    world.clear_objects()


def test_a_non_finite_object_target_is_refused_by_value(world):
    with pytest.raises(ValueError, match=r"object target \(nan, 10\.0\) mm must be finite"):
        world.place_object(math.nan, 10.0)


def test_markers_px_are_inside_the_full_frame(world):
    px = world.markers_px()
    assert px.shape == (10, 2)
    assert (px[:, 0] > 0).all() and (px[:, 0] < 3280).all() and (px[:, 1] > 0).all()
    assert px[0, 0] < px[4, 0] and px[0, 1] < px[5, 1]


def test_every_shape_kind_is_inside_its_square_and_clear_of_markers():
    rng = np.random.default_rng(1)
    for kind in SHAPE_KINDS:
        for k in (1, 4):
            area = lay_drop_area(k, rng, kind=kind)
            x0 = 280 * (k - 1)
            minx, miny, maxx, maxy = area.polygon_mm.bounds
            assert x0 < minx and maxx < x0 + 280 and miny > 0 and maxy < 280
            assert area.radius_mm >= 22.0 and area.kind == kind
            assert area.polygon_mm.buffer(-area.radius_mm + 0.6).contains(
                __import__("shapely").geometry.Point(area.drop_point_mm)
            )


def test_holed_kind_has_a_hole():
    area = lay_drop_area(2, 3, kind="holed")
    assert len(area.polygon_mm.interiors) == 1


def test_region_limits_where_the_area_lies():
    area = lay_drop_area(2, 9, region_mm=(40.0, 0.0, 240.0, 140.0))
    assert area.polygon_mm.bounds[3] <= 140.0 + 1e-9


def test_second_map_world_and_lighting_change():
    w = SimWorld(second_map_path(), seed=2, config=SimConfig(floor_px_per_mm=1.5))
    assert w.pose.heading_rad == pytest.approx(math.pi)
    first = w.render_onboard()
    from agv.sim.lighting import Lighting

    w.set_lighting(Lighting(exposure=1.0, spots=((1500.0, -620.0, 300.0, 0.5),)))
    assert w.render_onboard().mean() < first.mean()


def test_realtime_mode_follows_the_wall_clock():
    import time

    w = SimWorld(seed=1, config=SimConfig(realtime=True))
    start = time.monotonic()
    for _ in range(6):
        w.step(0.05)
    assert time.monotonic() - start >= 0.25


def test_lighting_change_reaches_the_remote_camera(world):
    from agv.sim.lighting import Lighting

    old = world.lighting
    bright = world.render_remote(SMALL).mean()
    world.set_lighting(Lighting(exposure=0.6, noise_sigma=0.0))
    assert world.render_remote(SMALL).mean() < 0.75 * bright
    world.set_lighting(old)
    assert world.render_remote(SMALL).mean() == pytest.approx(bright, rel=0.02)


def test_flat_onboard_light_removes_the_shadow():
    from agv.sim.config import OnboardEffects
    from agv.sim.lighting import Lighting

    shadow = Lighting(spots=((-300.0, -300.0, 250.0, 0.4),), noise_sigma=0.0)
    plain = OnboardEffects(vignette=0.0, glare=0.0, noise_sigma=0.0)
    flat = OnboardEffects(vignette=0.0, glare=0.0, noise_sigma=0.0, uneven_light=0.0)
    means = []
    for effects in (plain, flat):
        w = SimWorld(seed=1, config=SimConfig(lighting=shadow, onboard=effects))
        w.set_pose(-420.0, -300.0, 0.0)
        means.append(w.render_onboard()[150:].mean())
    assert means[0] < 0.8 * means[1]


def test_drop_area_far_ahead_shows_in_the_onboard_frame():
    # Far floor is sampled from coarser mip levels: they must follow the drawing too.
    from agv.sim.config import OnboardEffects

    w = SimWorld(seed=2, config=SimConfig(onboard=OnboardEffects(glare=0.0, noise_sigma=0.0)))
    w.set_pose(420.0, -260.0, math.pi / 2)
    cam = w.config.onboard_camera
    area = w.lay_drop_area(2, 5, kind="rotated_square")
    x, y = area.drop_point_mm
    # Facing +y, the robot's left is the cell's +x (the cell frame's z points down).
    u, v = np.round(cam.project(np.array([[y + 260.0, x - 420.0]]))[0]).astype(int)
    assert w._onboard.bands[0][0] > 0 and v < w._onboard.bands[-1][1]  # a coarse band
    dark = cv2.cvtColor(w.render_onboard(), cv2.COLOR_BGR2GRAY)[v, u]
    w.clear_drop_areas()
    light = cv2.cvtColor(w.render_onboard(), cv2.COLOR_BGR2GRAY)[v, u]
    assert dark < 70 < light


def test_path_offset_is_signed_by_the_robot_left(world):
    world.set_pose(-200.0, -400.0, 0.0)
    assert world.path_offset_mm() == pytest.approx(0.0, abs=1e-9)
    world.set_pose(-200.0, -380.0, 0.0)  # +y of the tape, i.e. the robot is right of it
    assert world.path_offset_mm() == pytest.approx(20.0)
    world.set_pose(-200.0, -380.0, math.pi)  # turned round: the tape is now on its right
    assert world.path_offset_mm() == pytest.approx(-20.0)


def test_the_watchdog_stops_the_wheels_inside_one_long_clock_sleep():
    """A loop hung for 1 s of simulated time (a blocked camera read): the watchdog, checked
    after every physics step, stops the wheels at its timeout, not when the sleep ends.
    Before: the sim clock ran its hooks only once the whole sleep was over (the robot drove
    the full second, 150 mm)."""
    from agv.hardware.sim import make_sim_robot
    from agv.runtime.watchdog import MotorWatchdog

    w = SimWorld(seed=2)
    robot = make_sim_robot(w, lambda _j: (0.0, 0.0, 0.0))
    watchdog = MotorWatchdog(robot.wheels, 0.15, robot.clock.now_s)
    robot.clock.after_step.append(watchdog.check)  # type: ignore[attr-defined]
    stopped_at: list[float] = []
    robot.clock.after_step.append(  # type: ignore[attr-defined]
        lambda t: stopped_at.append(t) if w.wheel_commands == (0.0, 0.0) else None
    )
    x0 = w.pose.x_mm
    watchdog.set(0.6, 0.6)
    robot.clock.sleep_until(1.0)
    assert watchdog.trips == 1
    assert stopped_at and stopped_at[0] <= 0.15 + w.config.physics_dt_s + 1e-9
    # 0.15 s at up to 150 mm/s plus the motor lag's run-out, far from a full second's 150 mm
    assert w.pose.x_mm - x0 < 30.0
    assert w.track_speeds_mm_s == pytest.approx((0.0, 0.0), abs=0.5)
