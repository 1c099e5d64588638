"""The whole system on one machine: sim world, camera server (thread) and edge server (process).

Each piece talks real HTTP on a free loopback port; `start_system()` waits for every /healthz
and `CellSystem.close()` tears everything down, also after a failure half-way.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import requests

from agv.sim.config import SimConfig
from agv.sim.world import SimWorld
from agv.wiring.layout import layout_environment, map_layout

HEALTH_POLL_S = 0.1


class StartupError(RuntimeError):
    """A part of the system did not start; the message says which and why."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_healthy(
    url: str, timeout_s: float, alive: Callable[[], str | None] = lambda: None
) -> None:
    """Poll GET url until it answers 200; StartupError after timeout_s or if alive() complains."""
    deadline = time.monotonic() + timeout_s
    last = "no answer"
    while time.monotonic() < deadline:
        problem = alive()
        if problem is not None:
            raise StartupError(problem)
        try:
            answer = requests.get(url, timeout=1.0)
            if answer.status_code == 200:
                return
            last = f"HTTP {answer.status_code}"
        except requests.RequestException as error:
            last = error.__class__.__name__
        time.sleep(HEALTH_POLL_S)
    raise StartupError(f"{url} not healthy after {timeout_s:.0f} s ({last})")


@dataclass
class CellSystem:
    """The running pieces and how to stop them."""

    world: SimWorld | None
    camera_url: str
    edge_url: str
    edge_log: Path | None = None
    _stops: list[Callable[[], Any]] = field(default_factory=list)

    def close(self) -> None:
        """Stop everything that was started, newest first."""
        while self._stops:
            # one piece failing to stop must not leave the others running
            with contextlib.suppress(Exception):
                self._stops.pop()()

    def __enter__(self) -> CellSystem:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


def start_camera_server(world: SimWorld) -> tuple[str, Callable[[], Any]]:
    """Serve the world's remote camera over HTTP in a thread; returns (base URL, stop)."""
    from agv.camera import start_sim_camera_server

    server = start_sim_camera_server(world, host="127.0.0.1", port=0)
    return server.url, server.stop


def start_edge_server(
    camera_url: str, log_path: Path, timeout_s: float, environment: dict[str, str] | None = None
) -> tuple[str, Callable[[], None]]:
    """`python -m edge` as a subprocess on a free port, which ends when this process does
    (child_guard; on Linux when the calling thread does, so call it from the main thread),
    with these extra variables (the map's layout); returns (base URL, stop)."""
    port = free_port()
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log = log_path.open("wb")
    env = dict(os.environ, PYTHONUNBUFFERED="1", **(environment or {}))
    guard = [sys.executable, "-m", "agv.wiring.child_guard", str(os.getpid())]
    command = [*guard, "edge", "--host", "127.0.0.1", "--port", str(port)]
    command += ["--camera", camera_url]
    try:
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env)
    except OSError as error:
        log.close()
        raise StartupError(f"edge server could not start ({command[0]}): {error}") from error
    url = f"http://127.0.0.1:{port}"

    def alive() -> str | None:
        if process.poll() is None:
            return None
        log.flush()
        lines = log_path.read_text(errors="replace").strip().splitlines() or ["(no output)"]
        return (
            f"edge server exited with code {process.returncode}: {lines[-1].strip()} "
            f"(its log: {log_path})"
        )

    def stop() -> None:
        stop_process(process)
        log.close()

    try:
        wait_healthy(f"{url}/healthz", timeout_s, alive)
    except StartupError:
        stop()
        raise
    return url, stop


def stop_process(process: subprocess.Popen[bytes]) -> None:
    """Terminate a child process we started (then kill it if it does not stop)."""
    if process.poll() is not None:
        return
    process.terminate()
    try:
        process.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=5.0)


def start_system(
    map_path: str | None,
    seed: int,
    sim_config: SimConfig,
    out_dir: Path,
    camera_url: str = "",
    edge_url: str = "",
    edge_timeout_s: float = 60.0,
) -> CellSystem:
    """Start the sim world and, unless given by URL, the camera server and the edge server."""
    world = SimWorld(map_path or None, seed=seed, config=sim_config)
    system = CellSystem(world, camera_url, edge_url)
    try:
        if not camera_url:
            system.camera_url, stop_camera = start_camera_server(world)
            system._stops.append(stop_camera)
            wait_healthy(f"{system.camera_url}/healthz", 10.0)
            # the first full-resolution frame builds the renderer's maps: not during a job
            requests.get(f"{system.camera_url}/capture", timeout=30.0)
        if not edge_url:
            system.edge_log = out_dir / "edge-server.log"
            layout = layout_environment(map_layout(world.cell_map))
            system.edge_url, stop_edge = start_edge_server(
                system.camera_url, system.edge_log, edge_timeout_s, layout
            )
            system._stops.append(stop_edge)
    except BaseException:
        system.close()
        raise
    return system
