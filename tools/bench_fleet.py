"""Benchmark the fleet: 1, 2, 4 and 8 robots over the same seeded jobs on the default and the
loop map, each run a `python -m agv.fleet` of its own (simulated cell, edge server, Mosquitto,
master control). Prints a table; with --json the last line is one JSON object with `runs[]`
(robots, map, jobs, delivered_rate, jobs_per_hour in simulated time, min_separation_mm,
collisions, deadlocks, schema_errors, messages_per_s, realtime_factor), `skipped[]` (runs a
map cannot hold, with the reason) and `throughput_scaling_4_over_1` (loop map).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from agv.fleet.cell import FleetSizeError, start_poses
from agv.map import default_map_path, load_map, loop_map_path

MAPS = {"default": default_map_path, "loop": loop_map_path}
FIELDS = (
    "robots", "map", "jobs", "delivered_rate", "jobs_per_hour", "min_separation_mm",
    "collisions", "deadlocks", "schema_errors", "messages_per_s", "realtime_factor",
)  # fmt: skip
EXTRA = ("makespan_s", "sim_s", "wall_s", "edge_requests")


def run_one(robots: int, map_name: str, jobs: int, seed: int, timeout_s: float) -> dict[str, Any]:
    """One fleet run in a process of its own; its summary (and the exit code)."""
    with tempfile.TemporaryDirectory(prefix="bench-fleet-") as out:
        command = [sys.executable, "-m", "agv.fleet", "--robots", str(robots)]
        command += ["--jobs", str(jobs), "--map", map_name, "--seed", str(seed), "--out", out]
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s)
        report_path = Path(out) / "report.json"
        if not report_path.exists():
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
            raise RuntimeError(f"{robots} robots on {map_name}: exit {done.returncode} {tail}")
        summary = json.loads(report_path.read_text())["summary"]
    row = {k: summary[k] for k in FIELDS if k in summary}
    row |= {k: summary[k] for k in EXTRA if k in summary}
    return row | {"robots": robots, "map": map_name, "jobs": jobs, "exit": done.returncode}


def room_for(robots: int, map_name: str) -> str:
    """Why the map cannot hold the robots ('' when it can)."""
    try:
        start_poses(load_map(MAPS[map_name]()), robots)
    except FleetSizeError as err:
        return str(err)
    return ""


def scaling(runs: list[dict[str, Any]], map_name: str, over: int, base: int) -> float | None:
    """jobs_per_hour with `over` robots divided by that with `base` on the map."""
    by = {r["robots"]: r["jobs_per_hour"] for r in runs if r["map"] == map_name}
    if not by.get(base) or over not in by:
        return None
    return round(by[over] / by[base], 2)


def print_table(runs: list[dict[str, Any]], skipped: list[dict[str, Any]]) -> None:
    """The runs as a text table, skipped runs with their reason."""
    head = (
        f"{'map':<8} {'robots':>6} {'jobs':>4} {'deliv':>5} {'jobs/h':>7} {'min sep mm':>10} "
        f"{'coll':>4} {'dead':>4} {'schema':>6} {'msg/s':>6} {'x real':>6}"
    )
    print(head)
    for r in runs:
        print(
            f"{r['map']:<8} {r['robots']:>6} {r['jobs']:>4} {r['delivered_rate']:>5.2f} "
            f"{r['jobs_per_hour']:>7.1f} {_num(r['min_separation_mm']):>10} "
            f"{r['collisions']:>4} {r['deadlocks']:>4} {r['schema_errors']:>6} "
            f"{r['messages_per_s']:>6.1f} {r['realtime_factor']:>6.2f}"
        )
    for s in skipped:
        print(f"{s['map']:<8} {s['robots']:>6} skipped: {s['reason']}")


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def main() -> None:
    """Run the benchmark and print the table (and JSON with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="1,2,4,8", help="comma-separated robot counts")
    parser.add_argument("--maps", default="default,loop", help="comma-separated maps")
    parser.add_argument("--jobs", type=int, default=12, help="jobs per run (the same seeded ones)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout-s", type=float, default=1800.0, help="wall seconds per run")
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    args = parser.parse_args()
    runs: list[dict[str, Any]] = []
    skipped: list[dict[str, Any]] = []
    for map_name in args.maps.split(","):
        for robots in (int(n) for n in args.robots.split(",")):
            reason = room_for(robots, map_name)
            if reason:
                skipped.append({"robots": robots, "map": map_name, "reason": reason})
                continue
            runs.append(run_one(robots, map_name, args.jobs, args.seed, args.timeout_s))
            print(f"# {map_name}, {robots} robots: done", file=sys.stderr, flush=True)
    print_table(runs, skipped)
    result = {
        "runs": runs,
        "skipped": skipped,
        "throughput_scaling_4_over_1": scaling(runs, "loop", 4, 1),
        "throughput_scaling_4_over_1_default": scaling(runs, "default", 4, 1),
    }
    print(f"throughput scaling 4 over 1 (loop map): {result['throughput_scaling_4_over_1']}")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
