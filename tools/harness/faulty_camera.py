"""A remote camera on loopback that misbehaves on purpose, for fault tests and benchmarks.

It speaks raw HTTP/1.1 on a socket (one thread per connection) so that it can fail at the byte
level, which a web framework would not let it do. GET /capture answers in the current mode;
GET /healthz always answers 200 "ok" (the fault is in the image, not in the liveness check).

Modes (`FaultyCamera.MODES`):
  good            200 image/jpeg, Content-Length, the frame.
  drip            200 image/jpeg with the frame's Content-Length, then `drip_bytes` every
                  `drip_interval_s`: never a read timeout if the interval is below it, but the
                  image takes for ever (a total deadline must cut it).
  stall           200 headers (Content-Length of the frame), then nothing until the camera is
                  stopped (the client gives up long before).
  close_mid_body  200 headers with the full Content-Length, half of the frame, then close.
  html            200 text/html: a web page instead of an image (a proxy's or router's page).
  huge            200 image/jpeg, no Content-Length, `huge_bytes` streamed until the client stops.
  error_500       500 with a short text body.

Usage:

    with faulty_camera(jpeg, mode="drip") as cam:
        fetch(cam.url + "/capture")        # drips
        cam.mode = "good"                  # switch at run time
        assert cam.hits["drip"] == 1
"""

from __future__ import annotations

import socket
import threading
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

import cv2
import numpy as np

HEAD_LIMIT_BYTES = 16 << 10
STREAM_CHUNK_BYTES = 64 << 10


def gray_jpeg(width_px: int = 64, height_px: int = 48) -> bytes:
    """A small valid JPEG (the default frame)."""
    ok, buf = cv2.imencode(".jpg", np.full((height_px, width_px, 3), 128, np.uint8))
    if not ok:
        raise RuntimeError("OpenCV could not encode a JPEG")
    return bytes(buf.tobytes())


def _head(status: str, content_type: str, length: int | None) -> bytes:
    """Status line and headers of an answer (Connection: close: one answer per connection)."""
    lines = [f"HTTP/1.1 {status}", f"Content-Type: {content_type}", "Connection: close"]
    if length is not None:
        lines.append(f"Content-Length: {length}")
    return ("\r\n".join(lines) + "\r\n\r\n").encode("ascii")


class FaultyCamera:
    """A camera server on loopback whose /capture misbehaves in one chosen mode."""

    MODES = ("good", "drip", "stall", "close_mid_body", "html", "huge", "error_500")

    def __init__(
        self,
        frame: bytes | None = None,
        mode: str = "good",
        *,
        drip_interval_s: float = 0.2,
        drip_bytes: int = 1,
        huge_bytes: int = 256 << 20,
        host: str = "127.0.0.1",
        port: int = 0,
    ) -> None:
        self.frame = frame if frame is not None else gray_jpeg()
        self.drip_interval_s = drip_interval_s
        self.drip_bytes = drip_bytes
        self.huge_bytes = huge_bytes
        self.hits: Counter[str] = Counter()  # /capture requests answered, per mode
        self._mode = "good"
        self.mode = mode
        self._stop = threading.Event()
        self._listener = socket.create_server((host, port))
        self._listener.settimeout(0.1)
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._acceptor: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The camera's base URL (http://127.0.0.1:PORT); the image is at /capture."""
        host, port = self._listener.getsockname()[:2]
        return f"http://{host}:{port}"

    @property
    def mode(self) -> str:
        """The current failure mode (one of MODES); may be changed while serving."""
        return self._mode

    @mode.setter
    def mode(self, mode: str) -> None:
        if mode not in self.MODES:
            raise ValueError(f"unknown faulty camera mode {mode!r}; known: {list(self.MODES)}")
        self._mode = mode

    def start(self) -> FaultyCamera:
        """Start accepting connections (in a daemon thread)."""
        self._acceptor = threading.Thread(target=self._accept, name="faulty-camera", daemon=True)
        self._acceptor.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop serving: dripping and stalled answers end, the threads are joined."""
        self._stop.set()
        if self._acceptor is not None:
            self._acceptor.join(timeout_s)
        with self._lock:
            threads = list(self._threads)
        for thread in threads:
            thread.join(timeout_s)
        self._listener.close()

    def __enter__(self) -> FaultyCamera:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.stop()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            thread = threading.Thread(target=self._serve, args=(conn,), daemon=True)
            with self._lock:
                self._threads = [t for t in self._threads if t.is_alive()] + [thread]
            thread.start()

    def _serve(self, conn: socket.socket) -> None:
        with conn:
            conn.settimeout(2.0)
            try:
                path = self._request_path(conn)
                if path is None:
                    return
                if path.split("?")[0] == "/healthz":
                    conn.sendall(_head("200 OK", "text/plain", 2) + b"ok")
                elif path.split("?")[0] == "/capture":
                    mode = self._mode
                    self.hits[mode] += 1
                    self._answer(conn, mode)
                else:
                    conn.sendall(_head("404 Not Found", "text/plain", 9) + b"not found")
            except OSError:
                return  # the client went away: that is how most of these answers end

    @staticmethod
    def _request_path(conn: socket.socket) -> str | None:
        """The request target of the request line (None if the client sent no request)."""
        data = b""
        while b"\r\n\r\n" not in data and len(data) < HEAD_LIMIT_BYTES:
            chunk = conn.recv(4096)
            if not chunk:
                return None
            data += chunk
        parts = data.split(b"\r\n", 1)[0].split(b" ")
        return parts[1].decode("latin-1") if len(parts) >= 2 else None

    def _answer(self, conn: socket.socket, mode: str) -> None:
        """One /capture answer in the given mode."""
        frame = self.frame
        if mode == "good":
            conn.sendall(_head("200 OK", "image/jpeg", len(frame)) + frame)
        elif mode == "error_500":
            conn.sendall(_head("500 Internal Server Error", "text/plain", 6) + b"broken")
        elif mode == "html":
            page = b"<!doctype html><html><body><h1>Camera login</h1></body></html>"
            conn.sendall(_head("200 OK", "text/html; charset=utf-8", len(page)) + page)
        elif mode == "close_mid_body":
            conn.sendall(_head("200 OK", "image/jpeg", len(frame)) + frame[: len(frame) // 2])
        elif mode == "stall":
            conn.sendall(_head("200 OK", "image/jpeg", len(frame)))
            self._stop.wait()
        elif mode == "drip":
            conn.sendall(_head("200 OK", "image/jpeg", len(frame)))
            for i in range(0, len(frame), self.drip_bytes):
                if self._stop.wait(self.drip_interval_s):
                    return
                conn.sendall(frame[i : i + self.drip_bytes])
        elif mode == "huge":
            conn.sendall(_head("200 OK", "image/jpeg", None) + frame[:2])
            block = b"\x00" * STREAM_CHUNK_BYTES
            for _ in range(self.huge_bytes // STREAM_CHUNK_BYTES):
                if self._stop.is_set():
                    return
                conn.sendall(block)


@contextmanager
def faulty_camera(
    frame: bytes | None = None,
    mode: str = "good",
    *,
    drip_interval_s: float = 0.2,
    drip_bytes: int = 1,
    huge_bytes: int = 256 << 20,
) -> Iterator[FaultyCamera]:
    """A started FaultyCamera on a free loopback port (see the module docstring), stopped on
    exit."""
    camera = FaultyCamera(
        frame, mode, drip_interval_s=drip_interval_s, drip_bytes=drip_bytes, huge_bytes=huge_bytes
    )
    with camera:
        yield camera
