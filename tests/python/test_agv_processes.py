"""`python -m agv` never leaves its edge server behind: SIGTERM unwinds the run like Ctrl-C
(exit 143), and the edge server ends by itself when its parent is killed outright. The started
edge server also works in the map's layout (one source: the map)."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest
import requests

from agv.map import default_map_path

GONE_WITHIN_S = 8.0


def wait_for_line(process: subprocess.Popen[str], pattern: str, timeout_s: float) -> re.Match:
    """The first stdout line of process matching pattern (fail after timeout_s)."""
    assert process.stdout is not None
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        seen.append(line)
        found = re.search(pattern, line)
        if found:
            return found
    raise AssertionError(f"no line matching {pattern!r} in {''.join(seen)!r}")


def gone(pid: int, timeout_s: float) -> bool:
    """True once pid no longer runs (a zombie counts as gone) within timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


@pytest.fixture
def long_run(
    tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[tuple[subprocess.Popen[str], str, list[int]]]:
    """python -m agv on a 260 mm map with many jobs (and the options given as an indirect
    parameter), once its edge server is up (with the dashboard: once it waits for Start): (the
    process, the edge server's URL, the pids of its children)."""
    extra = list(getattr(request, "param", []))
    map_260 = tmp_path / "m260.yaml"
    map_260.write_text(
        default_map_path().read_text().replace("marker_spacing_mm: 280", "marker_spacing_mm: 260")
    )
    command = [sys.executable, "-m", "agv", "--jobs", "1000", "--map", str(map_260)]
    process = subprocess.Popen(
        [*command, "--out", str(tmp_path / "out"), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    try:
        edge_url = wait_for_line(process, r"edge server (http://\S+)", 120.0).group(1)
        if "--dashboard" in extra:
            wait_for_line(process, r"press Start on the page", 60.0)
        children = [p.pid for p in psutil.Process(process.pid).children(recursive=True)]
        yield process, edge_url, children
    finally:
        for pid in [process.pid, *children]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        process.wait(timeout=10)
        assert process.stdout is not None
        process.stdout.close()


@pytest.mark.slow
def test_sigterm_ends_the_run_and_its_edge_server(
    long_run: tuple[subprocess.Popen[str], str, list[int]],
) -> None:
    process, edge_url, children = long_run
    assert children, "the run started no edge server process"
    layout = requests.get(f"{edge_url}/healthz", timeout=5).json()["layout"]
    assert layout == {
        "marker_spacing_mm": 260.0,
        "marker_columns": 5,
        "marker_radius_mm": 15.0,
        "destinations": 4,
    }
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=20) == 143
    assert all(gone(pid, GONE_WITHIN_S) for pid in children)


@pytest.mark.slow
@pytest.mark.parametrize("long_run", [["--dashboard", "--dashboard-port", "0"]], indirect=True)
def test_sigterm_while_the_dashboard_waits_for_start_ends_everything(
    long_run: tuple[subprocess.Popen[str], str, list[int]],
) -> None:
    process, _, children = long_run
    assert children
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=20) == 143
    assert all(gone(pid, GONE_WITHIN_S) for pid in children)


@pytest.mark.slow
def test_a_killed_run_leaves_no_edge_server(
    long_run: tuple[subprocess.Popen[str], str, list[int]],
) -> None:
    process, _, children = long_run
    assert children
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    assert all(gone(pid, GONE_WITHIN_S) for pid in children)
