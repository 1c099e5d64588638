"""The camera server over the standard library's http.server (docs/http-api.md), bounded: a
deadline per request, limits on the request line and headers, a cap on open connections."""

from __future__ import annotations

import http.client
import io
import logging
import socket
import socketserver
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import urlsplit

from agv.camera.backends import FrameSource, SimBackend
from agv.camera.routes import INTERNAL_ERROR_MESSAGE, Answer, http_error, route

LOG = logging.getLogger("agv.camera")
REQUEST_ID_HEX_DIGITS = 12  # 48 random bits, as the edge server's
CONNECTION_TIMEOUT_S = 10.0  # a request's line and headers must arrive within it; also idle
MAX_REQUEST_LINE_BYTES = 8192
MAX_HEADER_BYTES = 16384  # all header lines of one request together
MAX_CONNECTIONS = 64  # open at once; one more is closed at once (each holds a thread)


def new_request_id() -> str:
    """A fresh request id (12 random hex digits)."""
    return uuid.uuid4().hex[:REQUEST_ID_HEX_DIGITS]


class _DeadlineReader(io.RawIOBase):
    """The connection's bytes, every read bounded by the current request's deadline (a client
    dripping a byte a second cannot hold the connection longer than the timeout)."""

    def __init__(self, sock: socket.socket, timeout_s: float) -> None:
        super().__init__()
        self.sock = sock
        self.timeout_s = timeout_s
        self.deadline = time.monotonic() + timeout_s
        self.received = 0  # bytes since the deadline was last set

    def restart(self) -> None:
        """A new request: its head must arrive within the timeout from now."""
        self.deadline = time.monotonic() + self.timeout_s
        self.received = 0

    def readable(self) -> bool:
        """Always: this is the connection's input."""
        return True

    def readinto(self, buffer: Any) -> int:
        """Read what the client sent, waiting at most until the deadline."""
        remaining_s = self.deadline - time.monotonic()
        if remaining_s <= 0:
            raise TimeoutError(f"no complete request within {self.timeout_s:g} s")
        self.sock.settimeout(remaining_s)
        count = self.sock.recv_into(buffer)
        self.received += count
        return count


class _HeadLimit:
    """The header lines of one request, refused past MAX_HEADER_BYTES in total."""

    def __init__(self, rfile: io.BufferedIOBase) -> None:
        self.rfile = rfile
        self.used = 0

    def readline(self, limit: int = -1) -> bytes:
        """One header line (http.client.parse_headers reads through this)."""
        room = MAX_HEADER_BYTES + 1 - self.used
        line = self.rfile.readline(room if limit < 0 else min(limit, room))
        self.used += len(line)
        if self.used > MAX_HEADER_BYTES:
            raise http.client.HTTPException(f"the header lines exceed {MAX_HEADER_BYTES} bytes")
        return line


class CameraRequestHandler(BaseHTTPRequestHandler):
    """One connection: GET/HEAD requests answered by agv.camera.routes, errors as JSON with a
    request id; no access line per answer, only failures logged (logger agv.camera)."""

    server: CameraHTTPServer
    protocol_version = "HTTP/1.1"
    server_version = "agv-camera"
    request_id = ""

    def version_string(self) -> str:
        """The Server header: the name alone (no Python version)."""
        return self.server_version

    def setup(self) -> None:
        """Read the connection through the deadline reader."""
        super().setup()
        self.rfile.close()  # the stock reader; the socket stays open
        self.reader = _DeadlineReader(self.connection, self.server.timeout_s)
        self.rfile = io.BufferedReader(self.reader)
        self.answered = 0

    def handle_one_request(self) -> None:
        """Read one request within the deadline and the limits, and answer it."""
        self.request_id = new_request_id()
        self.reader.restart()
        try:
            self.raw_requestline = self.rfile.readline(MAX_REQUEST_LINE_BYTES + 1)
            if not self.raw_requestline:
                self.close_connection = True
                return
            if len(self.raw_requestline) > MAX_REQUEST_LINE_BYTES:
                self.requestline, self.request_version, self.command = "", "", ""
                self.send_error(
                    414, explain=f"the request line exceeds {MAX_REQUEST_LINE_BYTES} bytes"
                )
                return
            if not self._parse_bounded():
                return
            self.connection.settimeout(self.server.timeout_s)  # for sending the answer
            self.respond()
            self.wfile.flush()
        except TimeoutError as exc:
            self.close_connection = True
            if self.answered and self.reader.received == 0:
                return  # an idle kept-alive connection, closed as expected
            self.log_error("Request timed out: %s", exc)

    def _parse_bounded(self) -> bool:
        """parse_request with the header lines read through _HeadLimit."""
        rfile = self.rfile
        self.rfile = _HeadLimit(rfile)  # type: ignore[assignment]
        try:
            ok = self.parse_request()
        finally:
            self.rfile = rfile
        # a body is never read: a request with one must not be taken for the next request
        if ok and (
            self.headers.get("Content-Length", "0") != "0" or "Transfer-Encoding" in self.headers
        ):
            self.close_connection = True
        return ok

    def respond(self) -> None:
        """Answer the parsed request (500 JSON, logged with its traceback, if a route fails)."""
        source, quality = self.server.source, self.server.jpeg_quality
        try:
            answer = route(source, quality, self.command, self.path, self.request_id)
        except Exception:
            LOG.exception("Exception on %s [%s]", urlsplit(self.path).path, self.command)
            answer = http_error(500, INTERNAL_ERROR_MESSAGE, self.request_id)
        self.send_answer(answer)

    def send_answer(self, answer: Answer) -> None:
        """Write the status, headers (X-Request-ID always) and, but for HEAD, the body."""
        self.send_response(answer.status)
        self.send_header("Content-Type", answer.content_type)
        self.send_header("Content-Length", str(len(answer.body)))
        for name, value in answer.headers.items():
            self.send_header(name, value)
        self.send_header("X-Request-ID", self.request_id)
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(answer.body)
        self.answered += 1

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """A request refused before routing (bad line, too long, bad version) as JSON; closes."""
        self.log_error("code %d, %s", code, explain or message or "")
        self.close_connection = True
        if self.request_version == "HTTP/0.9" and len(self.requestline.split()) != 2:
            self.request_version = "HTTP/1.0"  # a bad version: answer with a status line
        text = explain or message or self.responses.get(code, ("error",))[0]
        self.send_answer(http_error(code, text, self.request_id))

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        """The access line, only for an answer that failed on the server's side (5xx)."""
        if str(code).isdigit() and int(code) >= 500:
            LOG.error('%s "%s" %s %s', self.address_string(), self.requestline, code, size)

    def log_error(self, format: str, *args: Any) -> None:  # noqa: A002 -- http.server's name
        """A refused or timed-out request."""
        LOG.warning("%s %s", self.address_string(), format % args)

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 -- http.server's name
        """Anything else http.server reports."""
        LOG.info("%s %s", self.address_string(), format % args)


