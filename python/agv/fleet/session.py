"""A fleet run in the simulated cell: one SimWorld with N robots on a lockstep clock, the camera
server and the edge server over it, the broker (started here or named), one VDA 5050 agent per
robot, and the master control with the edge server as its delivery source; the simulated
person lays the drop areas and clears each delivered object."""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import requests

from agv.config import AgvConfig
from agv.edge_client import EdgeClient
from agv.fleet.cell import JudgedEdge, Person, start_poses
from agv.fleet.master import FleetJob, JobStatus, Master
from agv.fleet.robots import FleetRobot, connect_all, disconnect_all, fleet_config, make_robot
from agv.hardware.lockstep import Lockstep
from agv.map import CellMap
from agv.sim.world import SimWorld
from agv.vda5050.broker import Broker
from agv.vda5050.link import BrokerUrl, Credentials, Link
from agv.wiring.layout import layout_environment, map_layout
from agv.wiring.system import start_camera_server, start_edge_server, wait_healthy

TICK_S = 0.01  # the master's decisions: every this many wall seconds, or sooner on a message


@dataclass(frozen=True)
class FleetOptions:
    """What to run: robots, jobs, map, seed, where to write, which broker."""

    robots: int = 3
    jobs: int = 9
    cell_map: CellMap | None = None
    seed: int = 0
    out_dir: Path = Path("fleet-report")
    broker_url: str = ""  # empty: start our own Mosquitto
    credentials_file: str | None = None
    timeout_s: float = 0.0  # wall seconds; 0: 120 + 60 per job


def serials(robots: int) -> list[str]:
    """The robots' serial numbers: agv-1, agv-2, ..."""
    return [f"agv-{i + 1}" for i in range(robots)]


