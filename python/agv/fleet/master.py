"""The master control: hands out jobs (asking the edge server for the drop point and reserving
the destination it gives until the object is delivered), plans each robot's journeys on the map,
releases them block by block through traffic control, and follows every robot's `state` and
`connection` over VDA 5050.

A robot at the source with no object gets the next job, but only toward a destination whose
spur is free, so a robot can always leave the source and the others can come back to it. A
robot in a spur with nothing to do drives back to the source when it is free."""

from __future__ import annotations

import copy
import logging
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol

from agv.edge_client import Delivery, EdgeError
from agv.fleet.orders import Journey, order_message
from agv.fleet.traffic import Traffic
from agv.map import CellMap, Leg, leg_along, plan_path
from agv.vda5050.link import Link
from agv.vda5050.messages import Headers
from agv.vda5050.topics import all_robots, topic

LOG = logging.getLogger("agv.fleet")


class DeliverySource(Protocol):
    """The edge server (EdgeClient), or a test's stand-in."""

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        """The next delivery; EdgeError when there is none among the allowed destinations."""


class JobStatus(StrEnum):
    """Where a job is."""

    QUEUED = "queued"
    ASSIGNED = "assigned"
    DELIVERED = "delivered"
    FAILED = "failed"


@dataclass
class FleetJob:
    """One delivery, and who did it when."""

    index: int
    status: JobStatus = JobStatus.QUEUED
    robot: str = ""
    destination: int | None = None
    drop_point_mm: tuple[float, float] | None = None
    assigned_s: float = 0.0
    delivered_s: float = 0.0
    reason: str = ""
    attempts: int = 0


@dataclass
class RobotView:
    """What the master knows of one robot, from its messages."""

    serial: str
    online: bool = False
    last_node: str = ""
    driving: bool = False
    holding: bool = False
    job: FleetJob | None = None
    journey: Journey | None = None
    action_status: dict[str, str] = field(default_factory=dict)
    waits: int = 0  # times a release was held back by another robot
    seen_stopped: bool = True
    states: int = 0
    connection: str = ""  # the last connectionState (ONLINE, OFFLINE, CONNECTIONBROKEN)
    last_state: dict[str, Any] | None = None  # the newest state message, as it arrived


