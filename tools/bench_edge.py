"""Benchmark the edge server on rendered remote-camera scenes against the simulator's truth.

Each scene (3280 x 2464 by default) has random drop areas, lighting, camera pose jitter and lens
distortion. One full request per scene (JPEG bytes -> JSON, POST /v1/delivery through the Flask
app, the shipped model) is timed by stage. Reports markers found, marker centre error (px), drop
point error and clearance deficit (mm: median, p95, max), destination chosen correctly, latency.
Prints a table; with --json the last line is one JSON object.

With --conditions (all, or names such as shadow_bands,greyscale) each scene is sent under each
condition of tools/harness/conditions.py (colour casts, exposure, shadows, glare, blur, noise,
JPEG, widths, the camera on the other side, a covered marker) over real HTTP to the edge app
served on loopback; one table row per condition, and with --json one object last with the
numbers per condition (conditions.<name>) and overall (the rules: harness/condition_scores.py).
Usage: python tools/bench_edge.py [--scenes 100] [--seed 1000] [--json] [--warmup 2]
       python tools/bench_edge.py --conditions all [--scenes 20] [--threshold 0.7] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from typing import Any

import numpy as np
import requests
from harness.condition_scores import deficit_mm, score_condition, summarize_conditions
from harness.conditions import ConditionError, make_condition, parse_conditions
from harness.loopback import served
from tqdm import tqdm

from agv.sim.remote_scene import RemoteScene, render_remote_scene
from edge import create_app
from edge.config import EdgeConfig


def _pct(values: list[float], q: float) -> float:
    """The q-th percentile (nan for no values)."""
    return float(np.percentile(values, q)) if values else float("nan")


def score_scene(scene: RemoteScene, body: dict[str, Any], status: int, object_radius_mm: float):
    """Per-scene measurements from one response."""
    out: dict[str, Any] = {
        "seed": scene.seed,
        "status": status,
        "drop_mm": [],
        "deficit_mm": [],
        "areas": [],
    }
    expected = min(
        (k for k, a in scene.areas.items() if a.radius_mm >= object_radius_mm), default=None
    )
    if status != 200:
        out.update(
            all_found=False,
            marker_px=[],
            destination_ok=False,
            missed=sorted(scene.areas),
            error=body.get("error", {}).get("code"),
        )
        return out
    pts = np.array([p if p is not None else [np.nan, np.nan] for p in body["markers_px"]], float)
    recovered = set(body.get("markers_recovered", []))
    found = [i for i in range(10) if i not in recovered and np.isfinite(pts[i]).all()]
    out["all_found"] = len(found) == 10
    out["marker_px"] = list(np.linalg.norm(pts[found] - scene.markers_px[found], axis=1))
    got = {c["destination"]: c for c in body["candidates"]}
    for k in scene.areas:
        if k in got:
            x, y = got[k]["drop_point_mm"]["x"], got[k]["drop_point_mm"]["y"]
            tx, ty = scene.areas[k].drop_point_mm
            err, deficit = float(np.hypot(x - tx, y - ty)), deficit_mm(scene.areas[k], x, y)
            out["drop_mm"].append(err)
            out["deficit_mm"].append(deficit)
            out["areas"].append(
                {
                    "destination": k,
                    "kind": scene.areas[k].kind,
                    "drop_error_mm": round(err, 2),
                    "deficit_mm": round(deficit, 2),
                    "radius_mm": round(got[k]["radius_mm"], 2),
                    "true_radius_mm": round(scene.areas[k].radius_mm, 2),
                }
            )
    out["missed"] = sorted(set(scene.areas) - set(got))
    out["spurious"] = sorted(set(got) - set(scene.areas))
    out["destination_ok"] = body["destination"] == expected and not out["spurious"]
    out["timings_ms"] = body["timings_ms"]
    return out


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Render the scenes, run one request each, aggregate."""
    app = create_app({"TESTING": True})
    client = app.test_client()
    object_radius_mm = app.extensions["edge"].cfg.object_radius_mm
    rows, wall_ms, cpu_ms = [], [], []
    warm = render_remote_scene(args.seed - 1)
    for _ in range(args.warmup):
        client.post("/v1/delivery", data=warm.jpeg, content_type="image/jpeg")
    for i in tqdm(range(args.scenes), desc="scenes", disable=args.quiet):
        scene = render_remote_scene(args.seed + i)
        best = (float("inf"), 0.0)
        for _ in range(args.repeat):  # best of N: other jobs on the machine only add time
            t0, c0 = time.perf_counter(), time.process_time()
            r = client.post("/v1/delivery", data=scene.jpeg, content_type="image/jpeg")
            body = r.get_json()
            took = ((time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3)
            best = min(best, took)
        wall_ms.append(best[0])
        cpu_ms.append(best[1])
        rows.append(score_scene(scene, body, r.status_code, object_radius_mm))
    summary = summarize(rows, wall_ms)
    summary["request_cpu_ms_median"] = statistics.median(cpu_ms)  # all threads: robust to load
    summary["load_average_1min"] = os.getloadavg()[0]
    return summary


def summarize(rows: list[dict[str, Any]], wall_ms: list[float]) -> dict[str, Any]:
    """The benchmark's numbers."""
    marker = [e for r in rows for e in r["marker_px"]]
    drop = [e for r in rows for e in r["drop_mm"]]
    deficit = [e for r in rows for e in r["deficit_mm"]]
    stages: dict[str, list[float]] = {}
    for r in rows:
        for k, v in r.get("timings_ms", {}).items():
            stages.setdefault(k, []).append(v)
    failures = [
        {k: r.get(k) for k in ("seed", "status", "error", "missed", "spurious", "all_found")}
        | {"bad_areas": [a for a in r["areas"] if a["drop_error_mm"] > 4.0]}
        | {"marker_error_px_max": round(float(max(r["marker_px"], default=0.0)), 2)}
        for r in rows
        if r["status"] != 200
        or not r["all_found"]
        or r["missed"]
        or r.get("spurious")
        or not r["destination_ok"]
        or max(r["drop_mm"], default=0) > 4.0
        or max(r["marker_px"], default=0) > 1.5
    ]
    return {
        "scenes": len(rows),
        "areas": sum(len(r["drop_mm"]) + len(r["missed"]) for r in rows),
        "areas_missed": sum(len(r["missed"]) for r in rows),
        "markers_all_found_rate": float(np.mean([r["all_found"] for r in rows])),
        "marker_error_px_median": _pct(marker, 50),
        "marker_error_px_p95": _pct(marker, 95),
        "marker_error_px_max": max(marker, default=float("nan")),
        "drop_error_mm_median": _pct(drop, 50),
        "drop_error_mm_p95": _pct(drop, 95),
        "drop_error_mm_max": max(drop, default=float("nan")),
        "clearance_deficit_mm_median": _pct(deficit, 50),
        "clearance_deficit_mm_p95": _pct(deficit, 95),
        "destination_correct_rate": float(np.mean([r["destination_ok"] for r in rows])),
        "request_ms_median": statistics.median(wall_ms),
        "request_ms_p95": _pct(wall_ms, 95),
        "stage_ms_median": {k: round(statistics.median(v), 1) for k, v in stages.items()},
        "failures": failures,
    }


def print_table(s: dict[str, Any]) -> None:
    """Human-readable table."""
    print(f"{'metric':34s} {'value':>10s}  target")
    lines = [
        ("scenes", s["scenes"], ""),
        ("drop areas (missed)", f"{s['areas']} ({s['areas_missed']})", ""),
        ("markers all found rate", f"{s['markers_all_found_rate']:.3f}", "1.000"),
        (
            "marker error px median / p95",
            f"{s['marker_error_px_median']:.2f} / {s['marker_error_px_p95']:.2f}",
            "",
        ),
        ("marker error px max", f"{s['marker_error_px_max']:.2f}", "<= 1.5"),
        ("drop error mm median", f"{s['drop_error_mm_median']:.2f}", "<= 1.5"),
        ("drop error mm p95", f"{s['drop_error_mm_p95']:.2f}", "<= 4"),
        ("drop error mm max", f"{s['drop_error_mm_max']:.2f}", ""),
        (
            "clearance deficit mm median / p95",
            f"{s['clearance_deficit_mm_median']:.2f} / {s['clearance_deficit_mm_p95']:.2f}",
            "",
        ),
        ("destination correct rate", f"{s['destination_correct_rate']:.3f}", "1.000"),
        (
            "request ms median / p95",
            f"{s['request_ms_median']:.0f} / {s['request_ms_p95']:.0f}",
            "< 300",
        ),
    ]
    for name, value, target in lines:
        print(f"{name:34s} {value!s:>10s}  {target}")
    print("stage medians (ms): " + ", ".join(f"{k}={v}" for k, v in s["stage_ms_median"].items()))
    for f in s["failures"]:
        print(f"  scene {f}")


CONDITION_SCENES = 20  # per condition: 440 requests, about 16 s CPU per scene for all 22


def post_timed(
    session: requests.Session, url: str, jpeg: bytes, repeat: int
) -> tuple[int, dict[str, Any], float]:
    """POST the JPEG (best wall time of `repeat`): status, JSON body, milliseconds."""
    best = math.inf
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        r = session.post(url, data=jpeg, headers={"Content-Type": "image/jpeg"}, timeout=120)
        body = r.json()
        best = min(best, (time.perf_counter() - t0) * 1e3)
    return r.status_code, body, best


def run_conditions(args: argparse.Namespace) -> dict[str, Any]:
    """Every scene under every named condition, one request each over HTTP; the summary."""
    # every request a full marker search: consecutive conditions of one seed share the marker
    # positions, so the warm path would measure the re-check, not the detector
    app = create_app({"TESTING": True, "warm_markers": False})
    names: list[str] = args.condition_names
    rows: list[dict[str, Any]] = []
    skipped: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    with served(app) as base_url, requests.Session() as session:
        url = f"{base_url}/v1/delivery"
        warm = render_remote_scene(args.seed - 1)
        for _ in range(args.warmup):
            session.post(url, data=warm.jpeg, headers={"Content-Type": "image/jpeg"}, timeout=120)
        bar = tqdm(total=args.scenes * len(names), desc="conditions", disable=args.quiet)
        for i in range(args.scenes):
            seed = args.seed + i
            base = render_remote_scene(seed)
            for name in names:
                bar.set_postfix_str(f"seed {seed} {name}", refresh=False)
                try:
                    scene = make_condition(name, seed, base)
                except ConditionError as exc:  # counted and shown: never silently dropped
                    skipped.append({"condition": name, "seed": seed, "reason": str(exc)})
                    bar.update()
                    continue
                status, body, ms = post_timed(session, url, scene.jpeg, args.repeat)
                rows.append(score_condition(scene, status, body, ms))
                bar.update()
        bar.close()
    report = summarize_conditions(rows, names, args.threshold)
    report.update(
        scenes_per_condition=args.scenes,
        seed=args.seed,
        skipped=skipped,
        wall_s=round(time.perf_counter() - t_start, 1),
        load_average_1min=os.getloadavg()[0],
    )
    return report


def _num(value: float | None, fmt: str) -> str:
    """A number, or a dash for none."""
    return "-" if value is None else format(value, fmt)


def print_conditions_table(report: dict[str, Any]) -> None:
    """One row per condition, then the pooled row."""
    head = (
        f"{'condition':22s} {'n':>3s} {'markers':>7s} {'drop mm med':>11s} {'p95':>7s} "
        f"{'wrong':>5s} {'>=thr':>5s} {'refused':>7s} {'ms med/p95':>11s}  errors"
    )
    print(head)
    entries = [*report["conditions"].items(), ("overall", report["overall"])]
    for name, c in entries:
        ms = f"{_num(c['request_ms_median'], '.0f')}/{_num(c['request_ms_p95'], '.0f')}"
        errors = ", ".join(f"{k} {v}" for k, v in sorted(c["errors"].items()))
        print(
            f"{name:22s} {c['scenes']:3d} {c['markers_all_found_rate']:7.2f} "
            f"{_num(c['drop_error_mm_median'], '.2f'):>11s} "
            f"{_num(c['drop_error_mm_p95'], '.2f'):>7s} "
            f"{c['wrong_answers']:5d} {c['wrong_but_confident']:5d} "
            f"{c['refused_rate']:7.2f} {ms:>11s}  {errors}"
        )
    print(
        f"threshold {report['threshold']}; overall ms are the nominal condition's; "
        f"{len(report['skipped'])} scenes skipped; {report['wall_s']} s"
    )
    for s in report["skipped"]:
        print(f"  skipped {s}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument(
        "--scenes",
        type=int,
        default=None,
        help=f"scenes (default 100; with --conditions {CONDITION_SCENES} per condition)",
    )
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--repeat", type=int, default=1, help="time each request N times, keep best")
    p.add_argument("--json", action="store_true", help="last line: one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--conditions",
        default=None,
        help="'all' or a comma-separated list of condition names: one row per condition",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=EdgeConfig().min_confidence,
        help="confidence threshold of wrong_but_confident (with --conditions; default: the "
        "server's min_confidence)",
    )
    args = p.parse_args(argv)
    if args.conditions is not None:
        try:
            args.condition_names = parse_conditions(args.conditions)
        except ConditionError as exc:
            p.error(str(exc))
        args.scenes = CONDITION_SCENES if args.scenes is None else args.scenes
        report = run_conditions(args)
        print_conditions_table(report)
        if args.json:
            print(json.dumps(report))
        return 0
    args.scenes = 100 if args.scenes is None else args.scenes
    summary = run(args)
    print_table(summary)
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
