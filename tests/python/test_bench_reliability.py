"""tools/bench_reliability.py keeps its promise: the fault table and the one-line JSON with
the keys the issue names, on a small subset of faults (the whole run is a benchmark)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[2] / "tools" / "bench_reliability.py"


def run_tool(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(TOOL), *args], capture_output=True, text=True, timeout=240
    )


@pytest.mark.slow
def test_a_camera_fault_and_a_robot_fault_end_in_the_table_and_the_json() -> None:
    done = run_tool("--no-load", "--faults", "edge_camera_html,tape_gap_short", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    totals = json.loads(done.stdout.strip().splitlines()[-1])
    assert (totals["faults_total"], totals["faults_safe"]) == (2, 2)
    outcomes = {row["name"]: row["outcome"] for row in totals["faults"]}
    assert outcomes == {"edge_camera_html": "recovered", "tape_gap_short": "recovered"}
    assert "edge_camera_html" in done.stdout
    assert "safe (recovered or safe stop): 2 of 2" in done.stdout


def test_the_exit_status_says_whether_everything_was_safe() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_reliability", TOOL)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.all_safe({"errors": 0, "faults_total": 3, "faults_safe": 3})
    assert not bench.all_safe({"errors": 1, "faults_total": 3, "faults_safe": 3})
    assert not bench.all_safe({"errors": 0, "faults_total": 3, "faults_safe": 2})
    row = bench.judge_camera_fault("html", (502, "camera_not_an_image"), (422, "x"), 0.1, True)
    assert row["outcome"] == "failed" and row["checks"]["expected_error"] is False
    slow = bench.judge_camera_fault(
        "drip", (504, "camera_timeout"), (504, "camera_timeout"), 9.0, True
    )
    assert slow["outcome"] == "failed" and slow["checks"]["within_timeout"] is False


def test_an_unknown_fault_is_refused_by_name() -> None:
    done = run_tool("--faults", "edge_camera_html,no_such_fault")
    assert done.returncode == 2
    assert "unknown faults ['no_such_fault']" in done.stderr
