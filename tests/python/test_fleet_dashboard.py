"""The fleet dashboard's JSON API (Flask test client) over a master control fed with real,
schema-valid VDA 5050 messages: robots made by the real agent code (its order book and state
message, not connected), the orders the master sends handed to them, their states back to the
master. Three robots on the default map: one drives to T1 with its base released, one waits
with its whole way as horizon, one loses its connection."""

from __future__ import annotations

import threading
import time
from datetime import UTC, datetime, timedelta
from typing import Any, cast

import pytest
from flask.testing import FlaskClient
from harness.track_vehicle import TrackVehicle

from agv.edge_client import Delivery
from agv.fleet.dashboard import FleetDashboardContext, FleetDashboardServer
from agv.fleet.dashboard.app import create_fleet_dashboard_app
from agv.fleet.dashboard.live_poses import LivePoses
from agv.fleet.master import Master
from agv.map import load_map
from agv.map.format import default_map_path
from agv.vda5050.agent import Agent
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import Link
from agv.vda5050.map_units import agv_position
from agv.vda5050.messages import Headers, timestamp
from agv.vda5050.schemas import validate
from agv.vda5050.topics import topic

CELL = load_map(default_map_path())
STARTS = {"agv-1": "S", "agv-2": "T4", "agv-3": "T3"}
JPEG = b"\xff\xd8\xff\xe0 a frame \xff\xd9"


class RecordingLink:
    """The master's link: every order it sends, checked against its schema."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, dict[str, Any]]] = []

        self.listened: list[tuple[str, str]] = []

    def listen(self, topic_name: str, kind: str, _handler: Any) -> None:
        """The test hands the messages over itself; only the topics are kept."""
        self.listened.append((topic_name, kind))

    def send(
        self, topic_name: str, kind: str, message: dict[str, Any], retain: bool = False
    ) -> None:
        validate(kind, message)
        self.sent.append((topic_name, message))


class ToT1:
    """The edge server's answer: destination 1, drop point (150, 140)."""

    def delivery(self, exclude: Any = (), destination: int | None = None) -> Delivery:
        return Delivery(1, 150.0, 140.0, 60.0, 0.99, "req-1")


class Cell:
    """A master, its clock, and three agents whose messages reach it checked by their schema."""

    def __init__(self, jobs: int = 2) -> None:
        self.now_s = 100.0
        self.link = RecordingLink()
        self.master = Master(
            cast(Link, self.link), CELL, STARTS, ToT1(), jobs, clock=lambda: self.now_s
        )
        self.agents = {
            s: Agent(TrackVehicle(CELL, n), CELL, s, n, VehicleSpec(0.3)) for s, n in STARTS.items()
        }
        self.delivered_orders = 0

    def connection(self, serial: str, state: str) -> None:
        message = Headers(serial).next("connection") | {"connectionState": state}
        validate("connection", message)
        self.master.on_connection(message)

    def state(self, serial: str) -> dict[str, Any]:
        message = self.agents[serial].state()
        validate("state", message)
        self.master.on_state(message)
        return message

    def hand_over_orders(self) -> None:
        """Each order sent since the last call to the robot it is for; that robot's state back."""
        for topic_name, order in self.link.sent[self.delivered_orders :]:
            serial = next(s for s in STARTS if topic_name == topic(s, "order"))
            self.agents[serial].book.receive(order)
            self.state(serial)
        self.delivered_orders = len(self.link.sent)

    def arrive(self, serial: str, node: str, sequence_id: int, driving: bool) -> None:
        agent = self.agents[serial]
        agent.book.reach_node(sequence_id)
        agent.driving = driving
        vehicle = agent.vehicle
        assert isinstance(vehicle, TrackVehicle)
        vehicle.x, vehicle.y = CELL.nodes[node]
        vehicle.heading = 1.5708 if node.startswith("T") else 0.0
        self.state(serial)


@pytest.fixture
def cell() -> Cell:
    """agv-1 on its way to T1 (at J1), agv-2 waiting at T4 with its way home as horizon,
    agv-3's connection broken at T3."""
    c = Cell()
    for serial in STARTS:
        c.connection(serial, "ONLINE")
        c.state(serial)
    c.now_s = 101.5
    c.master.tick()  # agv-1 gets job 1 to D1 and its whole way released
    c.hand_over_orders()
    c.arrive("agv-1", "J1", 2, driving=True)  # S is behind it: the source is free
    c.master.tick()  # agv-2 and agv-3 want to go home, both blocked by agv-1 at J1
    c.hand_over_orders()
    c.connection("agv-3", "CONNECTIONBROKEN")
    return c


