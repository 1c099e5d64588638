"""A bounded load generator for the edge server, and the servers it runs against on loopback.

`served(...)` starts a server command (the edge server under gunicorn as the README runs it,
the camera server) as a child process and waits for its /healthz; `run_load(...)` sends
GET /v1/delivery from N client threads for a fixed time, each client at most one request per
`interval_s`, and returns every request's latency and outcome. Used by
tools/bench_reliability.py (60 s) and tests/python/test_edge_load.py (a short run).
"""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import psutil
import requests

REPO_ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A loopback port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Served:
    """A server child process and the URL it answers on."""

    url: str
    process: subprocess.Popen[bytes]
    log_path: Path

    def log_text(self) -> str:
        """What the server has written to stdout and stderr so far."""
        return self.log_path.read_text(errors="replace")

    def workers(self) -> list[psutil.Process]:
        """The processes serving requests: gunicorn's workers, or the process itself."""
        parent = psutil.Process(self.process.pid)
        return parent.children(recursive=True) or [parent]

    def worker_rss_mb(self) -> dict[int, float]:
        """Resident memory of each serving process (MB), by pid."""
        return {p.pid: p.memory_info().rss / 1e6 for p in self.workers()}


@contextmanager
def served(
    command: Sequence[str],
    port: int,
    env: dict[str, str] | None = None,
    workers: int = 1,
    start_timeout_s: float = 90.0,
) -> Iterator[Served]:
    """Run `command` (listening on 127.0.0.1:port) until the block ends; waits for /healthz
    and for `workers` serving processes. RuntimeError with its output if it does not start."""
    # the output goes to a file, not a pipe: a pipe nobody reads blocks a chatty server
    with tempfile.TemporaryDirectory(prefix="served_") as tmp:
        log_path = Path(tmp) / "server.log"
        with open(log_path, "wb") as log:
            process = subprocess.Popen(
                list(command),
                cwd=REPO_ROOT,
                env={**os.environ, **(env or {})},
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        server = Served(f"http://127.0.0.1:{port}", process, log_path)
        try:
            _wait_until_up(server, workers, start_timeout_s)
            yield server
        finally:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _wait_until_up(server: Served, workers: int, timeout_s: float) -> None:
    """Poll /healthz until it answers 200 and all workers exist."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            output = server.log_text()[-2000:]
            raise RuntimeError(f"server exited with {server.process.returncode}: {output}")
        try:
            up = requests.get(server.url + "/healthz", timeout=1.0).status_code == 200
        except requests.RequestException:
            up = False
        if up and len(server.workers()) >= workers:
            return
        time.sleep(0.2)
    raise RuntimeError(f"server at {server.url} did not come up within {timeout_s:.0f} s")


def gunicorn_command(port: int, workers: int) -> list[str]:
    """The edge server as the README runs it in production, on a loopback port."""
    return [
        sys.executable,
        "-m",
        "gunicorn",
        "-c",
        "python:edge.serve.gunicorn_conf",
        "--bind",
        f"127.0.0.1:{port}",
        "--workers",
        str(workers),
        "edge:create_app()",
    ]


def camera_command(port: int, image_path: Path) -> list[str]:
    """The camera server's file backend serving the images of a folder in turn."""
    return [
        sys.executable,
        "-m",
        "agv.camera",
        "--backend",
        "file",
        "--image",
        str(image_path),
        "--port",
        str(port),
    ]


def token_headers() -> dict[str, str]:
    """The edge server's token header, when $EDGE_API_TOKEN sets one (as the server reads it)."""
    token = os.environ.get("EDGE_API_TOKEN", "")
    return {"Authorization": f"Bearer {token}"} if token else {}


@dataclass(frozen=True)
class Sample:
    """One request: when it started (s since the run began), its latency and its outcome."""

    started_s: float
    latency_ms: float
    status: int  # 0: no HTTP answer
    code: str  # "" for a good answer, else the error code or the exception's name


@dataclass
class LoadReport:
    """Every request of a run, and its summary."""

    clients: int
    duration_s: float
    samples: list[Sample] = field(default_factory=list)

    @property
    def errors(self) -> int:
        """Requests without a good 200 answer."""
        return sum(1 for s in self.samples if s.code)

    @property
    def throughput_rps(self) -> float:
        """Requests answered per second."""
        return len(self.samples) / self.duration_s if self.duration_s > 0 else 0.0

    def latency_ms(self, q: float) -> float:
        """The q-th latency percentile (ms) over all requests."""
        values = [s.latency_ms for s in self.samples]
        return float(np.percentile(values, q)) if values else float("nan")

    def outcomes(self) -> dict[str, int]:
        """Count of requests by outcome ("ok" or the error code)."""
        return dict(Counter(s.code or "ok" for s in self.samples))


def one_request(
    session: requests.Session, url: str, timeout_s: float, headers: dict[str, str] | None = None
) -> tuple[int, str]:
    """GET url once: (status, "" if a good delivery answer else the error code); headers
    default to the token header of $EDGE_API_TOKEN."""
    try:
        answer = session.get(
            url, timeout=timeout_s, headers=token_headers() if headers is None else headers
        )
    except requests.RequestException as exc:
        return 0, exc.__class__.__name__
    try:
        body = answer.json()
    except ValueError:
        return answer.status_code, "not_json"
    if answer.status_code == 200 and isinstance(body, dict) and "drop_point_mm" in body:
        return 200, ""
    error = body.get("error", {}) if isinstance(body, dict) else {}
    return answer.status_code, str(error.get("code", "bad_answer"))


def run_load(
    url: str,
    clients: int,
    duration_s: float,
    interval_s: float = 0.0,
    timeout_s: float = 30.0,
    seed: int = 0,
    headers: dict[str, str] | None = None,
) -> LoadReport:
    """`clients` threads asking `url` until `duration_s` has passed; each client starts a
    request at most every `interval_s` (0: back to back), at a random phase so that the
    clients do not march in step. Requests in flight at the end are waited for."""
    report = LoadReport(clients, duration_s)
    lock = threading.Lock()
    started = time.monotonic()
    phases = random.Random(seed)
    offsets = [phases.uniform(0.0, interval_s) for _ in range(clients)]

    def client(offset_s: float) -> None:
        with requests.Session() as session:
            next_s = offset_s
            while True:
                now_s = time.monotonic() - started
                if now_s < next_s:
                    time.sleep(next_s - now_s)
                    now_s = next_s
                if now_s >= duration_s:
                    return
                t0 = time.monotonic()
                status, code = one_request(session, url, timeout_s, headers)
                sample = Sample(now_s, (time.monotonic() - t0) * 1e3, status, code)
                with lock:
                    report.samples.append(sample)
                # after a slow answer the next request starts at once, not in a catch-up burst
                next_s = max(next_s + interval_s, time.monotonic() - started)

    threads = [threading.Thread(target=client, args=(o,), daemon=True) for o in offsets]
    for t in threads:
        t.start()
    for t in threads:
        t.join(duration_s + timeout_s + 5.0)
    report.duration_s = max(duration_s, time.monotonic() - started)
    return report


def sequential_latency_ms(
    url: str, count: int, timeout_s: float = 30.0, headers: dict[str, str] | None = None
) -> list[float]:
    """Latencies of `count` requests sent one at a time (an idle server's single request)."""
    out = []
    with requests.Session() as session:
        for _ in range(count):
            t0 = time.monotonic()
            status, code = one_request(session, url, timeout_s, headers)
            if code:
                raise RuntimeError(f"single request failed: HTTP {status} {code}")
            out.append((time.monotonic() - t0) * 1e3)
    return out