class Master:
    """Jobs, reservations and orders for every robot of one cell."""

    def __init__(
        self,
        link: Link,
        cell_map: CellMap,
        starts: dict[str, str],
        edge: DeliverySource,
        jobs: int,
        clock: Any = time.monotonic,
    ) -> None:
        self.link, self.cell_map, self.edge, self.clock = link, cell_map, edge, clock
        safe = [n for n in cell_map.nodes if len(cell_map.edges_at(n)) == 1]
        self.traffic = Traffic(safe)
        self.robots = {s: RobotView(s, last_node=n) for s, n in starts.items()}
        for serial, node in starts.items():
            self.traffic.place(serial, node)
        self.jobs = [FleetJob(i + 1) for i in range(jobs)]
        self.headers = {s: Headers(s) for s in starts}
        self.reserved: dict[int, str] = {}  # destination -> robot delivering there
        self.deadlocks = 0
        self.started_s = clock()
        self._lock = threading.RLock()
        self._changed = threading.Event()
        self._journeys = 0
        self._ways: dict[tuple[str, str], Leg] = {}
        self._asks: list[tuple[RobotView, FleetJob, list[int]]] = []  # for the edge server

    # -- messages ----------------------------------------------------------------------------

    def start(self) -> None:
        """Listen to every robot's state and connection."""
        self.link.listen(all_robots("state"), "state", lambda _t, m: self.on_state(m))
        self.link.listen(
            all_robots("connection"), "connection", lambda _t, m: self.on_connection(m)
        )

    def on_connection(self, message: dict[str, Any]) -> None:
        """ONLINE, OFFLINE or CONNECTIONBROKEN: a broken robot's job goes back to the queue;
        its blocks stay reserved until it is seen standing again."""
        with self._lock:
            view = self.robots.get(message["serialNumber"])
            if view is None:
                return
            view.online = message["connectionState"] == "ONLINE"
            view.connection = message["connectionState"]
            if message["connectionState"] == "CONNECTIONBROKEN":
                view.seen_stopped = False
                self._requeue(view, "connection broken")
        self._changed.set()

    def on_state(self, message: dict[str, Any]) -> None:
        """Follow a robot's progress: passed nodes free blocks, a finished drop ends a job."""
        with self._lock:
            view = self.robots.get(message["serialNumber"])
            if view is None:
                return
            view.states += 1
            view.last_state = message
            view.online = True
            view.driving = message["driving"]
            view.holding = bool(message["loads"])
            for a in message["actionStates"]:
                view.action_status[a["actionId"]] = a["actionStatus"]
            if not view.seen_stopped and not view.driving:
                view.seen_stopped = True
                self.traffic.place(view.serial, message["lastNodeId"])  # re-anchored
                view.journey = None
            node = message["lastNodeId"]
            if node != view.last_node or view.journey is not None:
                self._progress(view, node)
            self._check_job(view)
        self._changed.set()

    def _progress(self, view: RobotView, node: str) -> None:
        view.last_node = node
        state = self.traffic.robots[view.serial]
        if node in state.path[: state.released_to + 1] and node != state.at:
            self.traffic.passed(view.serial, node)

    def _check_job(self, view: RobotView) -> None:
        job, journey = view.job, view.journey
        if job is None or journey is None or "drop" not in journey.action_ids:
            return
        status = view.action_status.get(journey.action_ids["drop"])
        if status == "FINISHED":
            job.status, job.delivered_s = JobStatus.DELIVERED, self.clock()
            self.reserved.pop(job.destination or 0, None)
            view.job = None
            LOG.info(
                "job %d delivered by %s at destination %s", job.index, view.serial, job.destination
            )
        elif status == "FAILED":
            self._requeue(view, "drop failed")

    def _requeue(self, view: RobotView, why: str) -> None:
        job = view.job
        if job is None:
            return
        self.reserved.pop(job.destination or 0, None)
        job.attempts += 1
        job.status, job.robot, job.reason = (
            (JobStatus.QUEUED, "", why) if job.attempts < 3 else (JobStatus.FAILED, job.robot, why)
        )
        view.job = None
        LOG.warning("job %d taken from %s: %s", job.index, view.serial, why)

    # -- reading -----------------------------------------------------------------------------

    def snapshot(self) -> dict[str, Any]:
        """Robots, jobs, reservations and deadlocks as plain data (copies), read under the lock;
        times are the clock's seconds since the master was made."""
        with self._lock:
            return {
                "clock_s": self.clock() - self.started_s,
                "robots": [self._robot_snapshot(v) for v in self.robots.values()],
                "jobs": [self._job_snapshot(j) for j in self.jobs],
                "reserved": dict(self.reserved),
                "deadlocks": self.deadlocks,
                "done": self.done(),
            }

    def _robot_snapshot(self, view: RobotView) -> dict[str, Any]:
        journey, traffic = view.journey, self.traffic.robots.get(view.serial)
        return {
            "serial": view.serial,
            "online": view.online,
            "connection": view.connection,
            "last_node": view.last_node,
            "driving": view.driving,
            "holding": view.holding,
            "waits": view.waits,
            "states": view.states,
            "job": view.job.index if view.job else None,
            "journey": None
            if journey is None
            else {
                "order_id": journey.order_id,
                "path": list(journey.path),
                "released_to": journey.released_to,
                "update_id": journey.update_id,
            },
            "held": list(traffic.held) if traffic else [],
            "waiting_for": sorted(self.traffic.blocked_by(view.serial)) if traffic else [],
            "last_state": copy.deepcopy(view.last_state),
        }

    def _job_snapshot(self, job: FleetJob) -> dict[str, Any]:
        queued, delivered = job.status is JobStatus.QUEUED, job.status is JobStatus.DELIVERED
        return {
            "index": job.index,
            "status": job.status.value,
            "robot": job.robot,
            "destination": job.destination,
            "drop_point_mm": list(job.drop_point_mm) if job.drop_point_mm else None,
            "assigned_s": None if queued else job.assigned_s - self.started_s,
            "delivered_s": job.delivered_s - self.started_s if delivered else None,
            "reason": job.reason,
            "attempts": job.attempts,
        }

    # -- decisions ---------------------------------------------------------------------------

    def done(self) -> bool:
        """Every job delivered or failed for good."""
        return all(j.status in (JobStatus.DELIVERED, JobStatus.FAILED) for j in self.jobs)

    def tick(self) -> None:
        """Assign, plan and release what can be, for every robot."""
        with self._lock:
            for view in self.robots.values():
                if view.online and view.seen_stopped:
                    self._advance(view)
            if self.traffic.deadlocked():
                self.deadlocks += 1
            asks, self._asks = self._asks, []
        for view, job, exclude in asks:  # the edge server answers outside the lock: the
            self._ask_edge(view, job, exclude)  # robots' states are followed meanwhile

    def _advance(self, view: RobotView) -> None:
        journey = view.journey
        if journey is not None and view.last_node != journey.path[-1]:
            self._release(view)
            return
        if journey is not None and self._actions_pending(view, journey):
            return
        view.journey = None
        if view.driving or view.job is not None:
            return
        source = self.cell_map.source
        if view.last_node == source:
            self._assign(view)  # also a job given back while the robot still holds the object
        elif self.traffic.holder.get(source) is None:
            self._journey(view, plan_path(self.cell_map, view.last_node, source), None, False)
        elif view.last_node in self.cell_map.destinations.values():
            parking = self._free_parking(view.last_node)
            if parking is not None:  # make room at the destination while the source is taken
                self._journey(view, plan_path(self.cell_map, view.last_node, parking), None, False)

    def _free_parking(self, node: str) -> str | None:
        """The nearest dead end from the node that is neither the source nor a destination,
        held by nobody (on a one-way loop the nearest is also the one whose way crosses the
        fewest other robots' ways out of the source)."""
        taken = {self.cell_map.source, *self.cell_map.destinations.values()}
        free = [n for n in self.traffic.safe_stops - taken if self.traffic.holder.get(n) is None]
        return min(free, key=lambda n: (self._way_mm(node, n), n)) if free else None

    def _way_mm(self, start: str, goal: str) -> float:
        """The length of the planned way between two nodes (cached)."""
        key = (start, goal)
        if key not in self._ways:
            self._ways[key] = leg_along(self.cell_map, plan_path(self.cell_map, start, goal))
        return self._ways[key].length_mm

    def _actions_pending(self, view: RobotView, journey: Journey) -> bool:
        return any(
            view.action_status.get(a) not in ("FINISHED", "FAILED")
            for a in journey.action_ids.values()
        )

    def _assign(self, view: RobotView) -> None:
        job = next((j for j in self.jobs if j.status is JobStatus.QUEUED), None)
        if job is None:
            return
        occupied = {
            d
            for d, t in self.cell_map.destinations.items()
            if self.traffic.holder.get(t) is not None
        }
        exclude = sorted(set(self.reserved) | occupied)
        if len(exclude) >= len(self.cell_map.destinations):
            return
        self._asks.append((view, job, exclude))

    def _ask_edge(self, view: RobotView, job: FleetJob, exclude: list[int]) -> None:
        """Ask the edge server for the job's drop point; give the job to the robot if it still
        stands at the source with nothing to do and the destination is still free."""
        try:
            delivery = self.edge.delivery(exclude=exclude)
        except EdgeError as err:
            with self._lock:
                job.reason = str(err)
            return  # no drop area in a free destination now: ask again next tick
        with self._lock:
            terminal = self.cell_map.destinations.get(delivery.destination)
            still = job.status is JobStatus.QUEUED and view.job is None and not view.driving
            still = still and view.online and view.last_node == self.cell_map.source
            free = delivery.destination not in self.reserved and terminal is not None
            if still and free and self.traffic.holder.get(terminal or "") is None:
                self._give(view, job, delivery)

    def _give(self, view: RobotView, job: FleetJob, delivery: Delivery) -> None:
        job.status, job.robot, job.destination = (
            JobStatus.ASSIGNED,
            view.serial,
            delivery.destination,
        )
        job.drop_point_mm = (delivery.drop_point_x_mm, delivery.drop_point_y_mm)
        job.assigned_s = self.clock()
        self.reserved[delivery.destination] = view.serial
        view.job = job
        terminal = self.cell_map.destinations[delivery.destination]
        path = plan_path(self.cell_map, view.last_node, terminal)
        self._journey(view, path, job.drop_point_mm, not view.holding)
        LOG.info("job %d -> %s, destination %d", job.index, view.serial, delivery.destination)

    def _journey(
        self, view: RobotView, path: list[str], drop: tuple[float, float] | None, pick: bool
    ) -> None:
        self._journeys += 1
        view.journey = Journey(f"{view.serial}-{self._journeys}", path, pick, drop)
        self.traffic.want(view.serial, path)
        self._release(view)

    def _release(self, view: RobotView) -> None:
        journey = view.journey
        assert journey is not None
        if journey.update_id >= 0 and journey.released_to >= len(journey.path) - 1:
            return
        stretch = self.traffic.release(view.serial)
        if stretch is None:
            if self.traffic.blocked_by(view.serial):
                view.waits += 1
            if journey.update_id < 0:
                self._send(view, journey, 0)  # the whole way as horizon: it stands and waits
            return
        start = journey.path.index(stretch[0], journey.released_to)
        journey.released_to = start + len(stretch) - 1
        self._send(view, journey, start)

    def _send(self, view: RobotView, journey: Journey, start: int) -> None:
        message = order_message(self.headers[view.serial], self.cell_map, journey, start)
        self.link.send(topic(view.serial, "order"), "order", message)

    def run(self, timeout_s: float, period_s: float = 0.05) -> bool:
        """Tick until every job is done or the timeout; True when done."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.tick()
            if self.done():
                return True
            self._changed.wait(period_s)
            self._changed.clear()
        return self.done()
