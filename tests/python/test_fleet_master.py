"""The master control over a real Mosquitto with three VDA 5050 robots on the default map: jobs
handed out with the destination reserved, journeys released block by block, never two robots
near each other, every job delivered at its drop point, and a refusal from the edge waited out."""

from __future__ import annotations

import itertools
import random
import threading
import time
from collections.abc import Iterable, Iterator

import numpy as np
import pytest
from harness.track_vehicle import TrackVehicle

from agv.edge_client import Delivery, EdgeError
from agv.fleet.master import JobStatus, Master
from agv.map import load_map, loop_map_path
from agv.map.format import default_map_path
from agv.vda5050.agent import Agent
from agv.vda5050.broker import Broker, BrokerAccess
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import BrokerUrl, Credentials, Link

CELL = load_map(default_map_path())
SERIALS = ["agv-1", "agv-2", "agv-3", "agv-4"]
LOOP = load_map(loop_map_path())
LOOP_STARTS = {"agv-1": "S", "agv-2": "P1", "agv-3": "P2", "agv-4": "P3"}
STARTS = {"agv-1": "S", "agv-2": "T4", "agv-3": "T3"}


class PaperEverywhere:
    """A drop area in every destination (the edge server's answer without the photo): the
    centre of a seeded random free square; refuses when every destination is excluded."""

    def __init__(self, seed: int, refuse_first: int = 0) -> None:
        self.rng = random.Random(seed)
        self.refusals = refuse_first
        self.asked: list[list[int]] = []

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        excluded = sorted(exclude)
        self.asked.append(excluded)
        if self.refusals > 0:
            self.refusals -= 1
            raise EdgeError("no drop area found", status=422, code="no_drop_area")
        free = [d for d in CELL.destinations if d not in excluded]
        if not free:
            raise EdgeError("no drop area found", status=422, code="no_drop_area")
        d = self.rng.choice(free)
        spacing = CELL.marker_spacing_mm
        x_mm = spacing * (d - 0.5) + self.rng.uniform(-40, 40)
        return Delivery(d, x_mm, spacing / 2, 60.0, 0.99, f"req-{len(self.asked)}")


@pytest.fixture(scope="module")
def broker() -> Iterator[BrokerAccess]:
    with Broker(SERIALS) as access:
        yield access


def fleet(broker: BrokerAccess, edge: PaperEverywhere, jobs: int, cell=CELL, starts=STARTS):  # type: ignore[no-untyped-def]
    vehicles = {s: TrackVehicle(cell, n, speed_mm_s=2500.0) for s, n in starts.items()}
    agents = [Agent(vehicles[s], cell, s, n, VehicleSpec(0.3)) for s, n in starts.items()]
    for agent in agents:
        agent.connect(broker.url, Credentials(agent.serial, broker.passwords[agent.serial]))
    link = Link(
        BrokerUrl.parse(broker.url), Credentials("master", broker.passwords["master"]), "master"
    )
    link.connect()
    master = Master(link, cell, starts, edge, jobs)
    master.start()
    return master, agents, vehicles, link


def closest_approach_mm(
    vehicles: dict[str, TrackVehicle], stop: threading.Event, out: list[float]
) -> None:
    while not stop.is_set():
        points = [np.array(v.pose_mm()[:2]) for v in vehicles.values()]
        out.append(min(float(np.linalg.norm(a - b)) for a, b in itertools.combinations(points, 2)))
        time.sleep(0.005)


def run_watched(
    master: Master,
    agents: list[Agent],
    vehicles: dict[str, TrackVehicle],
    link: Link,
    timeout_s: float,
) -> list[float]:
    """Run the master until every job is done (or fail), the robots' closest approach sampled
    all along; everything disconnected at the end. The sampled gaps."""
    gaps: list[float] = []
    stop = threading.Event()
    watcher = threading.Thread(target=closest_approach_mm, args=(vehicles, stop, gaps))
    watcher.start()
    try:
        assert master.run(timeout_s), [(j.index, j.status, j.reason) for j in master.jobs]
    finally:
        stop.set()
        watcher.join()
        for agent in agents:
            agent.disconnect()
        link.close()
    return gaps


def test_three_robots_deliver_every_job_without_meeting(broker: BrokerAccess) -> None:
    edge = PaperEverywhere(seed=3)
    master, agents, vehicles, link = fleet(broker, edge, jobs=6)
    gaps = run_watched(master, agents, vehicles, link, timeout_s=60)
    assert all(j.status is JobStatus.DELIVERED for j in master.jobs)
    assert min(gaps) >= 270.0  # adjacent nodes are 280 mm apart: nobody ever closer
    dropped = sorted(p for v in vehicles.values() for p in v.drops if p is not None)
    assert dropped == sorted(j.drop_point_mm for j in master.jobs)
    assert len({j.robot for j in master.jobs}) >= 2  # the work was shared
    # the edge server was never asked for a destination held by another robot
    assert all(len(e) < 4 for e in edge.asked) and master.deadlocks == 0


def test_a_refusal_from_the_edge_is_asked_again(broker: BrokerAccess) -> None:
    edge = PaperEverywhere(seed=5, refuse_first=3)
    master, agents, _vehicles, link = fleet(broker, edge, jobs=2)
    try:
        assert master.run(timeout_s=40)
    finally:
        for agent in agents:
            agent.disconnect()
        link.close()
    assert len(edge.asked) >= 5 and all(j.status is JobStatus.DELIVERED for j in master.jobs)


def test_four_robots_on_the_loop_map_deliver_and_park_without_meeting(broker: BrokerAccess) -> None:
    edge = PaperEverywhere(seed=7)
    master, agents, vehicles, link = fleet(broker, edge, jobs=8, cell=LOOP, starts=LOOP_STARTS)
    gaps = run_watched(master, agents, vehicles, link, timeout_s=90)
    assert all(j.status is JobStatus.DELIVERED for j in master.jobs)
    assert min(gaps) >= 240.0  # spurs and junctions are 250 mm apart at the closest
    assert len({j.robot for j in master.jobs}) >= 3 and master.deadlocks == 0
