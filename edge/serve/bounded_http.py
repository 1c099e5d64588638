"""A GET whose whole answer (headers and body) must arrive before a total deadline.

After the robot side's agv.edge_client.read_bounded: every receive waits at most the time left
(requests/urllib3 block until a whole chunk arrives, so a server dripping one byte per read
timeout escapes a deadline checked between chunks). Built on http.client so that every receive,
including those of the status line and headers, goes through the deadline; redirects are never
followed (a camera answering 3xx cannot send the edge server elsewhere).
"""

from __future__ import annotations

import base64
import contextlib
import http.client
import io
import ipaddress
import socket
import ssl
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar
from urllib.parse import unquote, urlsplit

CHUNK_BYTES = 1 << 14
T = TypeVar("T")


class DeadlinePassedError(TimeoutError):
    """The total deadline passed before the answer was complete."""


class BodyTooLargeError(Exception):
    """The body grew (or was declared) past the byte bound."""

    def __init__(self, size_bytes: int, declared: bool) -> None:
        super().__init__(f"{size_bytes} bytes")
        self.size_bytes = size_bytes
        self.declared = declared


class BodyIncompleteError(Exception):
    """The server closed the connection before the declared body arrived."""

    def __init__(self, received_bytes: int, declared_bytes: int | None) -> None:
        super().__init__(f"{received_bytes} of {declared_bytes} bytes")
        self.received_bytes = received_bytes
        self.declared_bytes = declared_bytes


@dataclass(frozen=True)
class Answer:
    """A whole HTTP answer: status, the headers that matter here, and the body."""

    status: int
    content_type: str  # media type only, lower case ("image/jpeg"); "" if absent
    content_encoding: str  # "" if absent
    body: bytes


class _Clock:
    """The deadline: how long the next receive may wait."""

    def __init__(self, deadline_s: float, read_timeout_s: float) -> None:
        self.deadline_s = deadline_s
        self.read_timeout_s = read_timeout_s

    def wait_s(self) -> float:
        """min(read timeout, time left); DeadlinePassedError when none is left."""
        left_s = self.deadline_s - time.monotonic()
        if left_s <= 0.0:
            raise DeadlinePassedError("total deadline passed")
        return min(self.read_timeout_s, left_s)

    def bounded(self, sock: socket.socket, operation: Callable[[], T]) -> T:
        """operation() on sock waiting at most wait_s(); a timeout cut short by the deadline
        is DeadlinePassedError, one of the full read timeout a plain TimeoutError."""
        wait_s = self.wait_s()
        sock.settimeout(wait_s)
        try:
            return operation()
        except TimeoutError as exc:
            if wait_s < self.read_timeout_s:
                raise DeadlinePassedError("total deadline passed") from exc
            raise


class _DeadlineReader(io.RawIOBase):
    """The socket's receive side, each receive bounded by the clock."""

    def __init__(self, sock: socket.socket, clock: _Clock) -> None:
        super().__init__()
        self._sock = sock
        self._clock = clock

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: memoryview) -> int:  # type: ignore[override]
        return self._clock.bounded(self._sock, lambda: self._sock.recv_into(buffer))


class _DeadlineSocket:
    """What http.client uses of a socket (sendall, makefile, close), bounded by the clock."""

    def __init__(self, sock: socket.socket, clock: _Clock) -> None:
        self._sock = sock
        self._clock = clock

    def sendall(self, data: bytes) -> None:
        self._clock.bounded(self._sock, lambda: self._sock.sendall(data))

    def makefile(self, mode: str = "rb", *_: object, **__: object) -> io.BufferedReader:
        if mode != "rb":
            raise ValueError(f"only 'rb' is supported, not {mode!r}")
        return io.BufferedReader(_DeadlineReader(self._sock, self._clock), CHUNK_BYTES)

    def close(self) -> None:
        """Nothing: http.client closes its socket while the body is still being read from it
        (a real socket counts its open files); bounded_get closes the real one at the end."""


def _connection(
    url: str, connect_timeout_s: float, clock: _Clock
) -> tuple[http.client.HTTPConnection, socket.socket, str, dict[str, str]]:
    """An open connection to url's host, its real socket, the request target and the extra
    headers."""
    parts = urlsplit(url)
    tls = parts.scheme == "https"
    cls = http.client.HTTPSConnection if tls else http.client.HTTPConnection
    host = parts.hostname or ""
    sock = _open_socket(host, parts.port or cls.default_port, tls, connect_timeout_s, clock)
    conn = cls(host, parts.port)
    conn.sock = _DeadlineSocket(sock, clock)
    headers = {"Accept": "image/jpeg, image/png", "Accept-Encoding": "identity"}
    if parts.username is not None:
        user_pass = f"{unquote(parts.username)}:{unquote(parts.password or '')}"
        headers["Authorization"] = "Basic " + base64.b64encode(user_pass.encode()).decode()
    target = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
    return conn, sock, target, headers


