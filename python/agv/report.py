"""The end-of-run report: one row per job (JobReport), the table, report.json and PNG figures
(matplotlib, Agg backend)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agv.map import CellMap


@dataclass
class JobReport:
    """One job as the table and report.json show it."""

    index: int
    destination: int | None
    human_destination: int | None
    drop_point_mm: tuple[float, float] | None
    true_drop_point_mm: tuple[float, float] | None
    true_radius_mm: float | None
    placed_mm: tuple[float, float] | None
    placement_error_mm: float | None
    edge_error_mm: float | None
    delivered: bool
    reason: str
    job_time_s: float
    tracking_rms_mm: float | None
    creep_mm: float
    true_path_mm: list[tuple[float, float]] = field(default_factory=list, repr=False)
    true_area_mm: list[tuple[float, float]] = field(default_factory=list, repr=False)
    dr_path_mm: list[tuple[float, float]] = field(default_factory=list, repr=False)
    # the visual fix the placement used: its edge-fit residual, how far it moved the odometry
    visual_fix_residual_mm: float | None = None
    visual_fix_correction_mm: float | None = None

    def as_json(self) -> dict[str, Any]:
        """The report.json entry (paths left out: they go into the figures)."""
        return {
            "index": self.index,
            "destination": self.destination,
            "human_destination": self.human_destination,
            "drop_point_mm": _xy(self.drop_point_mm),
            "true_drop_point_mm": _xy(self.true_drop_point_mm),
            "true_radius_mm": _round(self.true_radius_mm),
            "placed_mm": _xy(self.placed_mm),
            "placement_error_mm": _round(self.placement_error_mm),
            "edge_error_mm": _round(self.edge_error_mm),
            "delivered": self.delivered,
            "reason": self.reason,
            "job_time_s": round(self.job_time_s, 2),
            "tracking_rms_mm": _round(self.tracking_rms_mm),
            "creep_mm": round(self.creep_mm, 1),
            "visual_fix_residual_mm": _round(self.visual_fix_residual_mm),
            "visual_fix_correction_mm": _round(self.visual_fix_correction_mm),
        }


def _xy(point: tuple[float, float] | None) -> dict[str, float] | None:
    return None if point is None else {"x": round(point[0], 2), "y": round(point[1], 2)}


def _round(value: float | None) -> float | None:
    return None if value is None else round(value, 2)


def job_table(jobs: Sequence[JobReport]) -> str:
    """One row per job: destination, edge vs true drop point, placement error, time, RMS."""
    header = (
        f"{'job':>3}  {'dest':>4}  {'edge drop point mm':>18}  {'true drop point mm':>18}  "
        f"{'place err mm':>12}  {'job s':>6}  {'track rms mm':>12}  result"
    )
    lines = [header, "-" * len(header)]
    for job in jobs:
        lines.append(
            f"{job.index:>3}  {_text(job.destination):>4}  {_point(job.drop_point_mm):>18}  "
            f"{_point(job.true_drop_point_mm):>18}  {_number(job.placement_error_mm):>12}  "
            f"{job.job_time_s:>6.1f}  {_number(job.tracking_rms_mm):>12}  "
            f"{'delivered' if job.delivered else 'FAILED: ' + job.reason}"
        )
    return "\n".join(lines)


def _text(value: object) -> str:
    return "-" if value is None else str(value)


def _point(point: tuple[float, float] | None) -> str:
    return "-" if point is None else f"({point[0]:.1f}, {point[1]:.1f})"


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def summary(jobs: Sequence[JobReport], loop: dict[str, float]) -> dict[str, Any]:
    """Totals over the jobs."""
    errors = [
        j.placement_error_mm for j in jobs if j.delivered and j.placement_error_mm is not None
    ]
    return {
        "jobs": len(jobs),
        "delivered": sum(j.delivered for j in jobs),
        "placement_error_mm_median": float(np.median(errors)) if errors else None,
        "placement_error_mm_max": float(np.max(errors)) if errors else None,
        "job_time_s_mean": float(np.mean([j.job_time_s for j in jobs])) if jobs else None,
        **loop,
    }


def write_report(
    out_dir: Path,
    jobs: Sequence[JobReport],
    cell_map: CellMap,
    run: dict[str, Any],
    transitions: Sequence[Any],
) -> list[Path]:
    """Write report.json and the figures into out_dir; returns the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    changes = _changes_by_job(transitions)
    body = {
        "run": run,
        "jobs": [j.as_json() | {"state_changes": changes.get(j.index, [])} for j in jobs],
    }
    files = [out_dir / "report.json"]
    files[0].write_text(json.dumps(body, indent=2))
    files.append(plot_paths(out_dir / "paths.png", jobs, cell_map))
    files.append(plot_placements(out_dir / "placements.png", jobs, cell_map))
    return files


