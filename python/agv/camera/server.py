"""Flask app of the camera server (docs/http-api.md) and an in-process background runner."""

from __future__ import annotations

import threading
import uuid
from dataclasses import dataclass
from typing import Any

from flask import Flask, Response, g, jsonify, request
from werkzeug.exceptions import HTTPException
from werkzeug.serving import BaseWSGIServer, WSGIRequestHandler, make_server

from agv.camera.backends import BackendError, FrameSource, SimBackend

MIN_WIDTH_PX = 64
REQUEST_ID_HEX_DIGITS = 12  # 48 random bits, as the edge server's
ENDPOINTS = {
    "GET /": "this index",
    "GET /capture": "a JPEG photo at full resolution",
    "GET /capture?width=W": f"the photo W pixels wide (an integer from {MIN_WIDTH_PX} up to "
    "full_width)",
    "GET /healthz": "200 when a photo can be taken now, else 503",
}
HTTP_CODES = {404: "not_found", 405: "method_not_allowed", 500: "internal_error"}


def request_id() -> str:
    """The current request's id (12 random hex digits, made on first use)."""
    if "request_id" not in g:
        g.request_id = uuid.uuid4().hex[:REQUEST_ID_HEX_DIGITS]
    return str(g.request_id)


def error(status: int, code: str, message: str) -> tuple[Response, int]:
    """The JSON error body {"error": {code, message, request_id}} with its status."""
    body = {"error": {"code": code, "message": message, "request_id": request_id()}}
    return jsonify(body), status


def create_app(source: FrameSource, *, jpeg_quality: int = 90) -> Flask:
    """Return the camera app serving frames of `source`."""
    app = Flask("agv.camera")
    app.config["SOURCE"] = source

    @app.get("/")
    def index() -> Any:
        """The endpoints, and the source's full width."""
        return jsonify(
            {
                "service": "agv camera server",
                "full_width": source.full_width,
                "endpoints": ENDPOINTS,
            }
        )

    @app.get("/capture")
    def capture() -> Any:
        """Return a JPEG frame, at ?width= pixels wide when asked."""
        raw = request.args.get("width")
        width = None
        if raw is not None:
            # isascii: str.isdigit also accepts digits such as '²' that int() refuses
            digits = raw.isascii() and raw.isdigit()
            if not digits or not (MIN_WIDTH_PX <= int(raw) <= source.full_width):
                return error(
                    400,
                    "bad_parameter",
                    f"width={raw!r} must be an integer in [{MIN_WIDTH_PX}, {source.full_width}]",
                )
            width = int(raw)
        try:
            jpeg = source.capture_jpeg(width, jpeg_quality)
        except BackendError as exc:
            return error(503, "camera_unavailable", str(exc))
        return Response(jpeg, mimetype="image/jpeg", headers={"Cache-Control": "no-store"})

    @app.get("/healthz")
    def healthz() -> Any:
        """Return 200 when the source can take a frame, else 503."""
        if source.healthy():
            return jsonify({"status": "ok", "full_width": source.full_width})
        return error(503, "camera_unavailable", "the camera cannot take a frame now")

    @app.errorhandler(HTTPException)
    def http_error(exc: HTTPException) -> Any:
        """404, 405 and every other HTTP error as JSON (a 405 keeps its Allow header)."""
        status = exc.code or 500
        message = exc.description or str(exc)
        if status == 404:
            message = f"no route {request.path!r}; the endpoints are listed at GET /"
        response, _ = error(status, HTTP_CODES.get(status, "http_error"), message)
        for name, value in exc.get_headers():
            if name.lower() != "content-type":
                response.headers[name] = value
        return response, status

    @app.after_request
    def request_id_header(response: Response) -> Response:
        """Every answer names its request id (X-Request-ID), as its error body does."""
        response.headers["X-Request-ID"] = request_id()
        return response

    return app


class _QuietHandler(WSGIRequestHandler):
    """Request handler without the access line of every answered request (the robot loop's
    terminal stays readable); server errors and 5xx answers are still logged."""

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        """Log the request only when it failed on the server's side."""
        if str(code).isdigit() and int(code) >= 500:
            super().log_request(code, size)


@dataclass
class CameraServer:
    """A camera server running in a background thread; `stop()` shuts it down."""

    url: str
    server: BaseWSGIServer
    thread: threading.Thread

    def stop(self) -> None:
        """Stop serving and wait for the thread."""
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=5.0)

    def __enter__(self) -> CameraServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve_in_background(
    source: Any, host: str = "127.0.0.1", port: int = 0, jpeg_quality: int = 90
) -> CameraServer:
    """Serve `source` (a FrameSource or a SimWorld) on host:port (0: a free port) in a thread."""
    from agv.sim.world import SimWorld

    backend = SimBackend(source) if isinstance(source, SimWorld) else source
    app = create_app(backend, jpeg_quality=jpeg_quality)
    server = make_server(host, port, app, threaded=True, request_handler=_QuietHandler)
    thread = threading.Thread(target=server.serve_forever, name="camera-server", daemon=True)
    thread.start()
    return CameraServer(f"http://{host}:{server.server_port}", server, thread)


def start_sim_camera_server(
    world: Any, host: str = "127.0.0.1", port: int = 0, jpeg_quality: int = 90
) -> CameraServer:
    """Serve a live SimWorld's remote camera in a background thread (url, stop())."""
    return serve_in_background(SimBackend(world), host, port, jpeg_quality)