def _connect_wait_s(connect_timeout_s: float, clock: _Clock) -> float:
    """How long the name lookup or a connect may take: the connect timeout or the time left."""
    left_s = clock.deadline_s - time.monotonic()
    if left_s <= 0.0:
        raise DeadlinePassedError("total deadline passed")
    return min(connect_timeout_s, left_s)


def _open_socket(
    host: str, port: int, tls: bool, connect_timeout_s: float, clock: _Clock
) -> socket.socket:
    """A socket connected to host:port (TLS for https), the name lookup and each connect
    bounded by _connect_wait_s (socket.create_connection leaves the lookup unbounded)."""
    error: OSError = OSError(f"no address for {host!r}")
    for family, kind, proto, _, address in _resolve(host, port, connect_timeout_s, clock):
        sock = socket.socket(family, kind, proto)
        try:
            sock.settimeout(_connect_wait_s(connect_timeout_s, clock))
            sock.connect(address)
            if tls:
                return ssl.create_default_context().wrap_socket(sock, server_hostname=host)
            return sock
        except OSError as exc:
            sock.close()
            error = exc
    raise error


def _resolve(
    host: str, port: int, connect_timeout_s: float, clock: _Clock
) -> list[tuple[Any, ...]]:
    """getaddrinfo(host, port) within _connect_wait_s (in a thread: the resolver has no
    timeout of its own and a dead DNS server blocks it for many seconds)."""
    with contextlib.suppress(ValueError):
        ipaddress.ip_address(host)  # a literal: nothing to look up
        return socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_NUMERICHOST)
    wait_s = _connect_wait_s(connect_timeout_s, clock)
    found: list[Any] = []

    def lookup() -> None:
        try:
            found.append(socket.getaddrinfo(host, port, type=socket.SOCK_STREAM))
        except OSError as exc:
            found.append(exc)

    thread = threading.Thread(target=lookup, name="edge-name-lookup", daemon=True)
    thread.start()
    thread.join(wait_s)
    if not found:
        cut_by_deadline = wait_s < connect_timeout_s
        kind = DeadlinePassedError if cut_by_deadline else TimeoutError
        raise kind(f"name lookup of {host!r} took over {wait_s:.3g} s")
    if isinstance(found[0], OSError):
        raise found[0]
    return list(found[0])


def bounded_get(
    url: str, connect_timeout_s: float, read_timeout_s: float, total_s: float, max_bytes: int
) -> Answer:
    """GET url; raises TimeoutError (DeadlinePassedError: the total), BodyTooLargeError,
    BodyIncompleteError, http.client.HTTPException (not HTTP), OSError (unreachable).
    Redirects are not followed."""
    clock = _Clock(time.monotonic() + total_s, read_timeout_s)
    conn, sock, target, headers = _connection(url, connect_timeout_s, clock)
    try:
        conn.request("GET", target, headers=headers)
        answer = conn.getresponse()
        declared = answer.length  # None when chunked or close-delimited
        if declared is not None and declared > max_bytes:
            raise BodyTooLargeError(declared, declared=True)
        body = _read_body(answer, declared, max_bytes, clock)
        kind = (answer.getheader("Content-Type") or "").split(";")[0].strip().lower()
        encoding = (answer.getheader("Content-Encoding") or "").strip().lower()
        return Answer(answer.status, kind, encoding, body)
    finally:
        conn.close()
        sock.close()


def _read_body(
    answer: http.client.HTTPResponse, declared: int | None, max_bytes: int, clock: _Clock
) -> bytes:
    """The body, receive by receive, each bounded by the clock."""
    chunks: list[bytes] = []
    total = 0
    while True:
        clock.wait_s()  # DeadlinePassedError between receives too, even if each is quick
        try:
            chunk = answer.read1(CHUNK_BYTES)
        except http.client.IncompleteRead as exc:
            raise BodyIncompleteError(total + len(exc.partial), declared) from exc
        if not chunk:
            break
        total += len(chunk)
        if total > max_bytes:
            raise BodyTooLargeError(total, declared=False)
        chunks.append(chunk)
    if declared is not None and total < declared:
        raise BodyIncompleteError(total, declared)
    return b"".join(chunks)