def client(c: Cell, frames: Any = None, poses: LivePoses | None = None) -> FlaskClient:
    ctx = FleetDashboardContext(c.master, frames, poses)
    return create_fleet_dashboard_app(ctx).test_client()


def visualization(serial: str, x_mm: float, y_mm: float, at: datetime) -> dict[str, Any]:
    message = Headers(serial).next("visualization") | {
        "timestamp": timestamp(at),
        "agvPosition": agv_position(CELL, x_mm, y_mm, 0.5),
        "velocity": {"vx": 0.2, "vy": 0.0, "omega": 0.0},
    }
    validate("visualization", message)
    return message


def robots(answer: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {r["serial"]: r for r in answer["robots"]}


def test_the_robot_driving_shows_its_pose_job_released_base_and_blocks(cell: Cell) -> None:
    answer = client(cell).get("/api/fleet").get_json()
    one = robots(answer)["agv-1"]
    assert one["status"] == "online" and one["driving"] is True and one["paused"] is False
    assert one["pose"] == {"x_mm": 140.0, "y_mm": -400.0, "heading_rad": 0.0}
    assert one["last_node"] == "J1" and one["holding"] is False
    assert one["job"] == {
        "index": 1,
        "destination": 1,
        "drop_point_mm": [150.0, 140.0],
        "status": "assigned",
    }
    assert one["order"] == {
        "order_id": "agv-1-1",
        "order_update_id": 0,
        "last_node": "J1",
        "base_nodes": ["T1"],
        "horizon_nodes": [],
        "base_edges": ["J1|T1"],
        "horizon_edges": [],
    }
    # traffic control freed S and S-J1 behind it; it holds J1 and the spur to T1
    assert one["held_nodes"] == ["J1", "T1"] and one["held_edges"] == ["J1|T1"]
    assert cell.master.traffic.holder == {
        "J1": "agv-1",
        "J1|T1": "agv-1",
        "T1": "agv-1",
        "T4": "agv-2",
        "T3": "agv-3",
    }
    assert one["colour"] != robots(answer)["agv-2"]["colour"]


def test_a_robot_blocked_by_another_has_its_whole_way_as_horizon(cell: Cell) -> None:
    two = robots(client(cell).get("/api/fleet").get_json())["agv-2"]
    assert two["status"] == "online" and two["driving"] is False and two["job"] is None
    assert two["order"]["order_id"] == "agv-2-2" and two["order"]["order_update_id"] == 0
    assert two["order"]["base_nodes"] == [] and two["order"]["base_edges"] == []
    assert two["order"]["horizon_nodes"] == ["J3", "J2", "J1", "S"]
    assert two["order"]["horizon_edges"] == ["J3|T4", "J2|J3", "J1|J2", "J1|S"]
    assert two["held_nodes"] == ["T4"] and two["held_edges"] == []
    assert two["waiting_for"] == ["agv-1"] and two["waits"] == 1


def test_a_broken_connection_is_shown_and_its_blocks_stay_held(cell: Cell) -> None:
    three = robots(client(cell).get("/api/fleet").get_json())["agv-3"]
    assert three["status"] == "connection broken"
    assert three["held_nodes"] == ["T3"]
    cell.connection("agv-3", "OFFLINE")
    assert robots(client(cell).get("/api/fleet").get_json())["agv-3"]["status"] == "offline"
    cell.state("agv-3")  # seen again
    assert robots(client(cell).get("/api/fleet").get_json())["agv-3"]["status"] == "online"


def test_a_robot_never_heard_of_is_not_seen() -> None:
    c = Cell()
    answer = client(c).get("/api/fleet").get_json()
    assert [r["status"] for r in answer["robots"]] == ["not seen"] * 3
    assert [r["pose"] for r in answer["robots"]] == [None] * 3
    assert [r["last_node"] for r in answer["robots"]] == ["S", "T4", "T3"]


def test_jobs_reservations_and_times_follow_the_delivery(cell: Cell) -> None:
    answer = client(cell).get("/api/fleet").get_json()
    assert answer["clock_s"] == 1.5 and answer["deadlocks"] == 0 and answer["done"] is False
    assert answer["reservations"] == [{"destination": 1, "robot": "agv-1"}]
    first, second = answer["jobs"]
    assert first["status"] == "assigned" and first["robot"] == "agv-1"
    assert (first["assigned_s"], first["delivered_s"], first["took_s"]) == (1.5, None, None)
    assert second == {
        "index": 2,
        "status": "queued",
        "robot": "",
        "destination": None,
        "drop_point_mm": None,
        "assigned_s": None,
        "delivered_s": None,
        "took_s": None,
        "reason": "",
        "attempts": 0,
    }
    # at T1 the drop finishes 4.25 s later: delivered, the reservation is gone
    cell.now_s = 105.75
    cell.arrive("agv-1", "T1", 4, driving=False)
    drop = next(a for a in cell.agents["agv-1"].book.action_states() if a["actionType"] == "drop")
    cell.agents["agv-1"].book.set_status(drop["actionId"], "FINISHED")
    cell.state("agv-1")
    answer = client(cell).get("/api/fleet").get_json()
    first = answer["jobs"][0]
    assert (first["status"], first["delivered_s"], first["took_s"]) == ("delivered", 5.75, 4.25)
    assert answer["reservations"] == [] and answer["delivered"] == 1
    one = robots(answer)["agv-1"]
    assert one["job"] is None and one["order"]["base_nodes"] == []
    assert one["pose"]["heading_rad"] == pytest.approx(1.5708)


def test_a_newer_visualization_moves_the_footprint_an_older_one_does_not(cell: Cell) -> None:
    poses = LivePoses()
    now = datetime.now(UTC)
    poses.take(visualization("agv-1", 140.0, -250.0, now + timedelta(seconds=2)))
    poses.take(visualization("agv-2", 900.0, -20.0, now - timedelta(seconds=60)))
    answer = robots(client(cell, poses=poses).get("/api/fleet").get_json())
    assert answer["agv-1"]["pose"] == {"x_mm": 140.0, "y_mm": -250.0, "heading_rad": 0.5}
    assert answer["agv-1"]["pose_from"] == "visualization"
    assert answer["agv-2"]["pose"] == {"x_mm": 980.0, "y_mm": -20.0, "heading_rad": 0.0}
    assert answer["agv-2"]["pose_from"] == "state"
    assert answer["agv-3"]["pose_from"] == "state"  # no visualization from it


def test_the_server_follows_visualization_on_the_master_s_link(cell: Cell) -> None:
    server = FleetDashboardServer(FleetDashboardContext(cell.master))
    server.stop()
    assert cell.link.listened == [("uagv/v2/agv-edge/+/visualization", "visualization")]
    quiet = FleetDashboardServer(FleetDashboardContext(cell.master), follow_visualization=False)
    quiet.stop()
    assert len(cell.link.listened) == 1


def test_the_map_has_every_node_edge_and_destination() -> None:
    answer = client(Cell()).get("/api/map").get_json()
    geometry = answer["map"]
    assert geometry["nodes"]["J2"] == [420.0, -400.0] and len(geometry["nodes"]) == len(CELL.nodes)
    assert sorted(e["block"] for e in geometry["edges"]) == sorted(
        ["J1|S", "J1|J2", "J2|J3", "J3|T4", "J1|T1", "J2|T2", "J3|T3"]
    )
    corner = next(e for e in geometry["edges"] if e["block"] == "J3|T4")
    assert corner["points_mm"][0] == [700.0, -400.0] and corner["points_mm"][-1] == [980.0, -20.0]
    assert len(corner["points_mm"]) > 3  # the rounded corner, not a straight chord
    assert [d["id"] for d in geometry["destinations"]] == [1, 2, 3, 4]
    x0, y0, x1, y1 = geometry["bounds_mm"]
    for d in geometry["destinations"]:
        assert x0 < d["x_min_mm"] < d["x_max_mm"] < x1 and y0 < d["y_min_mm"] < d["y_max_mm"] < y1
    assert geometry["source"] == "S" and answer["footprint_mm"] == {"length": 220.0, "width": 160.0}


def test_each_robot_s_camera_frame_or_why_there_is_none(cell: Cell) -> None:
    frames = {"agv-1": JPEG}
    with_cameras = client(cell, frames.get)
    answer = with_cameras.get("/api/robots/agv-1/camera.jpg")
    assert answer.status_code == 200 and answer.data == JPEG
    assert answer.mimetype == "image/jpeg" and answer.headers["Cache-Control"] == "no-store"
    assert with_cameras.get("/api/fleet").get_json()["camera"] is True
    none_yet = with_cameras.get("/api/robots/agv-2/camera.jpg")
    assert none_yet.status_code == 404 and none_yet.get_json()["error"]["code"] == "no_frame"
    unknown = with_cameras.get("/api/robots/agv-9/camera.jpg")
    assert unknown.status_code == 404 and unknown.get_json()["error"] == {
        "code": "unknown_robot",
        "message": "no robot 'agv-9'; robots: agv-1, agv-2, agv-3",
    }
    without = client(cell)
    assert without.get("/api/fleet").get_json()["camera"] is False
    answer = without.get("/api/robots/agv-1/camera.jpg")
    assert answer.status_code == 404 and answer.get_json()["error"]["code"] == "no_camera"


def test_errors_are_json(cell: Cell) -> None:
    c = client(cell)
    missing = c.get("/api/nothing")
    assert missing.status_code == 404 and missing.get_json()["error"]["code"] == "not_found"
    wrong = c.post("/api/fleet")
    assert wrong.status_code == 405
    assert wrong.get_json()["error"]["code"] == "method_not_allowed"


class BrokenMaster:
    """A master whose snapshot fails."""

    cell_map = CELL
    link = cast(Link, RecordingLink())

    def snapshot(self) -> dict[str, Any]:
        raise RuntimeError("the master failed")


def test_a_failure_inside_is_a_json_500() -> None:
    c = create_fleet_dashboard_app(FleetDashboardContext(BrokenMaster())).test_client()
    answer = c.get("/api/fleet")
    assert answer.status_code == 500
    assert answer.get_json()["error"]["code"] == "internal_server_error"


def test_the_page_and_its_scripts_are_served(cell: Cell) -> None:
    c = client(cell)
    with c.get("/") as page:
        assert page.status_code == 200 and b'<svg id="map"' in page.data
    for name in ("app.js", "style.css"):
        with c.get(f"/static/{name}") as answer:
            assert answer.status_code == 200 and len(answer.data) > 1000


def test_the_snapshot_is_a_copy_read_under_the_master_s_lock(cell: Cell) -> None:
    snapshot = cell.master.snapshot()
    snapshot["robots"][0]["held"].append("J2")
    snapshot["robots"][0]["last_state"]["lastNodeId"] = "T2"
    snapshot["reserved"][4] = "agv-1"
    again = cell.master.snapshot()
    assert again["robots"][0]["held"] == ["J1", "J1|T1", "T1"]
    assert again["robots"][0]["last_state"]["lastNodeId"] == "J1" and again["reserved"] == {
        1: "agv-1"
    }
    # a state being taken in (the lock held by an MQTT callback) is waited for, never read half
    taken, release = threading.Event(), threading.Event()

    def hold() -> None:
        with cell.master._lock:
            taken.set()
            release.wait(5)

    holder = threading.Thread(target=hold)
    holder.start()
    taken.wait(5)
    threading.Timer(0.2, release.set).start()
    started = time.monotonic()
    cell.master.snapshot()
    assert time.monotonic() - started >= 0.18
    holder.join()


def test_the_server_binds_loopback_and_logs_no_line_per_poll(
    cell: Cell, capfd: pytest.CaptureFixture[str]
) -> None:
    import requests

    server = FleetDashboardServer(FleetDashboardContext(cell.master))
    try:
        assert server.url.startswith("http://127.0.0.1:")
        for _ in range(5):
            assert requests.get(server.url + "api/fleet", timeout=5).json()["deadlocks"] == 0
        assert requests.get(server.url + "api/none", timeout=5).status_code == 404
    finally:
        server.stop()
    out, err = capfd.readouterr()
    assert "GET /api/fleet" not in out + err and "GET /api/none" not in out + err
