"""`python -m agv` end to end on loopback: sim world, camera server, real edge server, report."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from agv.__main__ import main
from agv.report import state_changes


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_one_job_end_to_end_places_the_object_within_10_mm(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["--jobs", "1", "--seed", "2", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0, out
    report = json.loads((tmp_path / "report.json").read_text())
    (job,) = report["jobs"]
    assert job["delivered"] is True
    assert job["destination"] == job["human_destination"]
    for key in ("drop_point_mm", "true_drop_point_mm", "placement_error_mm", "job_time_s"):
        assert job[key] is not None, key
    assert job["placement_error_mm"] <= 10.0
    assert 20.0 < job["job_time_s"] < 120.0  # simulated seconds
    assert (tmp_path / "paths.png").stat().st_size > 10_000
    assert (tmp_path / "placements.png").stat().st_size > 10_000
    # the table and the progress were printed, and every state change has its reason
    assert "delivered 1/1" in out and "job 1: the human lays a drop area" in out
    states = [change["to"] for change in job["state_changes"]]  # each job holds its own
    assert states[:4] == ["pick", "request_delivery", "follow_line", "junction"]
    assert states[-1] == "done"
    assert all(change["reason"] for change in job["state_changes"])
    assert "state_changes" not in report


def test_edge_server_down_aborts_the_job_safely_and_exits_non_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from agv.wiring import system

    started: list[system.CellSystem] = []

    def start_and_keep(*args: object, **kwargs: object) -> system.CellSystem:
        cell = real_start(*args, **kwargs)  # type: ignore[arg-type]
        started.append(cell)
        return cell

    real_start = system.start_system
    monkeypatch.setattr(system, "start_system", start_and_keep)
    edge = f"http://127.0.0.1:{closed_port()}"
    sets = ["edge.attempts=2", "edge.backoff_initial_s=0.01", "edge_wait.total_s=0.5",
            "edge_wait.retry_period_s=0.2"]  # fmt: skip
    args = ["--jobs", "2", "--edge", edge, "--out", str(tmp_path)]
    code = main(args + [a for s in sets for a in ("--set", s)])
    out = capsys.readouterr().out
    assert code == 1
    report = json.loads((tmp_path / "report.json").read_text())
    assert [job["delivered"] for job in report["jobs"]] == [False, False]  # the run went on
    reason = report["jobs"][0]["reason"]
    assert "after 2 attempts" in reason and "unreachable" in reason
    # asked at 0 s (0.3 s simulated latency), again 0.2 s later: 0.8 s, then past the 0.5 s wait
    assert "edge server unavailable for 0.8 s (2 requests, the robot waited at the source" in reason
    assert [job["state_changes"][-1]["to"] for job in report["jobs"]] == ["aborted", "aborted"]
    assert "FAILED after" in out and "edge server gave no delivery information" in out
    # ground truth: nothing placed, the robot standing at the source, wheels off
    (cell,) = started
    world = cell.world
    assert world is not None
    assert world.objects == []
    x_mm, y_mm, heading_rad = world.cell_map.source_pose()
    assert (world.pose.x_mm, world.pose.y_mm) == pytest.approx((x_mm, y_mm), abs=1.0)
    assert world.pose.heading_rad == pytest.approx(heading_rad, abs=0.01)
    assert world.wheel_commands == (0.0, 0.0)
    assert world.track_speeds_mm_s == pytest.approx((0.0, 0.0), abs=0.1)


def test_bad_configuration_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--set", "control.kp=fast", "--out", str(tmp_path)]) == 2
    assert "control.kp" in capsys.readouterr().err


def test_jetank_without_edge_url_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--robot", "jetank"]) == 2
    assert "needs --edge" in capsys.readouterr().err


def test_edge_server_that_cannot_be_launched_is_a_startup_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before: a failing Popen (no interpreter) escaped as a bare FileNotFoundError."""
    from agv.wiring import system

    missing = str(tmp_path / "no-python")
    monkeypatch.setattr(system.sys, "executable", missing)
    with pytest.raises(system.StartupError, match=f"could not start \\({missing}\\)"):
        system.start_edge_server("http://127.0.0.1:9", tmp_path / "edge.log", 1.0)


@pytest.mark.slow
def test_the_same_seeded_job_repeats_to_the_float(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before: the sim advanced by the edge request's wall-clock time (4.19 vs 4.22 mm)."""
    reports = []
    for run in ("a", "b"):
        out = tmp_path / run
        assert main(["--jobs", "1", "--seed", "3", "--out", str(out)]) == 0
        reports.append(json.loads((out / "report.json").read_text()))
    capsys.readouterr()
    first, second = reports
    (job,) = first["jobs"]
    assert job["delivered"] is True and job["placement_error_mm"] is not None
    assert first["jobs"] == second["jobs"]  # placement error and job time to the float
    assert state_changes(first) == state_changes(second)
    times = {c["to"]: c["t_s"] for c in reversed(state_changes(first))}  # first of each
    # the request took exactly the configured simulated edge latency (0.3 s)
    assert times["follow_line"] - times["request_delivery"] == pytest.approx(
        0.3, abs=1.5e-3
    )  # t_s rounded to ms


def test_a_run_that_raises_still_stops_the_dashboard(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before: the dashboard was closed only once run_sim had returned."""
    import requests

    from agv.wiring import run

    def broken_run(*_args: object, **_kwargs: object) -> None:
        raise RuntimeError("the run broke")

    monkeypatch.setattr(run, "run_sim", broken_run)
    args = ["--jobs", "1", "--out", str(tmp_path), "--dashboard", "--dashboard-port", "0"]
    with pytest.raises(RuntimeError, match="the run broke"):
        main([*args, "--dashboard-start"])
    out = capsys.readouterr().out
    url = out.split("agv: dashboard at ", 1)[1].split()[0]
    with pytest.raises(requests.ConnectionError):
        requests.get(url, timeout=1.0)