def _changes_by_job(transitions: Sequence[Any]) -> dict[int, list[dict[str, Any]]]:
    """Each job's state changes (time on the robot's clock, from, to, reason), in order."""
    changes: dict[int, list[dict[str, Any]]] = {}
    for t in transitions:
        changes.setdefault(t.job, []).append(
            {"t_s": round(t.t_s, 3), "from": str(t.source), "to": str(t.target), "reason": t.reason}
        )
    return changes


def state_changes(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Every state change of a loaded report.json, in order, each with its job's index."""
    return [
        {"job": job["index"], **change} for job in report["jobs"] for change in job["state_changes"]
    ]


def _axes(figsize: tuple[float, float]) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    return fig, ax


def _draw_map(ax: Any, cell_map: CellMap) -> None:
    """Tape, squares and markers in the cell frame, y pointing down as the remote camera sees."""
    for edge in cell_map.edges:
        pts = edge.points_mm
        ax.plot(pts[:, 0], pts[:, 1], color="0.15", linewidth=3, solid_capstyle="butt", zorder=1)
    for k in cell_map.destinations:
        x0, y0, x1, y1 = cell_map.square_mm(k).bounds
        ax.add_patch(_rectangle(x0, y0, x1 - x0, y1 - y0))
        ax.text(0.5 * (x0 + x1), y1 + 25, f"destination {k}", ha="center", va="top", fontsize=8)
    markers = cell_map.markers_mm()
    ax.scatter(markers[:, 0], markers[:, 1], marker="+", color="k", s=60, zorder=3)
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.set_xlabel("x (mm, cell frame)")
    ax.set_ylabel("y (mm)")


def _rectangle(x: float, y: float, w: float, h: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, fill=False, edgecolor="0.5", linestyle="--", zorder=0)


def plot_paths(path: Path, jobs: Sequence[JobReport], cell_map: CellMap) -> Path:
    """The path driven in each job (true track centre) over the map."""
    fig, ax = _axes((10, 6))
    _draw_map(ax, cell_map)
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for job in jobs:
        path_mm = job.true_path_mm or job.dr_path_mm
        if path_mm:
            pts = np.asarray(path_mm)
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                color=colours[(job.index - 1) % len(colours)],
                linewidth=1,
                label=f"job {job.index} -> {_text(job.destination)}",
                zorder=2,
            )
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Path driven over the map (true pose in the sim, dead reckoning on hardware)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    _close(fig)
    return path


def plot_placements(path: Path, jobs: Sequence[JobReport], cell_map: CellMap) -> Path:
    """Each destination: true drop point and circle, the edge's point, the placed object."""
    fig, ax = _axes((10, 3.6))
    _draw_map(ax, cell_map)
    for job in jobs:
        if job.true_area_mm:
            ring = np.asarray(job.true_area_mm)
            ax.fill(ring[:, 0], ring[:, 1], color="0.35", alpha=0.35, zorder=2)
        if job.true_drop_point_mm is not None and job.true_radius_mm is not None:
            tx, ty = job.true_drop_point_mm
            ax.add_patch(_circle(tx, ty, job.true_radius_mm))
            ax.scatter([tx], [ty], marker="x", color="tab:green", s=40, zorder=4)
        if job.drop_point_mm is not None:
            ax.scatter(
                *job.drop_point_mm,
                marker="o",
                facecolors="none",
                edgecolors="tab:blue",
                s=40,
                zorder=4,
            )
        if job.placed_mm is not None:
            ax.scatter(*job.placed_mm, marker="s", color="tab:red", s=20, zorder=5)
            ax.annotate(
                f"{job.index}: {job.placement_error_mm:.1f} mm",
                job.placed_mm,
                textcoords="offset points",
                xytext=(6, -8),
                fontsize=7,
            )
    ax.set_xlim(-40, 4 * cell_map.marker_spacing_mm + 40)
    ax.set_ylim(cell_map.marker_spacing_mm + 60, -60)
    ax.set_title(
        "Placements: grey drop area, x true drop point and inscribed circle, o edge server, "
        "■ object"
    )
    fig.savefig(path, dpi=110, bbox_inches="tight")
    _close(fig)
    return path


def _circle(x: float, y: float, r: float) -> Any:
    from matplotlib.patches import Circle

    return Circle((x, y), r, fill=False, edgecolor="tab:green", linewidth=0.8, zorder=3)


def _close(fig: Any) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def percentile(values: Sequence[float], q: float) -> float:
    """A percentile, NaN for no values."""
    return float(np.percentile(np.asarray(values), q)) if len(values) else math.nan
