"""The fleet run's report: report.json (per job, per robot, the summary), the table printed at
the end, and the picture of the paths driven by each robot over the map."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from agv.fleet.master import JobStatus
from agv.fleet.session import FleetRun
from agv.map import CellMap
from agv.report import _axes, _close, _draw_map

COLOURS = [
    "tab:blue", "tab:orange", "tab:green", "tab:red",
    "tab:purple", "tab:brown", "tab:pink", "tab:olive",
]  # fmt: skip


def _xy(point: tuple[float, float] | None) -> list[float] | None:
    return None if point is None else [round(float(point[0]), 1), round(float(point[1]), 1)]


def _r(value: float | None, digits: int = 1) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), digits)


def placed_point(run: FleetRun, robot: str, drop_mm: tuple[float, float] | None) -> Any:
    """Where the robot's object landed for the drop at this point (its nearest noted drop)."""
    if drop_mm is None:
        return None
    fleet_robot = next((r for r in run.robots if r.serial == robot), None)
    drops = [d for d in (fleet_robot.vehicle.drops if fleet_robot else []) if d[0] and d[1]]
    if not drops:
        return None
    point, placed = min(drops, key=lambda d: math.dist(d[0] or (0, 0), drop_mm))
    return placed if point is not None and math.dist(point, drop_mm) < 1.0 else None


def job_entries(run: FleetRun) -> list[dict[str, Any]]:
    """Per job: robot, destination, drop point, true drop point, placement error, times (sim s)."""
    t0 = run.master.started_s
    out = []
    for job in run.master.jobs:
        truth = run.edge.truth_for(job.drop_point_mm)
        true_mm = None if truth is None else truth.drop_point_mm
        delivered = job.status is JobStatus.DELIVERED
        placed = placed_point(run, job.robot, job.drop_point_mm) if delivered else None
        out.append(
            {
                "index": job.index,
                "status": job.status.value,
                "robot": job.robot,
                "destination": job.destination,
                "drop_point_mm": _xy(job.drop_point_mm),
                "true_drop_point_mm": _xy(true_mm),
                "placed_mm": _xy(placed),
                "placement_error_mm": _r(math.dist(placed, true_mm))
                if placed and true_mm
                else None,
                "edge_error_mm": _r(math.dist(job.drop_point_mm, true_mm))
                if job.drop_point_mm and true_mm
                else None,
                "assigned_s": _r(job.assigned_s - t0, 2) if job.robot else None,
                "delivered_s": _r(job.delivered_s - t0, 2) if delivered else None,
                "attempts": job.attempts,
                "reason": job.reason if not delivered else "",
            }
        )
    return out


def robot_entries(run: FleetRun) -> list[dict[str, Any]]:
    """Per robot: start node, distance driven (simulator's truth), jobs delivered, waits."""
    out = []
    for robot in run.robots:
        view = run.master.robots[robot.serial]
        jobs = [
            j.index
            for j in run.master.jobs
            if j.robot == robot.serial and j.status is JobStatus.DELIVERED
        ]
        out.append(
            {
                "serial": robot.serial,
                "start": robot.start.node,
                "distance_mm": _r(robot.track.distance_mm),
                "jobs": len(jobs),
                "job_indices": jobs,
                "waits": view.waits,
                "states": view.states,
            }
        )
    return out


