"""tools/bench_fleet.py: a map too small for the robots is skipped with the reason, the JSON's
last line has runs[] with every field and the loop map's 4-over-1 throughput scaling."""

from __future__ import annotations

import json
import sys
from typing import Any

import bench_fleet
import pytest


def fake_run(robots: int, map_name: str, jobs: int, seed: int, timeout_s: float) -> dict[str, Any]:
    """A run's summary without running it: throughput grows with the robots."""
    return {
        "robots": robots, "map": map_name, "jobs": jobs, "delivered_rate": 1.0,
        "jobs_per_hour": 40.0 * robots ** 0.75, "min_separation_mm": 30.0, "collisions": 0,
        "deadlocks": 0, "schema_errors": 0, "messages_per_s": 5.0 * robots,
        "realtime_factor": 4.0 / robots, "exit": 0,
    }  # fmt: skip


def test_the_default_map_skips_eight_robots_with_the_reason() -> None:
    assert bench_fleet.room_for(4, "default") == ""
    assert "at most 4 robots" in bench_fleet.room_for(8, "default")
    assert bench_fleet.room_for(8, "loop") == ""


def test_the_json_has_every_run_and_the_loop_scaling(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(bench_fleet, "run_one", fake_run)
    monkeypatch.setattr(sys, "argv", ["bench_fleet.py", "--json", "--jobs", "6"])
    bench_fleet.main()
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads(lines[-1])
    assert [(r["map"], r["robots"]) for r in result["runs"]] == [
        ("default", 1), ("default", 2), ("default", 4),
        ("loop", 1), ("loop", 2), ("loop", 4), ("loop", 8),
    ]  # fmt: skip
    assert all(set(bench_fleet.FIELDS) <= set(r) for r in result["runs"])
    assert result["skipped"] == [
        {"robots": 8, "map": "default", "reason": bench_fleet.room_for(8, "default")}
    ]
    assert result["throughput_scaling_4_over_1"] == pytest.approx(4**0.75, abs=0.01)
    assert any("skipped: robots=8" in line for line in lines)
