"""`python -m agv.fleet`: where the robots start, the one-line refusals (exit 2), and three
simulated robots delivering every job on the default and the loop map, with the report and the
picture of the paths."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from agv.fleet.__main__ import main
from agv.fleet.cell import FleetSizeError, dead_ends, start_poses
from agv.map import default_map_path, load_map, loop_map_path

DEFAULT = load_map(default_map_path())
LOOP = load_map(loop_map_path())


def test_robots_start_at_the_source_then_parking_spurs_then_terminals() -> None:
    assert [p.node for p in start_poses(LOOP, 6)] == ["S", "P1", "P2", "P3", "P4", "T1"]
    assert [p.node for p in start_poses(DEFAULT, 3)] == ["S", "T1", "T2"]


def test_each_robot_faces_out_of_its_spur() -> None:
    for pose in start_poses(LOOP, 8):
        neighbour = LOOP.edges_at(pose.node)[0].other(pose.node)
        nx, ny = LOOP.nodes[neighbour]
        toward = math.atan2(ny - pose.y_mm, nx - pose.x_mm)
        assert abs(math.remainder(toward - pose.heading_rad, math.tau)) < 0.05, pose


def test_a_map_needs_a_free_dead_end_beyond_the_robots() -> None:
    assert len(dead_ends(DEFAULT)) == 5 and len(dead_ends(LOOP)) == 9
    assert len(start_poses(DEFAULT, 4)) == 4
    with pytest.raises(FleetSizeError, match="robots=5.*5 dead ends.*at most 4"):
        start_poses(DEFAULT, 5)
    with pytest.raises(FleetSizeError, match="robots=9.*at most 8"):
        start_poses(LOOP, 9)


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--robots", "5"], "--robots: robots=5: the map 'default' has 5 dead ends"),
        (["--robots", "0"], "--robots 0: at least 1"),
        (["--jobs", "0"], "--jobs 0: at least 1"),
        (["--broker", "http://127.0.0.1:1883"], "--broker: "),
        (["--map", "no-such-map.yaml"], "--map no-such-map.yaml: "),
    ],
)
def test_bad_options_are_one_line_and_exit_2(
    argv: list[str], says: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--out", str(tmp_path / "out")])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"agv.fleet: {says}"), err
    assert not (tmp_path / "out").exists()  # nothing was started


SUMMARY_FIELDS = {
    "delivered_rate", "jobs_per_hour", "min_separation_mm", "collisions", "deadlocks",
    "schema_errors", "messages_per_s", "realtime_factor",
}  # fmt: skip
JOB_FIELDS = {
    "robot", "destination", "drop_point_mm", "true_drop_point_mm", "placement_error_mm",
    "assigned_s", "delivered_s",
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("map_name", ["default", "loop"])
def test_three_robots_deliver_every_job(map_name: str, tmp_path: Path) -> None:
    out = tmp_path / "report"
    command = [sys.executable, "-m", "agv.fleet", "--robots", "3", "--jobs", "3"]
    command += ["--map", map_name, "--seed", "1", "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert done.stdout.splitlines()[1].startswith("broker: mqtt://127.0.0.1:")
    assert sum("delivered to destination" in line for line in done.stdout.splitlines()) == 3
    report = json.loads((out / "report.json").read_text())
    summary = report["summary"]
    assert set(summary) >= SUMMARY_FIELDS and summary["delivered_rate"] == 1.0
    assert summary["collisions"] == 0 and summary["deadlocks"] == 0
    assert summary["schema_errors"] == 0 and summary["min_separation_mm"] > 0.0
    assert summary["realtime_factor"] > 0.0 and summary["messages_per_s"] > 0.0
    for job in report["jobs"]:
        assert set(job) >= JOB_FIELDS and job["status"] == "delivered"
        assert job["placement_error_mm"] < 25.0  # the object lies near the true drop point
        assert job["delivered_s"] > job["assigned_s"] >= 0.0
    assert [r["serial"] for r in report["robots"]] == ["agv-1", "agv-2", "agv-3"]
    assert sum(r["jobs"] for r in report["robots"]) == 3
    assert sum(r["distance_mm"] > 500.0 for r in report["robots"]) >= 2  # work was shared
    picture = out / "fleet_paths.png"
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and picture.stat().st_size > 10_000
