"""The fleet dashboard in headless Chromium while three VDA 5050 robots (track vehicles that
move along the tape) deliver four jobs on the loop map under the master control, over a real
Mosquitto: the map shows the three robots, their released bases and horizons and the blocks
they hold, each robot's card its camera, the jobs table fills, and the footprints end where
the vehicles stand."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from harness.track_vehicle import TrackVehicle
from playwright.sync_api import Browser, Page, sync_playwright
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from agv.edge_client import Delivery, EdgeError
from agv.fleet.dashboard import FleetDashboardContext, FleetDashboardServer
from agv.fleet.master import JobStatus, Master
from agv.map import load_map, loop_map_path
from agv.vda5050.agent import Agent
from agv.vda5050.broker import Broker
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import BrokerUrl, Credentials, Link

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
LOOP = load_map(loop_map_path())
STARTS = {"agv-1": "S", "agv-2": "P1", "agv-3": "P2"}
JOBS = 4
SPEED_MM_S = 700.0
WAIT_MS = 60_000
FRAME_PX = 240
SCREENSHOT_MOMENT = (
    "Number(document.body.dataset.delivered) >= 1 && "
    "document.querySelectorAll('#layer-orders .horizon').length > 0 && "
    "Array.from(document.querySelectorAll('.robot-card td')).filter("
    "td => td.textContent.startsWith('driving')).length >= 2"
)


class DropInTheMiddle:
    """The edge server's answer: the middle of the first free destination's square."""

    def delivery(self, exclude: Any = (), destination: int | None = None) -> Delivery:
        free = [d for d in sorted(LOOP.destinations) if d not in set(exclude)]
        if not free:
            raise EdgeError("no drop area found", status=422, code="no_drop_area")
        x0, y0, x1, y1 = LOOP.square_mm(free[0]).bounds
        return Delivery(free[0], (x0 + x1) / 2, (y0 + y1) / 2, 60.0, 0.99, "req")


def camera_frame(serial: str, vehicle: TrackVehicle) -> bytes:
    """A stand-in onboard frame: the floor, the tape, the robot's name and where it is."""
    image = np.full((FRAME_PX, FRAME_PX, 3), 150, np.uint8)
    cv2.rectangle(image, (FRAME_PX // 2 - 8, 0), (FRAME_PX // 2 + 8, FRAME_PX), (20, 20, 20), -1)
    x, y, _ = vehicle.pose_mm()
    cv2.putText(image, serial, (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
    cv2.putText(image, f"{x:.0f} {y:.0f}", (10, 220), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1)
    ok, jpeg = cv2.imencode(".jpg", image)
    assert ok
    return jpeg.tobytes()


@dataclass
class FleetRun:
    """The robots, the master running in its thread, and the dashboard over it."""

    master: Master
    vehicles: dict[str, TrackVehicle]
    server: FleetDashboardServer
    done: list[bool]


@pytest.fixture(scope="module")
def fleet_run() -> Iterator[FleetRun]:
    with Broker(list(STARTS)) as access:
        vehicles = {s: TrackVehicle(LOOP, n, speed_mm_s=SPEED_MM_S) for s, n in STARTS.items()}
        agents = [Agent(vehicles[s], LOOP, s, n, VehicleSpec(0.3)) for s, n in STARTS.items()]
        link = Link(
            BrokerUrl.parse(access.url), Credentials("master", access.passwords["master"]), "m"
        )
        link.connect()
        master = Master(link, LOOP, STARTS, DropInTheMiddle(), JOBS)
        master.start()
        ctx = FleetDashboardContext(master, lambda s: camera_frame(s, vehicles[s]))
        server = FleetDashboardServer(ctx)
        for agent in agents:
            agent.connect(access.url, Credentials(agent.serial, access.passwords[agent.serial]))
        done: list[bool] = []
        runner = threading.Thread(target=lambda: done.append(master.run(timeout_s=90)))
        runner.start()
        try:
            yield FleetRun(master, vehicles, server, done)
        finally:
            runner.join(timeout=100)
            server.stop()
            for agent in agents:
                agent.disconnect()
            link.close()


@pytest.fixture(scope="module")
def page(fleet_run: FleetRun) -> Iterator[tuple[Page, list[str]]]:
    with sync_playwright() as playwright:
        browser: Browser = playwright.chromium.launch(
            executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS
        )
        tab = browser.new_page(viewport={"width": 1400, "height": 830})
        errors: list[str] = []
        tab.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        tab.on("pageerror", lambda e: errors.append(str(e)))
        tab.goto(fleet_run.server.url)
        yield tab, errors
        tab.close()
        browser.close()


def count(page: Page, selector: str) -> int:
    return page.locator(selector).count()


def test_the_map_shows_the_cell_and_three_robots(page: tuple[Page, list[str]]) -> None:
    tab, errors = page
    tab.wait_for_function("document.querySelectorAll('#map g.robot').length === 3", timeout=WAIT_MS)
    serials = tab.eval_on_selector_all("#map g.robot", "gs => gs.map(g => g.dataset.serial)")
    assert sorted(serials) == ["agv-1", "agv-2", "agv-3"]
    assert count(tab, "#map polyline.tape") == len(LOOP.edges)
    assert count(tab, "#map circle.node") == len(LOOP.nodes)
    assert count(tab, "#map rect.destination") == 4
    assert count(tab, "#map path.one-way") == sum(e.one_way for e in LOOP.edges)
    assert tab.inner_text("#map-name") == "loop"
    colours = tab.eval_on_selector_all(
        "#map g.robot rect", "rs => rs.map(r => r.getAttribute('fill'))"
    )
    assert len(set(colours)) == 3  # one colour per robot
    tab.wait_for_function(
        "document.querySelectorAll('.robot-card[data-status=online]').length === 3",
        timeout=WAIT_MS,
    )
    assert errors == []


def test_released_bases_horizons_and_held_blocks_are_drawn(
    page: tuple[Page, list[str]], fleet_run: FleetRun
) -> None:
    tab, errors = page
    tab.wait_for_function(
        "document.querySelectorAll('#layer-orders .base').length > 0 && "
        "document.querySelectorAll('#layer-held .held').length > 3",
        timeout=WAIT_MS,
    )
    held = tab.eval_on_selector_all(
        "#layer-held .held", "es => es.map(e => [e.dataset.serial, e.dataset.block])"
    )
    # every block drawn as held is one block held by one robot (no block twice)
    assert len({block for _s, block in held}) == len(held)
    assert {s for s, _b in held} <= set(STARTS)
    card = tab.inner_text("#robot-agv-1")
    for label in ("last node", "released base", "horizon", "blocks held", "order"):
        assert label in card
    # the picture for the README: a job delivered, two robots on their way, one waiting
    # (an artefact, not an assertion: the moment may not come in every run)
    with contextlib.suppress(PlaywrightTimeoutError):
        tab.wait_for_function(SCREENSHOT_MOMENT, timeout=20_000)
    ARTIFACTS.mkdir(exist_ok=True)
    tab.screenshot(path=str(ARTIFACTS / "fleet_dashboard.png"), full_page=True)
    assert errors == []


def test_each_robot_card_shows_its_camera(page: tuple[Page, list[str]]) -> None:
    tab, errors = page
    tab.wait_for_function(
        "Array.from(document.querySelectorAll('img.cam')).every("
        "i => Number(i.dataset.frames || 0) >= 3) && document.querySelectorAll('img.cam').length"
        " === 3",
        timeout=WAIT_MS,
    )
    widths = tab.eval_on_selector_all("img.cam", "is => is.map(i => i.naturalWidth)")
    assert widths == [FRAME_PX] * 3 and count(tab, ".cam-none") == 0
    assert errors == []


def test_the_jobs_table_fills_as_jobs_are_delivered(
    page: tuple[Page, list[str]], fleet_run: FleetRun
) -> None:
    tab, errors = page
    tab.wait_for_selector("body[data-done='true']", timeout=WAIT_MS * 2)
    assert fleet_run.done == [True] or fleet_run.master.done()
    rows = tab.eval_on_selector_all(
        "#jobs tbody tr", "rs => rs.map(r => Array.from(r.cells).map(c => c.textContent))"
    )
    assert len(rows) == JOBS
    for row, job in zip(rows, fleet_run.master.jobs, strict=True):
        assert job.status is JobStatus.DELIVERED
        assert row[0] == str(job.index) and row[1] == job.robot
        assert row[2] == f"D{job.destination}" and row[4] == "delivered"
        assert float(row[7]) == pytest.approx(job.delivered_s - job.assigned_s, abs=0.06)
    assert tab.inner_text("#delivered") == str(JOBS) and tab.inner_text("#deadlocks") == "0"
    assert errors == []


def test_the_footprints_end_where_the_vehicles_stand(
    page: tuple[Page, list[str]], fleet_run: FleetRun
) -> None:
    tab, errors = page
    read = (
        "() => Object.fromEntries(Array.from(document.querySelectorAll('#map g.robot')).map(g =>"
        " [g.dataset.serial, /translate\\(([-\\d.]+),([-\\d.]+)\\)/.exec("
        "g.getAttribute('transform')).slice(1).map(Number)]))"
    )
    deadline = time.monotonic() + 10.0
    while True:  # a robot still on its way home is drawn where its last state put it
        drawn = tab.evaluate(read)
        gaps = {s: math.dist(drawn[s], v.pose_mm()[:2]) for s, v in fleet_run.vehicles.items()}
        if max(gaps.values()) < 1.0 or time.monotonic() > deadline:
            break
        tab.wait_for_timeout(100)
    assert max(gaps.values()) < 1.0, gaps
    assert errors == []
