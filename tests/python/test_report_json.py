"""report.json: one entry per job, each with its own state changes (time, from, to, reason)."""

from __future__ import annotations

import json
from pathlib import Path

from agv.map import default_map_path, load_map
from agv.mission.states import MissionState, Transition
from agv.report import JobReport, state_changes, write_report


def job(index: int, delivered: bool, reason: str = "") -> JobReport:
    return JobReport(
        index=index, destination=index, human_destination=index, drop_point_mm=(100.0, 150.0),
        true_drop_point_mm=(101.0, 150.0), true_radius_mm=40.0, placed_mm=(102.0, 151.0),
        placement_error_mm=1.41, edge_error_mm=1.0, delivered=delivered, reason=reason,
        job_time_s=50.0, tracking_rms_mm=1.2, creep_mm=0.0,
    )  # fmt: skip


TRANSITIONS = [
    Transition(0.0, 1, MissionState.IDLE, MissionState.PICK, "at the source"),
    Transition(0.5, 1, MissionState.PICK, MissionState.REQUEST, "object held"),
    Transition(50.0, 1, MissionState.REQUEST, MissionState.DONE, "back at the source"),
    Transition(50.0, 2, MissionState.DONE, MissionState.PICK, "at the source"),
    Transition(51.2345, 2, MissionState.PICK, MissionState.ABORTED, "stopped by the operator"),
]


def test_each_job_holds_its_own_state_changes(tmp_path: Path) -> None:
    """Before: every state change sat in one top-level list, not in its job's entry."""
    jobs = [job(1, True), job(2, False, "stopped by the operator")]
    write_report(tmp_path, jobs, load_map(default_map_path()), {"seed": 1}, TRANSITIONS)
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report) == {"run", "jobs"}
    first, second = report["jobs"]
    assert [c["to"] for c in first["state_changes"]] == ["pick", "request_delivery", "done"]
    assert second["state_changes"] == [
        {"t_s": 50.0, "from": "done", "to": "pick", "reason": "at the source"},
        {"t_s": 51.234, "from": "pick", "to": "aborted", "reason": "stopped by the operator"},
    ]
    assert first["placement_error_mm"] == 1.41 and second["reason"] == "stopped by the operator"


def test_state_changes_flattens_a_loaded_report_in_order(tmp_path: Path) -> None:
    write_report(tmp_path, [job(1, True), job(2, True)], load_map(default_map_path()), {}, [])
    empty = json.loads((tmp_path / "report.json").read_text())
    assert [j["state_changes"] for j in empty["jobs"]] == [[], []]
    write_report(tmp_path, [job(1, True), job(2, False)], load_map(default_map_path()), {},
                 TRANSITIONS)  # fmt: skip
    flat = state_changes(json.loads((tmp_path / "report.json").read_text()))
    assert [(c["job"], c["to"]) for c in flat] == [
        (1, "pick"), (1, "request_delivery"), (1, "done"), (2, "pick"), (2, "aborted"),
    ]  # fmt: skip
