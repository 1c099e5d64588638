"""The fleet dashboard's Flask app: the page, /api/map, /api/fleet (polled), and each robot's
onboard camera as one JPEG; JSON errors, 127.0.0.1 by default, no access line per poll."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from flask import Blueprint, Flask, Response, current_app, jsonify
from werkzeug.exceptions import HTTPException
from werkzeug.serving import WSGIRequestHandler, make_server

from agv.fleet.dashboard.fleet_view import fleet_view
from agv.fleet.dashboard.geometry import fleet_map_geometry
from agv.fleet.dashboard.live_poses import LivePoses
from agv.map import CellMap
from agv.vda5050.link import Link

STATIC_DIR = Path(__file__).parent / "static"
FrameSource = Callable[[str], bytes | None]  # serial -> the newest onboard JPEG, or None

api = Blueprint("fleet_dashboard", __name__)


class FleetReader(Protocol):
    """What the dashboard reads of the master control (agv.fleet.master.Master)."""

    cell_map: CellMap

    @property
    def link(self) -> Link:
        """The master's MQTT link (the dashboard listens to visualization on it)."""

    def snapshot(self) -> dict[str, Any]:
        """Robots, jobs, reservations and deadlocks as plain data."""


@dataclass
class FleetDashboardContext:
    """What the dashboard serves: the master, its map's geometry, the robots' cameras."""

    master: FleetReader
    frames: FrameSource | None = None
    poses: LivePoses | None = None  # the robots' visualization positions, when followed
    footprint_mm: tuple[float, float] = (220.0, 160.0)  # length, width: the simulated body
    map_geometry: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.map_geometry:
            self.map_geometry = fleet_map_geometry(self.master.cell_map)


def _ctx() -> FleetDashboardContext:
    ctx: FleetDashboardContext = current_app.extensions["agv_fleet_dashboard"]
    return ctx


def _error(status: int, code: str, message: str) -> tuple[Response, int]:
    return jsonify({"error": {"code": code, "message": message}}), status


@api.get("/")
def index() -> Response:
    """The page itself (plain HTML, JS and CSS)."""
    return current_app.send_static_file("index.html")


@api.get("/api/map")
def map_geometry() -> Response:
    """The cell's nodes, tape edges, destination squares and the robots' footprint size."""
    ctx = _ctx()
    length, width = ctx.footprint_mm
    return jsonify({"map": ctx.map_geometry, "footprint_mm": {"length": length, "width": width}})


@api.get("/api/fleet")
def fleet() -> Response:
    """Every robot (status, pose, job, order, held blocks), the jobs, the reservations."""
    ctx = _ctx()
    visualized = ctx.poses.latest() if ctx.poses else None
    return jsonify(fleet_view(ctx.master.snapshot(), ctx.frames is not None, visualized))


@api.get("/api/robots/<serial>/camera.jpg")
def camera(serial: str) -> Response | tuple[Response, int]:
    """The robot's newest onboard frame; 404 naming why there is none."""
    ctx = _ctx()
    serials = [r["serial"] for r in ctx.master.snapshot()["robots"]]
    if serial not in serials:
        return _error(404, "unknown_robot", f"no robot {serial!r}; robots: {', '.join(serials)}")
    if ctx.frames is None:
        return _error(404, "no_camera", "the dashboard was started without the robots' cameras")
    jpeg = ctx.frames(serial)
    if jpeg is None:
        return _error(404, "no_frame", f"{serial} has no onboard frame yet")
    return Response(jpeg, mimetype="image/jpeg", headers={"Cache-Control": "no-store"})


def create_fleet_dashboard_app(ctx: FleetDashboardContext) -> Flask:
    """Build the fleet dashboard's Flask app around one master control."""
    app = Flask(__name__, static_folder=str(STATIC_DIR), static_url_path="/static")
    app.extensions["agv_fleet_dashboard"] = ctx
    app.register_blueprint(api)

    @app.errorhandler(HTTPException)
    def _http_error(exc: HTTPException) -> tuple[Response, int]:
        code = (exc.name or "error").lower().replace(" ", "_")
        return _error(exc.code or 500, code, exc.description or code)

    return app


class ErrorsOnlyLog(WSGIRequestHandler):
    """werkzeug's request handler without the access line of every answered request (the page
    polls four times a second); 5xx answers are still logged."""

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        """Log the request only when it failed on the server's side."""
        if str(code).isdigit() and int(code) >= 500:
            super().log_request(code, size)


class FleetDashboardServer:
    """The fleet dashboard served from a background thread; `url` to open, `stop()` to end.
    Unless told not to, it follows the robots' visualization on the master's link."""

    def __init__(
        self,
        ctx: FleetDashboardContext,
        host: str = "127.0.0.1",
        port: int = 0,
        follow_visualization: bool = True,
    ) -> None:
        if follow_visualization and ctx.poses is None:
            ctx.poses = LivePoses()
            ctx.poses.listen(ctx.master.link)
        app = create_fleet_dashboard_app(ctx)
        self._server = make_server(host, port, app, threaded=True, request_handler=ErrorsOnlyLog)
        self.url = f"http://{host}:{self._server.server_port}/"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Shut the server down and wait for its thread."""
        self._server.shutdown()
        self._thread.join(timeout=5)