def summary(run: FleetRun) -> dict[str, Any]:
    """The run's figures: delivery rate, throughput, separation, collisions, messages, speed."""
    jobs = run.master.jobs
    delivered = [j for j in jobs if j.status is JobStatus.DELIVERED]
    last_s = max((j.delivered_s - run.master.started_s for j in delivered), default=0.0)
    messages = run.link.received + run.link.sent
    return {
        "robots": len(run.robots),
        "map": run.world.cell_map.name,
        "jobs": len(jobs),
        "delivered": len(delivered),
        "delivered_rate": round(len(delivered) / max(len(jobs), 1), 3),
        "jobs_per_hour": round(3600.0 * len(delivered) / last_s, 1) if last_s > 0 else 0.0,
        "makespan_s": round(last_s, 1),
        "min_separation_mm": _r(run.world.closest_approach_mm),
        "collisions": len(run.world.contacts),
        "contacts": [
            [round(t_s - run.master.started_s, 2), run.robots[i].serial, run.robots[j].serial]
            for t_s, i, j in run.world.contacts
        ],
        "deadlocks": run.master.deadlocks,
        "schema_errors": len(run.link.invalid),
        "messages": messages,
        "messages_per_s": round(messages / run.wall_s, 1) if run.wall_s > 0 else 0.0,
        "sim_s": round(run.sim_s, 1),
        "wall_s": round(run.wall_s, 1),
        "realtime_factor": round(run.sim_s / run.wall_s, 2) if run.wall_s > 0 else 0.0,
        "edge_requests": run.edge.requests,
        "edge_refusals": run.edge.refusals,
    }


def fleet_report(run: FleetRun) -> dict[str, Any]:
    """The whole report as plain data."""
    return {
        "broker": run.broker_url,
        "seed": run.options.seed,
        "jobs": job_entries(run),
        "robots": robot_entries(run),
        "summary": summary(run),
    }


def write_fleet_report(run: FleetRun, report: dict[str, Any]) -> tuple[Path, Path]:
    """report.json and fleet_paths.png in the run's folder; their paths."""
    out = run.options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "report.json"
    json_path.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    tracks = {r.serial: r.track.path_mm for r in run.robots}
    picture = plot_fleet_paths(out / "fleet_paths.png", tracks, run.world.cell_map)
    return json_path, picture


def plot_fleet_paths(
    path: Path, tracks: dict[str, list[tuple[float, float]]], cell_map: CellMap, dpi: int = 90
) -> Path:
    """The true path of each robot over the map, a colour per robot, its start marked."""
    fig, ax = _axes((9, 6))
    _draw_map(ax, cell_map)
    for i, (serial, points) in enumerate(tracks.items()):
        if not points:
            continue
        pts = np.asarray(points)
        colour = COLOURS[i % len(COLOURS)]
        ax.plot(pts[:, 0], pts[:, 1], color=colour, linewidth=1.2, label=serial, zorder=2)
        ax.scatter(pts[:1, 0], pts[:1, 1], color=colour, marker="o", s=30, zorder=4)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    ax.set_title("Paths driven by each robot (simulator's truth; o: start)")
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    _close(fig)
    return path


def table(report: dict[str, Any]) -> str:
    """The jobs and the robots as text tables, then the summary line."""
    lines = [f"{'job':>4} {'robot':<7} {'dest':>4} {'status':<9} {'error mm':>8} {'done s':>7}"]
    for j in report["jobs"]:
        err = "-" if j["placement_error_mm"] is None else f"{j['placement_error_mm']:.1f}"
        done = "-" if j["delivered_s"] is None else f"{j['delivered_s']:.1f}"
        dest = "-" if j["destination"] is None else str(j["destination"])
        lines.append(
            f"{j['index']:>4} {j['robot'] or '-':<7} {dest:>4} {j['status']:<9} {err:>8} {done:>7}"
        )
    lines.append(f"{'robot':<7} {'start':<5} {'jobs':>4} {'distance m':>10} {'waits':>5}")
    for r in report["robots"]:
        lines.append(
            f"{r['serial']:<7} {r['start']:<5} {r['jobs']:>4} "
            f"{r['distance_mm'] / 1000:>10.2f} {r['waits']:>5}"
        )
    s = report["summary"]
    lines.append(
        f"delivered {s['delivered']}/{s['jobs']}, {s['jobs_per_hour']} jobs/h (sim), "
        f"min separation {s['min_separation_mm']} mm, collisions {s['collisions']}, "
        f"deadlocks {s['deadlocks']}, schema errors {s['schema_errors']}, "
        f"{s['messages_per_s']} msg/s, {s['realtime_factor']}x real time"
    )
    return "\n".join(lines)
