"""A finished job as the report shows it, from what the robot itself knows (no ground truth)."""

from __future__ import annotations

from agv.mission.job import JobResult
from agv.report import JobReport


def robot_report(result: JobResult) -> JobReport:
    """The job's report row without ground truth: on hardware the whole row, in the sim the row
    the simulated session completes with the truth."""
    fix = result.placement_fix
    return JobReport(
        index=result.index,
        destination=result.destination,
        human_destination=None,
        drop_point_mm=result.drop_point_mm,
        true_drop_point_mm=None,
        true_radius_mm=None,
        placed_mm=None,
        placement_error_mm=None,
        edge_error_mm=None,
        delivered=result.delivered,
        reason=result.reason,
        job_time_s=result.job_time_s,
        tracking_rms_mm=None,
        creep_mm=result.creep_mm,
        dr_path_mm=[(x, y) for _, x, y in result.path_mm],
        visual_fix_residual_mm=fix.residual_mm if fix else None,
        visual_fix_correction_mm=fix.correction_mm if fix else None,
    )
