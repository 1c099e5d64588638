"""Flask app of the camera server (docs/http-api.md) and an in-process background runner."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

from flask import Flask, Response, jsonify, request
from werkzeug.serving import BaseWSGIServer, WSGIRequestHandler, make_server

from agv.camera.backends import BackendError, FrameSource, SimBackend

MIN_WIDTH_PX = 64


def create_app(source: FrameSource, *, jpeg_quality: int = 90) -> Flask:
    """Return the camera app serving frames of `source`."""
    app = Flask("agv.camera")
    app.config["SOURCE"] = source

    def error(status: int, code: str, message: str) -> tuple[Response, int]:
        """Return the JSON error body {"error": {code, message}} with its status."""
        return jsonify({"error": {"code": code, "message": message}}), status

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

    return app


class _QuietHandler(WSGIRequestHandler):
    """Request handler that leaves logging to the caller (library code does not print)."""

    def log(self, type: str, message: str, *args: Any) -> None:  # noqa: A002
        """Drop the request log line."""
        return None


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
