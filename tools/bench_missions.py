"""Benchmark of whole delivery missions in the simulated cell.

Random jobs over several seeds, with lighting changes before every job and track slip, each
seed on its own sim world, camera server and real edge server (python -m edge) on loopback.
With --lighting hard the jobs run under every named light condition (agv.sim.light_conditions:
the harsh room's effects and the earlier ones) and under the changing light, --jobs each.
Prints a table; with --json its last line is one JSON object with the totals (and with
--lighting, under conditions.<name>, each condition's).
Targets: >= 98 % delivered, placement error median <= 8 mm, >= 20x real time; with --lighting:
100 % delivered and placement p95 <= 6 mm under every condition.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from agv.config import AgvConfig, apply_overrides
from agv.sim.light_conditions import CONDITIONS, EARLIER, HARSH
from agv.wiring.run import RunOutcome, run_sim, sim_config_for
from agv.wiring.system import start_system


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=50, help="jobs in total (default 50)")
    p.add_argument("--seeds", type=int, default=5, help="seeds the jobs are spread over")
    p.add_argument("--first-seed", type=int, default=100)
    p.add_argument("--no-slip", action="store_true", help="tracks do not slip")
    p.add_argument("--no-lighting", action="store_true", help="keep one lighting per seed")
    p.add_argument("--map", default="", help="cell map (default: the shipped default)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument(
        "--lighting",
        default="",
        help="hard: every light condition, --jobs each; or a comma list of them "
        f"({', '.join([CHANGING, *CONDITIONS])})",
    )
    p.add_argument("--json", action="store_true", help="print the totals as JSON last")
    return p.parse_args(argv)


def run_seed(config: AgvConfig, seed: int, jobs: int, out_dir: Path) -> RunOutcome:
    """One seed: its own system on loopback, `jobs` jobs."""
    config = apply_overrides(config, [f"run.seed={seed}", f"run.jobs={jobs}"])
    config = sim_config_for(config)
    with start_system(config.run.map_path or None, seed, config.sim, out_dir) as system:
        assert system.world is not None
        return run_sim(config, system.world, system.edge_url, lambda _m: None)


CHANGING = "changing"  # the default run's light: a new random lighting before every job
HARD = (*HARSH, *EARLIER, CHANGING)
PLACEMENT_KEYS = (
    "jobs", "delivered_rate", "placement_error_mm_median", "placement_error_mm_p95",
    "placement_error_mm_max",
)  # fmt: skip


def conditions_of(lighting: str) -> list[str]:
    """The conditions --lighting names (hard: all of them); ValueError for an unknown one."""
    if not lighting:
        return []
    names = list(HARD) if lighting == "hard" else [n.strip() for n in lighting.split(",")]
    unknown = [n for n in names if n != CHANGING and n not in CONDITIONS]
    if unknown:
        raise ValueError(f"unknown light conditions {unknown} (known: {', '.join(HARD)})")
    return names


def condition_overrides(name: str) -> list[str]:
    """The overrides that run the jobs under one condition."""
    if name == CHANGING:
        return ["run.lighting_changes=true", "sim.light_condition="]
    return ["run.lighting_changes=false", f"sim.light_condition={name}"]


def run_seeds(config: AgvConfig, args: argparse.Namespace, tmp: Path, label: str) -> list[Any]:
    """--jobs jobs spread over --seeds seeds under one configuration."""
    per_seed = [args.jobs // args.seeds + (i < args.jobs % args.seeds) for i in range(args.seeds)]
    outcomes: list[tuple[int, RunOutcome]] = []
    for i, jobs in enumerate(per_seed):
        seed = args.first_seed + i
        started = time.perf_counter()
        outcome = run_seed(config, seed, jobs, tmp / f"{label}-seed{seed}")
        outcomes.append((seed, outcome))
        done = sum(j.delivered for j in outcome.jobs)
        print(f"{label} seed {seed}: {done}/{len(outcome.jobs)} delivered "
              f"({time.perf_counter() - started:.0f} s)", flush=True)  # fmt: skip
    return outcomes


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; 0 when the targets are met."""
    args = parse_args(argv)
    overrides = [
        f"run.slip={'false' if args.no_slip else 'true'}",
        f"run.lighting_changes={'false' if args.no_lighting else 'true'}",
        f"run.map_path={args.map}",
        *args.set,
    ]
    config = apply_overrides(AgvConfig(), overrides)
    names = conditions_of(args.lighting)
    by_condition: dict[str, list[tuple[int, RunOutcome]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if not names:
            by_condition["all"] = run_seeds(config, args, Path(tmp), "run")
        for name in names:
            cfg = apply_overrides(config, condition_overrides(name))
            by_condition[name] = run_seeds(cfg, args, Path(tmp), name)
    outcomes = [o for runs in by_condition.values() for o in runs]
    totals = summarize(outcomes)
    print_table(outcomes, totals)
    if names:
        totals["conditions"] = {n: condition_figures(runs) for n, runs in by_condition.items()}
        print_conditions(totals["conditions"])
    if args.json:
        print(json.dumps(_no_nan(totals)))
    ok = (
        totals["delivered_rate"] >= 0.98
        and totals["placement_error_mm_median"] <= 8.0
        and totals["realtime_factor"] >= 20.0
    )
    if names:
        ok = ok and all(
            c["delivered_rate"] == 1.0 and c["placement_error_mm_p95"] <= 6.0
            for c in totals["conditions"].values()
        )
    return 0 if ok else 1


def condition_figures(outcomes: list[tuple[int, RunOutcome]]) -> dict[str, Any]:
    """One condition's placement figures (and the visual fix's residual, tracking, speed)."""
    figures = summarize(outcomes)
    keep = (*PLACEMENT_KEYS, "tracking_rms_mm_median", "realtime_factor", "fix_residual_mm_p95")
    return {k: figures[k] for k in keep}


def print_conditions(conditions: dict[str, dict[str, Any]]) -> None:
    """Per condition: delivered, placement median / p95 / max against the targets."""
    print(f"\n{'condition':<16} {'jobs':>5} {'deliv %':>8} {'med mm':>7} {'p95 mm':>7} "
          f"{'max mm':>7} {'fix res':>8}  target: 100 %, p95 <= 6 mm")  # fmt: skip
    for name, c in conditions.items():
        print(f"{name:<16} {c['jobs']:>5} {100 * c['delivered_rate']:>8.1f} "
              f"{c['placement_error_mm_median']:>7.2f} {c['placement_error_mm_p95']:>7.2f} "
              f"{c['placement_error_mm_max']:>7.2f} {c['fix_residual_mm_p95']:>8.3f}")  # fmt: skip


def summarize(outcomes: list[tuple[int, RunOutcome]]) -> dict[str, Any]:
    """The benchmark's totals over every job."""
    jobs = [j for _, o in outcomes for j in o.jobs]
    errors = [
        j.placement_error_mm for j in jobs if j.delivered and j.placement_error_mm is not None
    ]
    latencies = [s for _, o in outcomes for s in o.runner.loop_stats.latencies_s]
    residuals = [r for _, o in outcomes for j in o.jobs if (r := j.visual_fix_residual_mm)]
    sim_s = sum(o.sim_time_s for _, o in outcomes)
    wall_s = sum(o.wall_time_s for _, o in outcomes)
    return {
        "jobs": len(jobs),
        "delivered": sum(j.delivered for j in jobs),
        "delivered_rate": sum(j.delivered for j in jobs) / max(len(jobs), 1),
        "placement_error_mm_median": _pct(errors, 50),
        "placement_error_mm_p95": _pct(errors, 95),
        "placement_error_mm_max": max(errors) if errors else math.nan,
        "edge_error_mm_median": _pct([j.edge_error_mm for j in jobs if j.edge_error_mm], 50),
        "job_time_s_mean": float(np.mean([j.job_time_s for j in jobs])) if jobs else math.nan,
        "tracking_rms_mm_median": _pct([j.tracking_rms_mm for j in jobs if j.tracking_rms_mm], 50),
        "fix_residual_mm_p95": _pct(residuals, 95),
        "sim_time_s": sim_s,
        "wall_time_s": wall_s,
        "realtime_factor": sim_s / max(wall_s, 1e-9),
        "loop_latency_ms_p50": _pct(latencies, 50) * 1e3,
        "loop_latency_ms_p99": _pct(latencies, 99) * 1e3,
        "loop_missed_deadlines": sum(o.runner.loop_stats.missed_deadlines for _, o in outcomes),
        "failures": [f"seed {s} job {j.index}: {j.reason}" for s, o in outcomes for j in o.jobs
                     if not j.delivered],
    }  # fmt: skip


def _no_nan(value: Any) -> Any:
    """The value with every NaN (a figure over no jobs) as None, so the line is strict JSON."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    return value


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else math.nan


def print_table(outcomes: list[tuple[int, RunOutcome]], totals: dict[str, Any]) -> None:
    """Per seed, then the totals against the targets."""
    print(f"\n{'seed':>5} {'jobs':>5} {'deliv':>6} {'err med mm':>11} {'err p95 mm':>11} "
          f"{'job s':>7} {'x real':>7}")  # fmt: skip
    for seed, o in outcomes:
        errs = [j.placement_error_mm for j in o.jobs if j.delivered and j.placement_error_mm]
        print(f"{seed:>5} {len(o.jobs):>5} {sum(j.delivered for j in o.jobs):>6} "
              f"{_pct(errs, 50):>11.2f} {_pct(errs, 95):>11.2f} "
              f"{np.mean([j.job_time_s for j in o.jobs]):>7.1f} "
              f"{o.sim_time_s / o.wall_time_s:>7.1f}")  # fmt: skip
    t = totals
    rows = [
        ("jobs delivered", f"{100 * t['delivered_rate']:.1f} % ({t['delivered']}/{t['jobs']})",
         ">= 98 %"),
        ("placement error median", f"{t['placement_error_mm_median']:.2f} mm", "<= 8 mm"),
        ("placement error p95", f"{t['placement_error_mm_p95']:.2f} mm", ""),
        ("placement error max", f"{t['placement_error_mm_max']:.2f} mm", ""),
        ("edge drop point error median", f"{t['edge_error_mm_median']:.2f} mm", ""),
        ("path tracking RMS median", f"{t['tracking_rms_mm_median']:.2f} mm", ""),
        ("mean job time (simulated)", f"{t['job_time_s_mean']:.1f} s", ""),
        ("simulation speed", f"{t['realtime_factor']:.1f}x real time", ">= 20x"),
        ("control loop latency p50 / p99",
         f"{t['loop_latency_ms_p50']:.2f} / {t['loop_latency_ms_p99']:.2f} ms", "< 33 ms"),
        ("missed deadlines", f"{t['loop_missed_deadlines']}", ""),
    ]  # fmt: skip
    print(f"\n{'quantity':<32} {'measured':<28} target")
    for name, value, target in rows:
        print(f"{name:<32} {value:<28} {target}")
    for failure in t["failures"]:
        print(f"failed: {failure}")


if __name__ == "__main__":
    sys.exit(main())
