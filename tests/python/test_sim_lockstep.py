"""Several robot threads over one SimWorld share one simulated time (Lockstep): the world steps
only when every active robot sleeps, so the threads give the single-threaded run exactly."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import pytest

from agv.hardware.interface import Robot
from agv.hardware.lockstep import EPS_S, Lockstep, advance
from agv.hardware.sim import SimClock, make_sim_robot
from agv.runtime.rate_loop import FixedRateLoop
from agv.sim.config import DriveConfig, SimConfig
from agv.sim.world import SimWorld

NOISY = SimConfig(
    drive=DriveConfig(speed_noise=0.05, yaw_noise_rad_s=0.05, slip=0.02),
    floor_px_per_mm=0.5,  # coarse floors: these tests look at poses, not pictures
    remote_px_per_mm=0.5,
)
START = [(-420.0, -400.0, 0.0), (0.0, -800.0, 0.0), (0.0, -1200.0, 0.5), (0.0, -1600.0, 1.0)]
PERIODS_S = [1 / 30, 1 / 20, 1 / 25, 1 / 30]
SIM_S = 1.5


def no_arm(_joints: object) -> tuple[float, float, float]:
    """The gripping point never matters here."""
    return (0.0, 0.0, 0.0)


def command(index: int, tick: int) -> tuple[float, float]:
    """Robot index's fixed wheel command at its tick number: a seeded-looking wiggle."""
    phase = 0.7 * index + 0.21 * tick
    return 0.5 + 0.3 * math.sin(phase), 0.5 + 0.3 * math.cos(1.3 * phase)


def fleet_world(count: int) -> SimWorld:
    """A noisy world with `count` robots at their start poses."""
    world = SimWorld(seed=21, config=NOISY)
    for x, y, h in START[1:count]:
        world.add_robot(x, y, h)
    return world