class CameraHTTPServer(ThreadingHTTPServer):
    """A thread per connection (at most max_connections), serving frames of `source`."""

    daemon_threads = True
    block_on_close = False  # stop() does not wait for a slow client: its deadline ends it

    def __init__(
        self,
        source: FrameSource,
        host: str,
        port: int,
        *,
        jpeg_quality: int = 90,
        timeout_s: float = CONNECTION_TIMEOUT_S,
        max_connections: int = MAX_CONNECTIONS,
    ) -> None:
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality={jpeg_quality} must be in 1..100")
        if not timeout_s > 0:
            raise ValueError(f"timeout_s={timeout_s} must be > 0")
        if max_connections < 1:
            raise ValueError(f"max_connections={max_connections} must be >= 1")
        self.source = source
        self.jpeg_quality = jpeg_quality
        self.timeout_s = timeout_s
        self.max_connections = max_connections
        self._slots = threading.BoundedSemaphore(max_connections)
        if ":" in host:
            self.address_family = socket.AF_INET6
        super().__init__((host, port), CameraRequestHandler)

    def server_bind(self) -> None:
        """Bind without http.server's reverse DNS look-up of the host."""
        socketserver.TCPServer.server_bind(self)
        self.server_name, self.server_port = str(self.server_address[0]), self.server_address[1]

    def process_request(self, request: Any, client_address: Any) -> None:
        """Serve the connection in a thread, or close it at once when all slots are taken."""
        if not self._slots.acquire(blocking=False):
            LOG.warning("%s refused: %d connections open", client_address[0], self.max_connections)
            self.shutdown_request(request)
            return
        super().process_request(request, client_address)

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        """Serve, then free the connection's slot."""
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A client that went away is no error; anything else is logged with its traceback."""
        if isinstance(sys.exc_info()[1], ConnectionError):
            return
        LOG.exception("error while serving %s", client_address[0])


def create_server(
    source: FrameSource,
    host: str = "127.0.0.1",
    port: int = 8000,
    *,
    jpeg_quality: int = 90,
    timeout_s: float = CONNECTION_TIMEOUT_S,
    max_connections: int = MAX_CONNECTIONS,
) -> CameraHTTPServer:
    """Return the camera server bound to host:port (0: a free port), not yet serving."""
    return CameraHTTPServer(
        source,
        host,
        port,
        jpeg_quality=jpeg_quality,
        timeout_s=timeout_s,
        max_connections=max_connections,
    )


@dataclass
class CameraServer:
    """A camera server running in a background thread; `stop()` shuts it down."""

    url: str
    server: CameraHTTPServer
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
    source: Any,
    host: str = "127.0.0.1",
    port: int = 0,
    jpeg_quality: int = 90,
    *,
    timeout_s: float = CONNECTION_TIMEOUT_S,
    max_connections: int = MAX_CONNECTIONS,
) -> CameraServer:
    """Serve `source` (a FrameSource or a SimWorld) on host:port (0: a free port) in a thread."""
    backend = source if hasattr(source, "capture_jpeg") else SimBackend(source)
    server = create_server(
        backend,
        host,
        port,
        jpeg_quality=jpeg_quality,
        timeout_s=timeout_s,
        max_connections=max_connections,
    )
    thread = threading.Thread(
        target=server.serve_forever, args=(0.1,), name="camera-server", daemon=True
    )
    thread.start()
    shown = f"[{host}]" if ":" in host else host
    return CameraServer(f"http://{shown}:{server.server_port}", server, thread)


def start_sim_camera_server(
    world: Any, host: str = "127.0.0.1", port: int = 0, jpeg_quality: int = 90
) -> CameraServer:
    """Serve a live SimWorld's remote camera in a background thread (url, stop())."""
    return serve_in_background(SimBackend(world), host, port, jpeg_quality)
