"""The mission as a VDA 5050 vehicle: the agent's node paths become the mission's legs (with a
U-turn first when a leg starts behind the robot), `pick` and `drop` the mission's arm motions
with the visual fix at the tape end, and a pause the mission's hold. Each node of a leg is
reported as the robot's body clears it (by the dead reckoning's travel along the leg), not all
at the leg's end, so a master control can free the blocks behind it while it drives on."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Generator
from typing import Any

from agv.edge_client import Delivery, EdgeError
from agv.hardware.interface import HardwareError
from agv.map import CellMap, Leg, RouteError, leg_along, wrap_angle
from agv.mission.job import JobResult, MissionRunner
from agv.mission.placement import PlacementError
from agv.mission.route_runner import follow_leg
from agv.mission.states import MissionState
from agv.mission.ticks import MissionAbortError
from agv.vda5050.agent import VehicleError

FAILURES = (MissionAbortError, EdgeError, PlacementError, HardwareError, RouteError)
CLEAR_MM = 140.0  # past a node by half a body length and a margin: its rear is clear of it


class MissionVehicle:
    """One MissionRunner driven by a VDA 5050 agent instead of by its own jobs."""

    def __init__(self, runner: MissionRunner, cell_map: CellMap) -> None:
        self.runner, self.cell_map = runner, cell_map
        self.journeys = 0
        self.result = self._new_result()
        self.last_leg: Leg | None = None
        self.results: list[JobResult] = []
        self._go = threading.Event()
        self._go.set()
        runner.set_hold(self._hold)

    @property
    def holding(self) -> bool:
        """The gripper holds the object."""
        return self.runner.holding

    def _new_result(self) -> JobResult:
        self.journeys += 1
        return JobResult(index=self.journeys, started_s=self.runner.robot.clock.now_s())

    def pose_mm(self) -> tuple[float, float, float]:
        """Where the robot believes it is (its dead reckoning, fixed at the tape ends)."""
        pose = self.runner.dr.pose
        return pose.x_mm, pose.y_mm, pose.heading_rad

    def speed_mm_s(self) -> float:
        """The dead reckoning's forward speed."""
        return self.runner.dr.speed_mm_s

    def drive(self, nodes: list[str], on_node: Callable[[str], bool]) -> None:
        """Drive the leg through the nodes, turning round first if it starts behind us."""
        try:
            leg = leg_along(self.cell_map, nodes)
            self._face(leg)
            ctx = self.runner.context(self.result.index)
            ctx.change(MissionState.FOLLOW, f"order: {' -> '.join(nodes)}")
            passed = _NodeReports(leg, nodes, on_node, self.runner.dr.travelled_mm)
            self.runner.drive(passed.around(follow_leg(ctx, leg), self.runner), self.result)
        except FAILURES as err:
            self.runner.wheels.stop()
            raise VehicleError(str(err)) from err
        self.last_leg = leg
        passed.report_all()

    def _face(self, leg: Leg) -> None:
        """A U-turn when the leg starts more than 90 degrees from where the robot faces."""
        start = leg.polyline_mm[1] - leg.polyline_mm[0]
        heading = math.atan2(float(start[1]), float(start[0]))
        if abs(wrap_angle(heading - self.runner.dr.pose.heading_rad)) > math.pi / 2:
            self.runner.context(self.result.index).change(
                MissionState.UTURN, f"turn round for {leg.end}"
            )
            self.runner.turn_onto(heading, self.result)

    def pick(self) -> None:
        """Take the object (nothing to do if the gripper holds one already)."""
        if self.runner.holding:
            return
        try:
            self.runner.pick_up(self.result)
        except FAILURES as err:
            raise VehicleError(str(err)) from err

    def drop(self, point_mm: tuple[float, float] | None) -> tuple[float, float]:
        """Place the object at the point, or where the edge server says for this terminal."""
        leg = self.last_leg
        if leg is None or leg.end not in self.cell_map.destinations.values():
            raise VehicleError("drop: the robot is not at a destination's terminal")
        destination = next(d for d, t in self.cell_map.destinations.items() if t == leg.end)
        try:
            delivery = self._delivery(destination, point_mm)
            ctx = self.runner.context(self.result.index)
            self.runner.accept_delivery(self.result, delivery)
            self.runner.place_and_back(ctx, self.result, delivery, leg)
        except FAILURES as err:
            raise VehicleError(str(err)) from err
        finally:
            self.results.append(self.result)
            self.result = self._new_result()
        return delivery.drop_point_x_mm, delivery.drop_point_y_mm

    def _delivery(self, destination: int, point_mm: tuple[float, float] | None) -> Delivery:
        if point_mm is not None:
            return Delivery(destination, point_mm[0], point_mm[1], 0.0, 1.0, "from the order")
        return self.runner.edge.delivery(destination=destination)

    def set_paused(self, paused: bool) -> None:
        """Hold every motion at its next safe point (the mission's hold), or go on."""
        (self._go.clear if paused else self._go.set)()

    def _hold(self) -> float:
        if self._go.is_set():
            return 0.0
        started = self.runner.robot.clock.now_s()
        self.runner.wheels.stop()
        self._go.wait()
        return self.runner.robot.clock.now_s() - started


class _NodeReports:
    """Calls on_node for each node of a leg once the robot has driven CLEAR_MM past it (the
    end node when the leg is done); after on_node says stop, no more."""

    def __init__(
        self, leg: Leg, nodes: list[str], on_node: Callable[[str], bool], travelled0_mm: float
    ) -> None:
        at = {step.junction: step.distance_mm for step in leg.steps}
        self.pending = [(n, at.get(n, math.inf)) for n in nodes[1:]]
        self.on_node, self.travelled0_mm = on_node, travelled0_mm
        self.stopped = False

    def around(
        self, behaviour: Generator[Any, Any, Any], runner: MissionRunner
    ) -> Generator[Any, Any, Any]:
        """The behaviour, reporting the nodes passed after every tick."""
        command = next(behaviour)
        while True:
            tick = yield command
            self._report(runner.dr.travelled_mm - self.travelled0_mm)
            try:
                command = behaviour.send(tick)
            except StopIteration as stop:
                return stop.value

    def _report(self, along_mm: float) -> None:
        while self.pending and not self.stopped and along_mm >= self.pending[0][1] + CLEAR_MM:
            self.stopped = not self.on_node(self.pending.pop(0)[0])

    def report_all(self) -> None:
        """The leg is done: every node not yet reported, in order."""
        while self.pending and not self.stopped:
            self.stopped = not self.on_node(self.pending.pop(0)[0])