def run_threads(world: SimWorld, count: int) -> dict[int, list[float]]:
    """Each robot in its own thread: a FixedRateLoop over its clock sets its command every tick.
    Returns each robot's hook calls (the physics step times)."""
    lockstep = Lockstep(world)
    robots = [make_sim_robot(world, no_arm, i, lockstep) for i in range(count)]
    hooks: dict[int, list[float]] = {i: [] for i in range(count)}
    for i, robot in enumerate(robots):
        robot.clock.after_step.append(hooks[i].append)  # type: ignore[attr-defined]
    errors: list[BaseException] = []

    def drive(i: int, robot: Robot) -> None:
        ticks = 0

        def tick(t_s: float) -> bool:
            nonlocal ticks
            robot.wheels.set(*command(i, ticks))
            ticks += 1
            return t_s < SIM_S

        try:
            FixedRateLoop(robot.clock, PERIODS_S[i]).run(tick)
        except BaseException as error:  # pragma: no cover - reported below
            errors.append(error)
        finally:
            robot.clock.leave()  # type: ignore[attr-defined]

    threads = [threading.Thread(target=drive, args=(i, r)) for i, r in enumerate(robots)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not errors and not any(t.is_alive() for t in threads)
    return hooks


def run_single_thread(world: SimWorld, count: int) -> None:
    """The same run in one thread: every robot whose tick is due sets its command, then the
    world steps to the earliest next tick (the tick times accumulate as FixedRateLoop's do)."""
    next_s = [world.time_s] * count
    ticks = [0] * count
    running = set(range(count))
    while running:
        for i in sorted(running):
            if next_s[i] <= world.time_s + EPS_S:
                world.robot(i).set_wheels(*command(i, ticks[i]))
                ticks[i] += 1
                next_s[i] += PERIODS_S[i]
                if world.time_s >= SIM_S:
                    running.discard(i)
        if running:
            advance(world, min(next_s[i] for i in running), lambda _t: None)


@pytest.mark.parametrize("count", [2, 3, 4])
def test_threads_in_lockstep_give_the_single_threaded_poses_exactly(count: int) -> None:
    threaded, single = fleet_world(count), fleet_world(count)
    run_threads(threaded, count)
    run_single_thread(single, count)
    assert threaded.time_s == pytest.approx(single.time_s)
    assert threaded.poses == single.poses
    moved = [math.dist((p.x_mm, p.y_mm), START[i][:2]) for i, p in enumerate(threaded.poses)]
    assert min(moved) > 150.0


def test_every_robots_hooks_run_after_every_physics_step() -> None:
    world = fleet_world(2)
    hooks = run_threads(world, 2)
    assert hooks[0] == hooks[1]
    assert len(hooks[0]) >= SIM_S / world.config.physics_dt_s
    assert all(b > a for a, b in zip(hooks[0], hooks[0][1:], strict=False))
    gaps = [b - a for a, b in zip(hooks[0], hooks[0][1:], strict=False)]
    assert max(gaps) <= world.config.physics_dt_s + 1e-9


def test_one_robot_in_a_lockstep_is_the_plain_sim_clock() -> None:
    plain, locked = SimWorld(seed=3, config=NOISY), SimWorld(seed=3, config=NOISY)
    clocks = [SimClock(plain), SimClock(locked, Lockstep(locked))]
    for world, clock in zip((plain, locked), clocks, strict=True):
        for k in range(40):
            world.set_wheels(*command(0, k))
            clock.sleep_until(clock.now_s() + 1 / 30)
    assert plain.pose == locked.pose and plain.time_s == locked.time_s


def in_thread(target: Callable[[], None]) -> threading.Thread:
    """Start a daemon thread."""
    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    return thread


def test_an_active_robot_that_has_not_slept_holds_time_back() -> None:
    world = fleet_world(2)
    lockstep = Lockstep(world)
    clocks = [SimClock(world, lockstep, i) for i in range(2)]
    sleeper = in_thread(lambda: clocks[0].sleep_until(0.5))
    sleeper.join(timeout=0.3)
    assert sleeper.is_alive() and world.time_s == 0.0  # robot 1 is still "working"
    clocks[1].sleep_until(0.2)  # robot 1 asks for less: the world steps to 0.2 only
    assert world.time_s == pytest.approx(0.2)
    clocks[1].set_idle(True)  # now robot 0 alone decides
    sleeper.join(timeout=10)
    assert not sleeper.is_alive() and world.time_s == pytest.approx(0.5)


def test_an_idle_robot_holds_nobody_back_and_wakes_with_the_time() -> None:
    world = fleet_world(2)
    lockstep = Lockstep(world)
    clocks = [SimClock(world, lockstep, i) for i in range(2)]
    clocks[1].set_idle(True)
    assert lockstep.is_idle(1) and not lockstep.is_idle(0)
    woke_at: list[float] = []

    def wait_idle() -> None:
        clocks[1].sleep_until(0.3)
        woke_at.append(world.time_s)

    idle = in_thread(wait_idle)
    for k in range(1, 16):  # robot 0 alone drives time, at its own 30 Hz
        clocks[0].sleep_until(k / 30)
    idle.join(timeout=10)
    assert world.time_s == pytest.approx(0.5)
    # an idle robot is not in step: it wakes once the time has passed, maybe later than that
    assert woke_at and 0.3 - EPS_S <= woke_at[0] <= 0.5 + EPS_S
    with clocks[0].idle():
        assert lockstep.is_idle(0)
    assert not lockstep.is_idle(0)


def test_with_every_robot_idle_time_jumps_or_follows_the_wall_clock() -> None:
    world = fleet_world(1)
    jump = Lockstep(world, when_all_idle="jump")
    clock = SimClock(world, jump, 0)
    clock.set_idle(True)
    started = time.perf_counter()
    clock.sleep_until(5.0)
    assert world.time_s == pytest.approx(5.0) and time.perf_counter() - started < 2.0

    other = fleet_world(1)
    wall = Lockstep(other, when_all_idle="wall")
    clock = SimClock(other, wall, 0)
    clock.set_idle(True)
    started = time.perf_counter()
    clock.sleep_until(0.25)
    assert other.time_s == pytest.approx(0.25) and time.perf_counter() - started >= 0.24


def test_lockstep_mistakes_are_refused_by_value() -> None:
    world = fleet_world(2)
    with pytest.raises(ValueError, match=r"when_all_idle='later': one of wall, jump"):
        Lockstep(world, when_all_idle="later")
    lockstep = Lockstep(world)
    SimClock(world, lockstep, 0)
    with pytest.raises(ValueError, match=r"robot 0 has joined the lockstep already"):
        SimClock(world, lockstep, 0)
    with pytest.raises(ValueError, match=r"robot 1 has not joined the lockstep"):
        lockstep.sleep_until(1, 1.0)
    with pytest.raises(IndexError, match=r"robot index 2"):
        make_sim_robot(world, no_arm, 2, lockstep)


def test_each_sim_robot_drives_sees_and_places_as_itself() -> None:
    world = fleet_world(2)
    robot = make_sim_robot(world, lambda _j: (150.0, 0.0, 0.0), 1)
    robot.wheels.set(0.6, 0.6)
    robot.clock.sleep_until(1.0)
    assert world.pose.x_mm == START[0][0] and world.robot(1).pose.x_mm > 100.0
    frame = robot.camera.read()
    assert frame.image_bgr.shape == (300, 300, 3) and frame.timestamp_s == pytest.approx(1.0)
    robot.arm.set_gripper(True)
    robot.arm.set_gripper(False)
    placed = world.objects[-1].target_mm
    pose = world.robot(1).pose
    ahead = (
        pose.x_mm + 150.0 * math.cos(pose.heading_rad),
        pose.y_mm + 150.0 * math.sin(pose.heading_rad),
    )
    assert math.dist(placed, ahead) < 1e-6
