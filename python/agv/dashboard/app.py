"""The operator's dashboard: a Flask app over the robot loop's telemetry and controls."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from flask import Blueprint, Flask, Response, current_app, jsonify, request
from werkzeug.serving import WSGIRequestHandler, make_server

from agv.dashboard.controls import REFUSALS, CommandRefusedError, Controls, RunState, TuningError
from agv.dashboard.telemetry import Telemetry

STATIC_DIR = Path(__file__).parent / "static"
MJPEG_BOUNDARY = "frame"
STREAM_FRAME_TIMEOUT_S = 2.0
MAX_BODY_BYTES = 64 * 1024  # the page posts a few small JSON objects, never more

api = Blueprint("dashboard", __name__)


@dataclass
class DashboardContext:
    """What the dashboard serves: live data, the operator's mailbox, the map, the config file."""

    telemetry: Telemetry
    controls: Controls
    map_geometry: dict[str, Any]
    config_path: Path | None = None
    simulated: bool = True


def _ctx() -> DashboardContext:
    ctx: DashboardContext = current_app.extensions["agv_dashboard"]
    return ctx


def _error(status: int, code: str, message: str) -> tuple[Response, int]:
    return jsonify({"error": {"code": code, "message": message}}), status


def _refused(action: str, state: RunState) -> tuple[Response, int]:
    """409: the command does not apply in this run state (run_finished once the run is over)."""
    code = "run_finished" if state is RunState.FINISHED else "not_now"
    return _error(409, code, str(CommandRefusedError(action, state)))


@api.get("/")
def index() -> Response:
    """The page itself (plain HTML, JS and CSS)."""
    return current_app.send_static_file("index.html")


@api.get("/api/state")
def state() -> Response | tuple[Response, int]:
    """Mission state, job, pose, observation and control samples newer than ?since=."""
    raw = request.args.get("since", "0")
    try:
        since = int(raw)
    except ValueError:
        since = -1
    if since < 0:
        return _error(400, "bad_parameter", f"since={raw!r} must be a non-negative integer")
    ctx = _ctx()
    ctx.telemetry.note_viewer()
    snap = ctx.telemetry.snapshot(samples_after=since)
    version, tuning = ctx.controls.tuning()
    snap["run_state"] = ctx.controls.run_state.value
    snap["tuning"] = asdict(tuning) | {"version": version}
    snap["simulated"] = ctx.simulated
    return jsonify(snap)


@api.get("/api/jobs")
def jobs() -> Response:
    """The finished jobs' results (destination, drop point, placement error, time, outcome)."""
    ctx = _ctx()
    finished = ctx.controls.run_state is RunState.FINISHED
    return jsonify({"jobs": ctx.telemetry.job_results(), "finished": finished})


@api.get("/api/map")
def map_geometry() -> Response:
    """The cell's geometry (paths, markers, destinations)."""
    return jsonify({"map": _ctx().map_geometry})


@api.get("/api/path")
def path_driven() -> Response | tuple[Response, int]:
    """The path driven: points after the first ?since= of them, and the count so far."""
    since = request.args.get("since", "0")
    if not since.isdecimal():
        return _error(400, "bad_parameter", f"since={since!r} must be a non-negative integer")
    count, points = _ctx().telemetry.path(int(since))
    return jsonify({"count": count, "points": points})


@api.get("/stream.mjpg")
def stream() -> Response:
    """The onboard camera with the pipeline overlay, as an MJPEG stream."""
    telemetry = _ctx().telemetry

    def frames() -> Iterator[bytes]:
        seq = 0
        while True:
            telemetry.note_viewer()
            new_seq, jpeg = telemetry.wait_frame(seq, STREAM_FRAME_TIMEOUT_S)
            if jpeg is None or new_seq == seq:
                continue
            seq = new_seq
            yield (
                (
                    f"--{MJPEG_BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                    f"Content-Length: {len(jpeg)}\r\n\r\n"
                ).encode()
                + jpeg
                + b"\r\n"
            )

    return Response(frames(), mimetype=f"multipart/x-mixed-replace; boundary={MJPEG_BOUNDARY}")


