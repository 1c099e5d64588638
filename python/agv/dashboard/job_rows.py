"""The dashboard's per-job results: one row per finished job (destination, drop point, placement
error, time, outcome), from what the robot saw or, in the simulation, from the job's report."""

from __future__ import annotations

from typing import Any


def robot_row(
    job: dict[str, Any], delivered: bool, reason: str, job_time_s: float
) -> dict[str, Any]:
    """The row of a job that just ended, as the robot knows it (no placement error: that needs
    the true drop point). `job` is the publisher's current job (number, destination, ...)."""
    return {
        "number": int(job["number"]),
        "destination": job.get("destination"),
        "drop_point_mm": job.get("drop_point_mm"),
        "placement_error_mm": None,
        "job_time_s": round(job_time_s, 1),
        "delivered": delivered,
        "outcome": "delivered" if delivered else f"failed: {reason}",
    }


def report_row(entry: dict[str, Any]) -> dict[str, Any]:
    """The row of a job from its report.json entry (JobReport.as_json: in the simulation with
    the placement error measured against the true drop point, and the truth's verdict)."""
    point = entry.get("drop_point_mm")
    error = entry.get("placement_error_mm")
    delivered = bool(entry["delivered"])
    return {
        "number": int(entry["index"]),
        "destination": entry.get("destination"),
        "drop_point_mm": None if point is None else [round(point["x"], 1), round(point["y"], 1)],
        "placement_error_mm": None if error is None else round(error, 1),
        "job_time_s": round(float(entry["job_time_s"]), 1),
        "delivered": delivered,
        "outcome": "delivered" if delivered else f"failed: {entry.get('reason', '')}",
    }
