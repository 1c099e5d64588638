"""The fleet's simulated robots: one MissionRunner per robot of one SimWorld on a shared lockstep
clock, each a VDA 5050 AGV (MissionVehicle + Agent) whose agent thread drives it; a robot is idle
on the clock while its agent waits for an order, so waiting robots hold nobody's time back."""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from agv.config import AgvConfig
from agv.edge_client import EdgeClient
from agv.fleet.cell import StartPose
from agv.hardware.lockstep import Lockstep
from agv.hardware.sim import SimArm, SimClock, make_sim_robot
from agv.mission.job import MissionRunner
from agv.mission.placement import ArmPlanner
from agv.runtime.watchdog import MotorWatchdog
from agv.sim.world import SimWorld
from agv.vda5050.agent import Agent
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import Credentials
from agv.wiring.run import make_pipeline
from agv.wiring.vda5050_vehicle import MissionVehicle

PATH_SAMPLE_S = 0.2  # the picture's path: one true pose per this much simulated time


@dataclass
class Track:
    """What the simulator's truth says one robot drove: its path and distance."""

    path_mm: list[tuple[float, float]] = field(default_factory=list)
    distance_mm: float = 0.0
    _last: tuple[float, float] | None = None
    _sampled_s: float = -math.inf

    def add(self, t_s: float, x_mm: float, y_mm: float) -> None:
        """One physics step's true position."""
        if self._last is not None:
            self.distance_mm += math.hypot(x_mm - self._last[0], y_mm - self._last[1])
        self._last = (x_mm, y_mm)
        if t_s - self._sampled_s >= PATH_SAMPLE_S:
            self.path_mm.append((x_mm, y_mm))
            self._sampled_s = t_s


@contextmanager
def active(clock: SimClock) -> Iterator[None]:
    """The robot is active on the lockstep inside the block (it moves), idle again after."""
    clock.set_idle(False)
    try:
        yield
    finally:
        clock.set_idle(True)


class ClockedVehicle:
    """A MissionVehicle that is active on the lockstep only while it drives, picks or drops;
    every drop's order point and the object it placed are noted."""

    def __init__(self, vehicle: MissionVehicle, clock: SimClock, arm: SimArm) -> None:
        self.vehicle, self.clock, self.arm = vehicle, clock, arm
        self.drops: list[tuple[tuple[float, float] | None, tuple[float, float] | None]] = []
        clock.set_idle(True)

    @property
    def holding(self) -> bool:
        """The gripper holds the object."""
        return self.vehicle.holding

    def pose_mm(self) -> tuple[float, float, float]:
        """Where the robot believes it is."""
        return self.vehicle.pose_mm()

    def speed_mm_s(self) -> float:
        """Its forward speed."""
        return self.vehicle.speed_mm_s()

    def drive(self, nodes: list[str], on_node: Callable[[str], bool]) -> None:
        """Drive the nodes, active on the clock meanwhile."""
        with active(self.clock):
            self.vehicle.drive(nodes, on_node)

    def pick(self) -> None:
        """Take the object, active on the clock meanwhile."""
        with active(self.clock):
            self.vehicle.pick()

    def drop(self, point_mm: tuple[float, float] | None) -> tuple[float, float]:
        """Place the object, active on the clock meanwhile; the placed object is noted."""
        before = len(self.arm.placed)
        with active(self.clock):
            try:
                return self.vehicle.drop(point_mm)
            finally:
                placed = self.arm.placed[before:]
                self.drops.append((point_mm, placed[-1].placed_mm if placed else None))

    def set_paused(self, paused: bool) -> None:
        """Hold or go on."""
        self.vehicle.set_paused(paused)


@dataclass
class FleetRobot:
    """One robot of the fleet: its serial number, index in the world, agent and truth."""

    serial: str
    index: int
    start: StartPose
    runner: MissionRunner
    vehicle: ClockedVehicle
    agent: Agent
    track: Track


def fleet_config(config: AgvConfig) -> AgvConfig:
    """The robot configuration for a fleet run: a journey may wait for others as long as it
    takes (the master control, not the robot, gives up on a job)."""
    run = dataclasses.replace(config.run, job_timeout_s=1e9)
    return dataclasses.replace(config, run=run)


def make_robot(
    world: SimWorld,
    lockstep: Lockstep,
    config: AgvConfig,
    edge_url: str,
    serial: str,
    index: int,
    start: StartPose,
) -> FleetRobot:
    """Robot `index` of the world as a VDA 5050 AGV (not yet connected)."""
    planner = ArmPlanner(config.arm, config.placement)
    robot = make_sim_robot(world, planner.forward_mm, index, lockstep)
    watchdog = MotorWatchdog(robot.wheels, config.watchdog.timeout_s, robot.clock.now_s)
    runner = MissionRunner(
        robot, watchdog, config, world.cell_map, EdgeClient(edge_url, config.edge),
        make_pipeline(config.line), planner, lambda _t: robot.camera.read(),
        config.edge.sim_latency_s,
    )  # fmt: skip
    runner.reset_pose(start.x_mm, start.y_mm, start.heading_rad)
    clock, arm = robot.clock, robot.arm
    assert isinstance(clock, SimClock) and isinstance(arm, SimArm)
    track = Track()
    handle = world.robot(index)

    def after_step(t_s: float) -> None:
        watchdog.check(t_s)
        pose = handle.pose
        track.add(t_s, pose.x_mm, pose.y_mm)

    clock.after_step.append(after_step)
    vehicle = ClockedVehicle(MissionVehicle(runner, world.cell_map), clock, arm)
    spec = VehicleSpec(speed_max_m_s=config.control.cruise_speed_mm_s / 1000.0)
    agent = Agent(vehicle, world.cell_map, serial, start.node, spec)
    return FleetRobot(serial, index, start, runner, vehicle, agent, track)


def connect_all(robots: list[FleetRobot], url: str, passwords: dict[str, str]) -> None:
    """Connect every robot's agent to the broker (each starts its own threads)."""
    for robot in robots:
        robot.agent.connect(url, Credentials(robot.serial, passwords.get(robot.serial, "")))


def disconnect_all(robots: list[FleetRobot]) -> None:
    """Every agent says OFFLINE and stops, in parallel (each waits for its drive to end)."""
    threads = [threading.Thread(target=r.agent.disconnect) for r in robots]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=10)