@api.get("/frame.jpg")
def frame() -> Response | tuple[Response, int]:
    """The newest onboard frame as one JPEG (for clients without MJPEG)."""
    telemetry = _ctx().telemetry
    telemetry.note_viewer()
    seq, jpeg = telemetry.wait_frame(-1, 0.0)
    if jpeg is None:
        return _error(404, "no_frame", "no onboard frame has been published yet")
    headers = {"X-Frame-Seq": str(seq), "Cache-Control": "no-store"}
    return Response(jpeg, mimetype="image/jpeg", headers=headers)


@api.get("/remote.png")
def remote() -> Response | tuple[Response, int]:
    """The last remote-camera visualization from the edge server."""
    seq, png = _ctx().telemetry.remote_image()
    if png is None:
        return _error(404, "no_remote_image", "no delivery has been requested yet")
    return Response(png, mimetype="image/png", headers={"X-Remote-Seq": str(seq)})


@api.post("/api/control")
def control() -> Response | tuple[Response, int]:
    """Start, pause, resume or stop the robot, or lay a new drop area (simulation only); 409
    for a command that does not apply now (any, once the run is over)."""
    ctx = _ctx()
    action = (request.get_json(silent=True) or {}).get("action")
    if action == "lay_area":
        if not ctx.simulated:
            return _error(400, "not_simulated", "a drop area can only be laid in the simulation")
        state = ctx.controls.run_state
        if state in (RunState.STOPPED, RunState.FINISHED):
            return _refused("lay_area", state)
        return jsonify({"pending_lay_area": ctx.controls.request_lay_area()})
    try:
        run_state = ctx.controls.command(str(action))
    except CommandRefusedError as exc:
        return _refused(exc.action, exc.state)
    except ValueError as exc:
        return _error(400, "bad_action", str(exc))
    return jsonify({"run_state": run_state.value})


@api.post("/api/tuning")
def tuning() -> Response | tuple[Response, int]:
    """Change PID gains and base speed; they take effect at the next control cycle."""
    if _ctx().controls.run_state is RunState.FINISHED:
        return _error(409, "run_finished", f"tuning refused: {REFUSALS[RunState.FINISHED]}")
    values = request.get_json(silent=True)
    if not isinstance(values, dict):
        return _error(400, "bad_body", 'expected a JSON object such as {"kp": 1.2}')
    try:
        new = _ctx().controls.update_tuning(values)
    except TuningError as exc:
        return _error(400, "bad_tuning", str(exc))
    return jsonify(asdict(new))


@api.post("/api/tuning/save")
def save_tuning() -> Response | tuple[Response, int]:
    """Write the current tuning into the configuration file."""
    ctx = _ctx()
    if ctx.config_path is None:
        return _error(400, "no_config_file", "start with --config FILE to save the tuning")
    try:
        ctx.controls.save_tuning(ctx.config_path)
    except (TuningError, OSError) as exc:
        return _error(400, "cannot_save", str(exc))
    return jsonify({"saved_to": str(ctx.config_path)})


def create_dashboard_app(ctx: DashboardContext) -> Flask:
    """Build the dashboard's Flask app around one robot loop's telemetry and controls."""
    app = Flask(__name__, static_folder=str(STATIC_DIR), static_url_path="/static")
    app.config["MAX_CONTENT_LENGTH"] = MAX_BODY_BYTES
    app.extensions["agv_dashboard"] = ctx
    app.register_blueprint(api)

    @app.errorhandler(413)
    def _too_large(_exc: Exception) -> tuple[Response, int]:
        return _error(413, "body_too_large", f"request bodies are limited to {MAX_BODY_BYTES} B")

    return app


class ErrorsOnlyLog(WSGIRequestHandler):
    """werkzeug's request handler without the access line of every answered request (the page
    polls several times a second); server errors and 5xx answers are still logged."""

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        """Log the request only when it failed on the server's side."""
        if str(code).isdigit() and int(code) >= 500:
            super().log_request(code, size)


class DashboardServer:
    """The dashboard served from a background thread; `url` to open, `stop()` to end."""

    def __init__(self, ctx: DashboardContext, host: str = "127.0.0.1", port: int = 0) -> None:
        app = create_dashboard_app(ctx)
        self._server = make_server(host, port, app, threaded=True, request_handler=ErrorsOnlyLog)
        self.url = f"http://{host}:{self._server.server_port}/"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Shut the server down and wait for its thread."""
        self._server.shutdown()
        self._thread.join(timeout=5)