class CountingLink:
    """The master's link, counting the messages it carries and those that failed their schema."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.received = 0
        self.sent = 0
        self.invalid: list[tuple[str, str, list[str]]] = []
        link.on_invalid = lambda where, kind, found: self.invalid.append((where, kind, found))

    def listen(self, topic_name: str, kind: str, handler: Callable[[str, Any], None]) -> None:
        """Listen, counting every valid message delivered."""

        def counted(t: str, message: Any) -> None:
            self.received += 1
            handler(t, message)

        self.link.listen(topic_name, kind, counted)

    def send(
        self, topic_name: str, kind: str, message: dict[str, Any], retain: bool = False
    ) -> None:
        """Send, counting."""
        self.sent += 1
        self.link.send(topic_name, kind, message, retain)


@dataclass
class FleetRun:
    """Everything a fleet run is made of, while it runs and after."""

    options: FleetOptions
    world: SimWorld
    robots: list[FleetRobot]
    master: Master
    link: CountingLink
    edge: JudgedEdge
    person: Person
    broker_url: str
    camera_url: str = ""
    edge_url: str = ""
    wall_s: float = 0.0
    sim_s: float = 0.0
    _stops: list[Callable[[], Any]] = field(default_factory=list)

    def close(self) -> None:
        """Stop everything started, newest first."""
        while self._stops:
            with contextlib.suppress(Exception):
                self._stops.pop()()


@contextlib.contextmanager
def fleet_run(
    options: FleetOptions, config: AgvConfig, progress: Callable[[str], None]
) -> Iterator[FleetRun]:
    """Start the cell, the servers, the broker, the robots and the master; stop them after."""
    cell_map = options.cell_map
    assert cell_map is not None
    starts = start_poses(cell_map, options.robots)
    config = fleet_config(config)
    stops: list[Callable[[], Any]] = []
    try:
        world = SimWorld(cell_map, seed=options.seed, config=config.sim)
        x0, y0, h0 = starts[0].x_mm, starts[0].y_mm, starts[0].heading_rad
        world.set_pose(x0, y0, h0)
        for s in starts[1:]:
            world.add_robot(s.x_mm, s.y_mm, s.heading_rad)
        person = Person(world, options.seed)
        person.lay_everywhere()
        camera_url, stop_camera = start_camera_server(world)
        stops.append(stop_camera)
        wait_healthy(f"{camera_url}/healthz", 10.0)
        requests.get(f"{camera_url}/capture", timeout=30.0)  # builds the renderer's maps
        options.out_dir.mkdir(parents=True, exist_ok=True)
        layout = layout_environment(map_layout(cell_map))
        edge_url, stop_edge = start_edge_server(
            camera_url, options.out_dir / "edge-server.log", 60.0, layout
        )
        stops.append(stop_edge)
        names = serials(options.robots)
        url, passwords = _broker(options, names, stops)
        progress(f"fleet: broker {url}, camera {camera_url}, edge server {edge_url}")
        lockstep = Lockstep(world)
        robots = [
            make_robot(world, lockstep, config, edge_url, names[i], i, s)
            for i, s in enumerate(starts)
        ]
        connect_all(robots, url, passwords)
        stops.append(lambda: disconnect_all(robots))
        link = Link(BrokerUrl.parse(url), Credentials("master", passwords["master"]), "master")
        link.connect()
        stops.append(link.close)
        counting = CountingLink(link)
        edge = JudgedEdge(EdgeClient(edge_url, config.edge), world)
        master = Master(
            counting,  # type: ignore[arg-type]
            cell_map,
            {r.serial: r.start.node for r in robots},
            edge,
            options.jobs,
            clock=lambda: world.time_s,
        )
        run = FleetRun(
            options, world, robots, master, counting, edge, person, url, camera_url, edge_url
        )
    except BaseException:
        _stop_all(stops)
        raise
    run._stops = stops
    try:
        yield run
    finally:
        run.close()


def _stop_all(stops: list[Callable[[], Any]]) -> None:
    while stops:
        with contextlib.suppress(Exception):
            stops.pop()()


def _broker(
    options: FleetOptions, names: list[str], stops: list[Callable[[], Any]]
) -> tuple[str, dict[str, str]]:
    """Our own broker (passwords generated), or the named one (one password for every client,
    from the credentials file or the environment)."""
    if options.broker_url:
        password = Credentials.load("master", options.credentials_file).password
        return options.broker_url, {n: password for n in [*names, "master"]}
    broker = Broker(names)
    access = broker.start()
    stops.append(broker.stop)
    return access.url, dict(access.passwords)


def drive_jobs(run: FleetRun, progress: Callable[[str], None]) -> bool:
    """Let the master run the jobs until all are done or the wall-clock timeout; the person
    lays a new area after each delivery; a line per job as it ends. True when all are done."""
    options, master = run.options, run.master
    timeout_s = options.timeout_s or 120.0 + 60.0 * options.jobs
    reported: set[int] = set()
    trace = Trace(options.out_dir / "fleet-trace.jsonl")
    master.start()
    started_wall, started_sim = time.perf_counter(), run.world.time_s
    deadline = started_wall + timeout_s
    try:
        while time.perf_counter() < deadline:
            master.tick()
            trace.note(master, run.world.time_s)
            for job in _newly_ended(master.jobs, reported):
                if job.status is JobStatus.DELIVERED and job.destination is not None:
                    run.person.after_delivery(job.destination)
                progress(job_line(job, master.started_s))
            if master.done():
                break
            time.sleep(TICK_S)
    finally:
        trace.close()
        run.wall_s = time.perf_counter() - started_wall
        run.sim_s = run.world.time_s - started_sim
    return master.done()


class Trace:
    """Each robot's node, motion, journey and what it waits for, a JSON line whenever they
    change (simulated seconds): what to read when a run is slower than it should be."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = path.open("w", encoding="utf-8")
        self._last: dict[str, Any] = {}

    def note(self, master: Master, t_s: float) -> None:
        """One line per robot whose view changed since the last call."""
        for robot in master.snapshot()["robots"]:
            journey = robot["journey"] or {}
            now = {
                "node": robot["last_node"],
                "driving": robot["driving"],
                "job": robot["job"],
                "path": journey.get("path"),
                "released_to": journey.get("released_to"),
                "waiting_for": robot["waiting_for"],
                "errors": [
                    f"{e['errorType']}: {e.get('errorDescription', '')}"
                    for e in (robot["last_state"] or {}).get("errors", [])
                ],
            }
            if self._last.get(robot["serial"]) != now:
                self._last[robot["serial"]] = now
                line = {"t_s": round(t_s, 2), "robot": robot["serial"], **now}
                self._file.write(json.dumps(line) + "\n")
                self._file.flush()  # readable while the run goes on (a stalled run, say)

    def close(self) -> None:
        """Flush and close the file."""
        self._file.close()


def _newly_ended(jobs: list[FleetJob], reported: set[int]) -> list[FleetJob]:
    ended = [
        j
        for j in jobs
        if j.status in (JobStatus.DELIVERED, JobStatus.FAILED) and j.index not in reported
    ]
    reported.update(j.index for j in ended)
    return ended


def job_line(job: FleetJob, t0_s: float) -> str:
    """One progress line about a job that ended."""
    if job.status is JobStatus.DELIVERED:
        return (
            f"job {job.index}: {job.robot} delivered to destination {job.destination} at "
            f"{job.delivered_s - t0_s:.1f} s (sim)"
        )
    return f"job {job.index}: FAILED ({job.reason})"
