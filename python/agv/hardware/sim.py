"""The `sim` backend: the hardware interface over agv.sim.world.SimWorld.

The simulation's clock drives the loop: sleep_until() steps the world instead of sleeping, so a
run goes as fast as the computer allows (or follows the wall clock with SimConfig.realtime).
Several robots of one world, each in its own thread, share one time through a Lockstep
(agv.hardware.lockstep): make_sim_robot(world, forward_mm, index=i, lockstep=ls).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from agv.hardware.interface import CameraFrame, JointTrajectory, Robot
from agv.hardware.lockstep import Lockstep, advance
from agv.map.frames import robot_to_cell
from agv.sim.world import PlacedObject, SimWorld
from agv.sim.world_robot import WorldRobot

ForwardKinematics = Callable[[Sequence[float]], tuple[float, float, float]]


def _robot_in(world: SimWorld, index: int) -> SimWorld | WorldRobot:
    """Robot index's pose, wheels, camera and arm: for robot 0 the world's own methods (which
    tests may wrap), for the others the world's handle."""
    return world if index == 0 else world.robot(index)


class SimWheels:
    """Wheel commands straight into the world."""

    def __init__(self, world: SimWorld, index: int = 0) -> None:
        self._robot = _robot_in(world, index)

    def set(self, left: float, right: float) -> None:
        """Command both tracks (clamped to [-1, 1])."""
        self._robot.set_wheels(max(-1.0, min(1.0, left)), max(-1.0, min(1.0, right)))

    def stop(self) -> None:
        """Stop both tracks."""
        self._robot.set_wheels(0.0, 0.0)


class SimCamera:
    """Renders the onboard view at the world's current time: always the newest frame."""

    def __init__(self, world: SimWorld, index: int = 0) -> None:
        self._world = world
        self._robot = _robot_in(world, index)
        self._sequence = 0

    def read(self) -> CameraFrame:
        """The frame at the current simulated time."""
        self._sequence += 1
        return CameraFrame(self._robot.render_onboard(), self._world.time_s, self._sequence)

    def close(self) -> None:
        """Nothing to release."""


class SimClock:
    """Simulated time; sleeping steps the world. `after_step` hooks run after every physics
    step (the motor watchdog), also inside one long sleep, with the time of that step.

    With a lockstep the clock is robot `index`'s share of the world's one time: sleeping waits
    for the other active robots, and set_idle() marks the robot as waiting for work."""

    def __init__(self, world: SimWorld, lockstep: Lockstep | None = None, index: int = 0) -> None:
        self._world = world
        self._lockstep = lockstep
        self.index = index
        self.after_step: list[Callable[[float], object]] = []
        if lockstep is not None:
            lockstep.join(index, self._run_hooks)

    def now_s(self) -> float:
        """The world's time."""
        return self._world.time_s

    def sleep_until(self, t_s: float) -> None:
        """Advance the world to t_s (a no-op when already there)."""
        if self._lockstep is not None:
            self._lockstep.sleep_until(self.index, t_s)
        else:
            # one physics step at a time, the hooks outside the world's lock after each: the
            # same steps world.step(dt_s) would take, the watchdog checked as on hardware
            advance(self._world, t_s, self._run_hooks)

    def set_idle(self, idle: bool) -> None:
        """Mark the robot idle (waiting for work: time does not wait for it) or active; without
        a lockstep there is nobody to wait for, and nothing changes."""
        if self._lockstep is not None:
            self._lockstep.set_idle(self.index, idle)

    def leave(self) -> None:
        """The robot's loop has ended: time waits for it no more (nothing without a lockstep)."""
        if self._lockstep is not None:
            self._lockstep.leave(self.index)

    @contextmanager
    def idle(self) -> Iterator[None]:
        """The robot is idle inside the block (it waits for work), active again after."""
        self.set_idle(True)
        try:
            yield
        finally:
            self.set_idle(False)

    def _run_hooks(self, t_s: float) -> None:
        for hook in self.after_step:
            hook(t_s)


class SimArm:
    """The arm in the sim: trajectories take their time; opening the gripper drops the object
    at the gripping point (forward kinematics of the joints, through the robot's true pose)."""

    def __init__(
        self, world: SimWorld, clock: SimClock, forward_mm: ForwardKinematics, index: int = 0
    ) -> None:
        self._world = world
        self._robot = _robot_in(world, index)
        self._clock = clock
        self._forward_mm = forward_mm
        self._joints_rad: list[float] = [0.0, 0.0, 0.0]
        self.holding = False
        self.placed: list[PlacedObject] = []

    def follow(self, trajectory: JointTrajectory) -> None:
        """Move along the trajectory with the wheels stopped; simulated time passes."""
        self._robot.set_wheels(0.0, 0.0)
        self._clock.sleep_until(self._clock.now_s() + trajectory.duration_s)
        self._joints_rad = [float(v) for v in trajectory.final_rad[:3]]

    def joint_positions_rad(self) -> Sequence[float]:
        """The joints now."""
        return list(self._joints_rad)

    def set_gripper(self, closed: bool) -> None:
        """Close: hold the object. Open while holding: the object lands at the gripping point."""
        if closed:
            self.holding = True
            return
        if self.holding:
            x_r, y_r, _ = self._forward_mm(self._joints_rad)
            x_mm, y_mm = robot_to_cell(x_r, y_r, self._robot.pose)
            self.placed.append(self._robot.place_object(x_mm, y_mm))
        self.holding = False


def make_sim_robot(
    world: SimWorld,
    forward_mm: ForwardKinematics,
    index: int = 0,
    lockstep: Lockstep | None = None,
) -> Robot:
    """The four parts of the sim backend for robot `index` of the world; give every robot
    that runs in its own thread the same lockstep (without one, sleeping steps the world)."""
    world.robot(index)  # IndexError naming the index when the world has no such robot
    clock = SimClock(world, lockstep, index)
    return Robot(
        wheels=SimWheels(world, index),
        camera=SimCamera(world, index),
        arm=SimArm(world, clock, forward_mm, index),
        clock=clock,
        name="sim",
    )
