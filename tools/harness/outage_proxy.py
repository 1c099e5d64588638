"""A loopback TCP front for a real server that is down for a while: it resets connections
(the port refuses), then answers 503 (the server is up but not ready), then relays to the
server. The outage runs on the wall clock, as a real server's restart would; each phase with
a positive length also lasts until one connection has seen it, so a client slowed down on a
loaded machine (asking later than the windows assume) still meets every phase."""

from __future__ import annotations

import contextlib
import json
import socket
import struct
import threading
import time
from collections.abc import Callable
from urllib.parse import urlsplit

UNAVAILABLE_BODY = json.dumps(
    {"error": {"code": "unavailable", "message": "edge server starting", "request_id": "proxy"}}
).encode()
UNAVAILABLE_ANSWER = (
    b"HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
    + f"Content-Length: {len(UNAVAILABLE_BODY)}\r\nConnection: close\r\n\r\n".encode()
    + UNAVAILABLE_BODY
)
RELAY_CHUNK_BYTES = 1 << 16


class OutageProxy:
    """Serves 127.0.0.1:<port>; for refuse_s after start() every connection is reset, until
    refuse_s + unavailable_s every request gets a JSON 503, afterwards bytes are relayed to
    upstream. A phase of positive length is not over before one connection got it (the
    first connection after its window then still gets it). `math.inf` keeps a phase for
    good; `recover()` ends the outage at once."""

    def __init__(
        self,
        upstream_url: str,
        refuse_s: float,
        unavailable_s: float = 0.0,
        wall_s: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (refuse_s >= 0.0 and unavailable_s >= 0.0):
            raise ValueError(f"outage phases {refuse_s}, {unavailable_s} s must be >= 0")
        parts = urlsplit(upstream_url)
        if parts.hostname is None or parts.port is None:
            raise ValueError(f"upstream URL {upstream_url!r} needs a host and a port")
        self._upstream = (parts.hostname, parts.port)
        self._refuse_s = refuse_s
        self._unavailable_s = unavailable_s
        self._wall_s = wall_s
        self._started_s = 0.0
        self._recovered = False
        self._listener: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self.counts = {"reset": 0, "unavailable": 0, "relay": 0}

    def start(self) -> str:
        """Listen on a free loopback port and start the outage clock; returns the base URL."""
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind(("127.0.0.1", 0))
        listener.listen(16)
        self._listener = listener
        self._started_s = self._wall_s()
        thread = threading.Thread(
            target=self._accept, args=(listener,), name="outage-proxy", daemon=True
        )
        thread.start()
        self._threads.append(thread)
        return f"http://127.0.0.1:{listener.getsockname()[1]}"

    def recover(self) -> None:
        """The server is back: relay from now on."""
        self._recovered = True

    def phase(self) -> str:
        """'reset', 'unavailable' or 'relay': what the next connection gets, by the time since
        start() and by which phases have been seen."""
        with self._lock:
            return self._phase()

    def _phase(self) -> str:
        if self._recovered:
            return "relay"
        elapsed_s = self._wall_s() - self._started_s
        if self._refuse_s > 0.0 and (elapsed_s < self._refuse_s or self.counts["reset"] == 0):
            return "reset"
        if self._unavailable_s > 0.0 and (
            elapsed_s < self._refuse_s + self._unavailable_s or self.counts["unavailable"] == 0
        ):
            return "unavailable"
        return "relay"

    def _take_phase(self) -> str:
        """The phase for a connection just accepted, counted (one step: the count decides)."""
        with self._lock:
            phase = self._phase()
            self.counts[phase] += 1
            return phase

    def close(self) -> None:
        """Stop listening (relays under way end with their connections)."""
        listener, self._listener = self._listener, None
        if listener is not None:
            with contextlib.suppress(OSError):
                listener.shutdown(socket.SHUT_RDWR)
            listener.close()
        for thread in self._threads:
            thread.join(timeout=2.0)

    def __enter__(self) -> OutageProxy:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def _accept(self, listener: socket.socket) -> None:
        while True:
            try:
                client, _ = listener.accept()
            except OSError:  # closed
                return
            phase = self._take_phase()
            if phase == "reset":
                with contextlib.suppress(OSError):
                    _reset(client)
            elif phase == "unavailable":
                _answer_503(client)
            else:
                threading.Thread(target=self._relay, args=(client,), daemon=True).start()

    def _relay(self, client: socket.socket) -> None:
        try:
            upstream = socket.create_connection(self._upstream, timeout=5.0)
        except OSError:
            with contextlib.suppress(OSError):
                _reset(client)
            return
        upstream.settimeout(None)  # a kept-alive connection may idle between requests
        back = threading.Thread(target=_pump, args=(upstream, client), daemon=True)
        back.start()
        _pump(client, upstream)
        back.join(timeout=30.0)
        for s in (client, upstream):
            s.close()


def _reset(client: socket.socket) -> None:
    """Close with a TCP reset (SO_LINGER 0): the client sees its connection refused/reset."""
    client.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    client.close()


def _answer_503(client: socket.socket) -> None:
    """Read the request head (briefly), answer the JSON 503 and close."""
    client.settimeout(2.0)
    head = b""
    with contextlib.suppress(OSError):
        while b"\r\n\r\n" not in head and len(head) < 65536:
            chunk = client.recv(4096)
            if not chunk:
                break
            head += chunk
        client.sendall(UNAVAILABLE_ANSWER)
    client.close()


def _pump(source: socket.socket, sink: socket.socket) -> None:
    """Copy bytes until the source closes, then half-close the sink."""
    with contextlib.suppress(OSError):
        while chunk := source.recv(RELAY_CHUNK_BYTES):
            sink.sendall(chunk)
    with contextlib.suppress(OSError):
        sink.shutdown(socket.SHUT_WR)
