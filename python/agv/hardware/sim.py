"""The `sim` backend: the hardware interface over agv.sim.world.SimWorld.

The simulation's clock drives the loop: sleep_until() steps the world instead of sleeping, so a
run goes as fast as the computer allows (or follows the wall clock with SimConfig.realtime).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from agv.hardware.interface import CameraFrame, JointTrajectory, Robot
from agv.map.frames import robot_to_cell
from agv.sim.world import PlacedObject, SimWorld

ForwardKinematics = Callable[[Sequence[float]], tuple[float, float, float]]


class SimWheels:
    """Wheel commands straight into the world."""

    def __init__(self, world: SimWorld) -> None:
        self._world = world

    def set(self, left: float, right: float) -> None:
        """Command both tracks (clamped to [-1, 1])."""
        self._world.set_wheels(max(-1.0, min(1.0, left)), max(-1.0, min(1.0, right)))

    def stop(self) -> None:
        """Stop both tracks."""
        self._world.set_wheels(0.0, 0.0)


class SimCamera:
    """Renders the onboard view at the world's current time: always the newest frame."""

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self._sequence = 0

    def read(self) -> CameraFrame:
        """The frame at the current simulated time."""
        self._sequence += 1
        return CameraFrame(self._world.render_onboard(), self._world.time_s, self._sequence)

    def close(self) -> None:
        """Nothing to release."""


class SimClock:
    """Simulated time; sleeping steps the world. `after_step` hooks run after every physics
    step (the motor watchdog), also inside one long sleep, with the time of that step."""

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self.after_step: list[Callable[[float], object]] = []

    def now_s(self) -> float:
        """The world's time."""
        return self._world.time_s

    def sleep_until(self, t_s: float) -> None:
        """Advance the world to t_s (a no-op when already there)."""
        dt_s = t_s - self._world.time_s
        if dt_s <= 1e-12:
            return
        # one physics step at a time, the hooks outside the world's lock after each: the same
        # steps world.step(dt_s) would take, with the watchdog checked as often as on hardware
        n = self._world.physics_steps(dt_s)
        for _ in range(n):
            self._world.step(dt_s / n)
            for hook in self.after_step:
                hook(self._world.time_s)


class SimArm:
    """The arm in the sim: trajectories take their time; opening the gripper drops the object
    at the gripping point (forward kinematics of the joints, through the robot's true pose)."""

    def __init__(self, world: SimWorld, clock: SimClock, forward_mm: ForwardKinematics) -> None:
        self._world = world
        self._clock = clock
        self._forward_mm = forward_mm
        self._joints_rad: list[float] = [0.0, 0.0, 0.0]
        self.holding = False
        self.placed: list[PlacedObject] = []

    def follow(self, trajectory: JointTrajectory) -> None:
        """Move along the trajectory with the wheels stopped; simulated time passes."""
        self._world.set_wheels(0.0, 0.0)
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
            x_mm, y_mm = robot_to_cell(x_r, y_r, self._world.pose)
            self.placed.append(self._world.place_object(x_mm, y_mm))
        self.holding = False


def make_sim_robot(world: SimWorld, forward_mm: ForwardKinematics) -> Robot:
    """The four parts of the sim backend over one world."""
    clock = SimClock(world)
    return Robot(
        wheels=SimWheels(world),
        camera=SimCamera(world),
        arm=SimArm(world, clock, forward_mm),
        clock=clock,
        name="sim",
    )
