"""Latency of the edge server by stage, over real HTTP on loopback, for rendered 3280 x 2464 JPEGs.

Four kinds of request per scene: an upload (POST /v1/delivery) and a camera fetch (GET, the
scene served by a loopback camera), each cold (the service forgets the last markers before the
request, so the full marker search runs) and warm (the same camera image again: the last markers
are re-checked). Each kind is timed `--repeat` times per scene. The table gives the median and
p95 of every stage of the answer's timings_ms, of the client's wall time (HTTP and JSON
included) and of the process CPU time per request (robust to other jobs on the machine).
With --json the last line is one JSON object.

Usage: python tools/bench_edge_latency.py [--scenes 6] [--repeat 4] [--seed 1000] [--threads N]
       [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from typing import Any

import numpy as np
import requests
from harness.faulty_camera import faulty_camera
from harness.loopback import served

from agv.sim.remote_scene import render_remote_scene
from edge import create_app
from edge.config import EdgeConfig

KINDS = ("post_cold", "post_warm", "camera_cold", "camera_warm")
STAGES = (  # pipeline order; a stage a request did not run is left out of its statistics
    "fetch_ms",
    "decode_ms",
    "warm_ms",
    "unet_ms",
    "refine_ms",
    "fit_ms",
    "markers_ms",
    "orientation_ms",
    "topview_ms",
    "segment_ms",
    "drop_point_ms",
    "destinations_ms",
    "log_ms",
    "total_ms",
)
EXTRA = ("after_total_ms", "client_ms", "cpu_ms")  # outside timings_ms
TARGET_MEDIAN_MS, TARGET_P95_MS = 100.0, 150.0


def timed_request(
    session: requests.Session, base_url: str, kind: str, jpeg: bytes
) -> dict[str, float]:
    """One request of a kind: its timings_ms, the client's wall time and the process CPU."""
    t0, c0 = time.perf_counter(), time.process_time()
    if kind.startswith("post"):
        r = session.post(
            f"{base_url}/v1/delivery", data=jpeg, headers={"Content-Type": "image/jpeg"}, timeout=60
        )
    else:
        r = session.get(f"{base_url}/v1/delivery", timeout=60)
    body = r.json()
    client_ms, cpu_ms = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
    if r.status_code != 200:
        raise RuntimeError(f"{kind} request answered {r.status_code}: {body}")
    row = dict(body["timings_ms"])
    row.update(client_ms=client_ms, cpu_ms=cpu_ms, after_total_ms=client_ms - row["total_ms"])
    row["warm"] = float("unet_ms" not in row)
    return row


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Every kind of request on every scene; the rows per kind."""
    settings: dict[str, Any] = {"TESTING": True}
    if args.threads:
        settings.update(torch_threads=args.threads, opencv_threads=args.threads)
        if "destination_threads" in {f.name for f in dataclasses.fields(EdgeConfig)}:
            settings["destination_threads"] = args.threads
    scenes = [render_remote_scene(args.seed + i) for i in range(args.scenes)]
    rows: dict[str, list[dict[str, float]]] = {k: [] for k in KINDS}
    with faulty_camera(scenes[0].jpeg) as camera:
        app = create_app({**settings, "camera_url": camera.url})
        service = app.extensions["edge"]
        with served(app) as base_url, requests.Session() as session:
            for _ in range(2):  # first requests load libraries and allocate
                timed_request(session, base_url, "post_cold", scenes[0].jpeg)
            for scene in scenes:
                camera.frame = scene.jpeg
                for kind in KINDS:
                    timed_request(session, base_url, kind, scene.jpeg)  # leaves warm markers
                    for _ in range(args.repeat):
                        if kind.endswith("cold"):
                            service.warm = None
                        rows[kind].append(timed_request(session, base_url, kind, scene.jpeg))
    return summarize(rows, args)


def _stats(values: list[float]) -> dict[str, float] | None:
    """Median and p95 (None for no values)."""
    if not values:
        return None
    return {
        "median": round(float(np.median(values)), 2),
        "p95": round(float(np.percentile(values, 95)), 2),
    }


def summarize(rows: dict[str, list[dict[str, float]]], args: argparse.Namespace) -> dict[str, Any]:
    """Median/p95 per stage and kind, the warm path's share, and whether the targets hold."""
    kinds: dict[str, Any] = {}
    for kind, kind_rows in rows.items():
        stages = {s: _stats([r[s] for r in kind_rows if s in r]) for s in STAGES + EXTRA}
        kinds[kind] = {
            "requests": len(kind_rows),
            "warm_rate": float(np.mean([r["warm"] for r in kind_rows])) if kind_rows else 0.0,
            "stages": {s: v for s, v in stages.items() if v is not None},
        }
    totals = [r["total_ms"] for kind in ("post_warm", "camera_warm") for r in rows[kind]]
    return {
        "scenes": args.scenes,
        "repeat": args.repeat,
        "seed": args.seed,
        "threads": args.threads or "app default",
        "kinds": kinds,
        "warm_total_ms": _stats(totals),
        "targets": {"median_ms": TARGET_MEDIAN_MS, "p95_ms": TARGET_P95_MS},
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
    }


def print_table(report: dict[str, Any]) -> None:
    """Stage rows, one median/p95 column pair per kind of request."""
    kinds = report["kinds"]
    print(f"{'stage (ms)':16s}" + "".join(f"{k:>18s}" for k in KINDS))
    print(f"{'':16s}" + "".join(f"{'median':>10s}{'p95':>8s}" for _ in KINDS))
    for stage in STAGES + EXTRA:
        cells = []
        for k in KINDS:
            st = kinds[k]["stages"].get(stage)
            cells.append(f"{st['median']:10.1f}{st['p95']:8.1f}" if st else f"{'-':>10s}{'-':>8s}")
        print(f"{stage.removesuffix('_ms'):16s}" + "".join(cells))
    print(f"{'warm path rate':16s}" + "".join(f"{kinds[k]['warm_rate']:18.2f}" for k in KINDS))
    print(
        f"{report['scenes']} scenes x {report['repeat']} requests per kind; threads "
        f"{report['threads']}; load average {report['load_average_1min']} on "
        f"{report['cpus']} CPUs; targets: median <= {TARGET_MEDIAN_MS:.0f} ms, "
        f"p95 <= {TARGET_P95_MS:.0f} ms (total_ms); after_total = client - total_ms "
        "(HTTP, JSON); cpu = process CPU per request (all threads)"
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--scenes", type=int, default=6)
    p.add_argument("--repeat", type=int, default=4, help="timed requests per kind and scene")
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument(
        "--threads",
        type=int,
        default=0,
        help="torch, OpenCV and destination threads (0: the app's defaults)",
    )
    p.add_argument("--json", action="store_true", help="last line: one JSON object")
    args = p.parse_args(argv)
    if args.scenes < 1 or args.repeat < 1:
        p.error("--scenes and --repeat must be at least 1")
    report = run(args)
    print_table(report)
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
