"""Reliability benchmark: the edge server under load, and the fault matrix.

Load: the edge server runs as the README runs it in production (gunicorn with
edge/serve/gunicorn_conf.py, two workers) and fetches rendered remote-camera scenes from the camera
server (file backend) on loopback. First the single-request median on the idle server, then
8 clients for 60 s, each asking GET /v1/delivery at most once every --interval seconds (the
target run: zero errors, p99 under 3x the single-request median), then optionally the same
clients back to back (--saturate-s: the most the two cores can answer; reported, no target).
Worker memory (RSS) is read at the start and the end of the target run.

Faults: every robot-side fault scenario of harness.fault_matrix in the simulation, and every
way the camera can misbehave (harness.faulty_camera) against a live edge server: each with its
outcome (recovered / safe stop / failed).

Prints tables; with --json the last line is one JSON object with `requests`, `errors`,
`latency_ms_p99`, `faults_total`, `faults_safe` and the rest. Exit status 1 if a request of the
target run failed or a fault ended "failed".
Usage: python tools/bench_reliability.py [--clients 8] [--duration-s 60] [--interval 4]
       [--saturate-s 30] [--no-faults] [--no-load] [--faults A,B] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import requests
from harness.faulty_camera import FaultyCamera, faulty_camera
from harness.loadgen import (
    LoadReport,
    Served,
    camera_command,
    free_port,
    gunicorn_command,
    run_load,
    sequential_latency_ms,
    served,
)

from agv.sim.remote_scene import render_remote_scene

SAFE_OUTCOMES = ("recovered", "safe_stop")
# the edge server's camera timeouts in the camera-fault runs (s)
CAMERA_TIMEOUTS_S = {"connect": 1.0, "read": 2.0, "total": 4.0}
# how each camera fault must be answered: (HTTP status, error code)
CAMERA_FAULTS = {
    "drip": (504, "camera_timeout"),
    "stall": (504, "camera_timeout"),
    "close_mid_body": (502, "camera_incomplete"),
    "html": (502, "camera_not_an_image"),
    "huge": (502, "camera_image_too_large"),
    "error_500": (502, "camera_unreachable"),
}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clients", type=int, default=8, help="concurrent clients (default 8)")
    p.add_argument("--duration-s", type=float, default=60.0, help="target run length")
    p.add_argument(
        "--interval", type=float, default=4.0, help="seconds between one client's requests"
    )
    p.add_argument("--saturate-s", type=float, default=30.0, help="back-to-back run (0: none)")
    p.add_argument("--workers", type=int, default=2, help="gunicorn workers (default 2)")
    p.add_argument("--scenes", type=int, default=4, help="rendered scenes the camera serves")
    p.add_argument("--single", type=int, default=20, help="requests for the single median")
    p.add_argument("--no-load", action="store_true", help="skip the load test")
    p.add_argument("--no-faults", action="store_true", help="skip the fault matrix")
    p.add_argument(
        "--faults", default="", metavar="A,B", help="only these faults (default: all of them)"
    )
    p.add_argument("--json", action="store_true", help="print the totals as JSON last")
    args = p.parse_args(argv)
    try:
        args.camera_modes, args.robot_faults = choose_faults(args.faults)
    except KeyError as exc:
        p.error(str(exc.args[0]))
    if args.clients < 1 or args.duration_s <= 0 or args.interval < 0 or args.workers < 1:
        p.error("--clients and --workers must be >= 1, --duration-s > 0, --interval >= 0")
    return args


def choose_faults(names: str) -> tuple[list[str], list[str]]:
    """Split --faults into camera modes and robot fault names; KeyError naming unknown ones."""
    from harness.fault_matrix import FAULTS

    camera_names = {f"edge_camera_{mode}": mode for mode in CAMERA_FAULTS}
    if not names:
        return list(CAMERA_FAULTS), list(FAULTS)
    chosen = [n.strip() for n in names.split(",") if n.strip()]
    unknown = [n for n in chosen if n not in camera_names and n not in FAULTS]
    if unknown:
        known = ", ".join([*camera_names, *FAULTS])
        raise KeyError(f"unknown faults {unknown}; known: {known}")
    return [camera_names[n] for n in chosen if n in camera_names], [
        n for n in chosen if n in FAULTS
    ]


def say(message: str) -> None:
    """Progress on stderr (stdout holds the tables and the JSON)."""
    print(message, file=sys.stderr, flush=True)


def render_scenes(folder: Path, count: int) -> None:
    """`count` full-size remote scenes as JPEG files, each with areas in other destinations."""
    for i in range(count):
        destinations = [1 + i % 4, 1 + (i + 2) % 4] if i % 2 else [1 + i % 4]
        scene = render_remote_scene(500 + i, destinations_with_area=destinations)
        (folder / f"scene_{i:02d}.jpg").write_bytes(scene.jpeg)


class MemoryWatch:
    """Samples the workers' total RSS once a second in the background."""

    def __init__(self, server: Served) -> None:
        self.server = server
        self.samples_mb: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(1.0):
            self.samples_mb.append(sum(self.server.worker_rss_mb().values()))

    @property
    def peak_mb(self) -> float:
        """The highest total RSS seen."""
        return max(self.samples_mb, default=0.0)

    def second_half_spread_mb(self) -> float:
        """Highest minus lowest total RSS over the run's second half (0: flat)."""
        half = self.samples_mb[len(self.samples_mb) // 2 :]
        return max(half) - min(half) if half else 0.0

    def __enter__(self) -> MemoryWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def summarise(report: LoadReport) -> dict[str, Any]:
    """The numbers of one load run."""
    return {
        "clients": report.clients,
        "duration_s": round(report.duration_s, 1),
        "requests": len(report.samples),
        "errors": report.errors,
        "outcomes": report.outcomes(),
        "throughput_rps": round(report.throughput_rps, 2),
        "latency_ms_p50": round(report.latency_ms(50), 1),
        "latency_ms_p95": round(report.latency_ms(95), 1),
        "latency_ms_p99": round(report.latency_ms(99), 1),
        "latency_ms_max": round(report.latency_ms(100), 1),
    }


def load_test(args: argparse.Namespace) -> dict[str, Any]:
    """Single-request median, the target run and the saturation run against gunicorn."""
    with tempfile.TemporaryDirectory(prefix="bench_reliability_") as tmp:
        folder = Path(tmp)
        say(f"rendering {args.scenes} remote scenes ...")
        render_scenes(folder, args.scenes)
        camera_port, edge_port = free_port(), free_port()
        with served(camera_command(camera_port, folder), camera_port) as camera:
            env = {"EDGE_CAMERA_URL": camera.url}
            command = gunicorn_command(edge_port, args.workers)
            say(f"starting gunicorn with {args.workers} workers ...")
            with served(command, edge_port, env, args.workers) as edge:
                return measure(edge, args)


def measure(edge: Served, args: argparse.Namespace) -> dict[str, Any]:
    """The load runs against a started edge server."""
    url = edge.url + "/v1/delivery"
    sequential_latency_ms(url, 2 * args.workers)  # warm-up: every worker has answered
    say(f"single requests: {args.single} one at a time ...")
    single_ms = statistics.median(sequential_latency_ms(url, args.single))
    pids = sorted(edge.worker_rss_mb())
    rss_start = edge.worker_rss_mb()
    say(f"target run: {args.clients} clients for {args.duration_s:.0f} s ...")
    with MemoryWatch(edge) as memory:
        target = run_load(url, args.clients, args.duration_s, interval_s=args.interval)
    rss_end = edge.worker_rss_mb()
    out: dict[str, Any] = {
        "workers": args.workers,
        "interval_s": args.interval,
        "single_request_median_ms": round(single_ms, 1),
        "target": summarise(target),
        "p99_over_single": round(target.latency_ms(99) / single_ms, 2),
        "memory_mb_start": round(sum(rss_start.values()), 1),
        "memory_mb_end": round(sum(rss_end.values()), 1),
        "memory_mb_peak": round(memory.peak_mb, 1),
        "memory_mb_second_half_spread": round(memory.second_half_spread_mb(), 1),
        "workers_restarted": sorted(rss_end) != pids,
        "model_loads": model_loads(edge),
    }
    if args.saturate_s > 0:
        say(f"saturation run: {args.clients} clients back to back for {args.saturate_s:.0f} s ...")
        out["saturation"] = summarise(run_load(url, args.clients, args.saturate_s))
    return out


def model_loads(edge: Served) -> int:
    """How often a worker loaded the model (one log line each, edge/serve/gunicorn_conf.py)."""
    return edge.log_text().count("marker model loaded")


def print_load(load: dict[str, Any]) -> None:
    """The load table."""
    print(f"\nedge server under load: gunicorn, {load['workers']} workers, loopback")
    print(f"single-request median: {load['single_request_median_ms']} ms")
    header = (
        f"{'run':>10s} {'clients':>7s} {'s':>5s} {'requests':>8s} {'errors':>6s} "
        f"{'req/s':>6s} {'p50 ms':>7s} {'p95 ms':>7s} {'p99 ms':>7s} {'max ms':>7s}"
    )
    print(header)
    runs = [("target", load["target"])]
    if "saturation" in load:
        runs.append(("saturation", load["saturation"]))
    for name, r in runs:
        print(
            f"{name:>10s} {r['clients']:7d} {r['duration_s']:5.0f} {r['requests']:8d} "
            f"{r['errors']:6d} {r['throughput_rps']:6.2f} {r['latency_ms_p50']:7.0f} "
            f"{r['latency_ms_p95']:7.0f} {r['latency_ms_p99']:7.0f} {r['latency_ms_max']:7.0f}"
        )
    print(
        f"target run: one request per client every {load['interval_s']} s; p99 / single median"
        f" = {load['p99_over_single']} (target < 3); errors {load['target']['errors']} (target 0)"
    )
    print(
        f"worker memory (RSS, all workers): start {load['memory_mb_start']} MB, end "
        f"{load['memory_mb_end']} MB, peak {load['memory_mb_peak']} MB, spread over the second "
        f"half {load['memory_mb_second_half_spread']} MB"
    )
    print(
        f"workers restarted: {load['workers_restarted']}; model loads: {load['model_loads']} "
        f"for {load['workers']} workers"
    )


def camera_faults(modes: list[str]) -> list[dict[str, Any]]:
    """Each camera fault against the production edge server: its 502/504 within the total
    timeout, then a good request must succeed ("recovered"); anything else is "failed"."""
    jpeg = render_remote_scene(600, destinations_with_area=[3]).jpeg
    env = {
        "EDGE_CAMERA_CONNECT_TIMEOUT_S": str(CAMERA_TIMEOUTS_S["connect"]),
        "EDGE_CAMERA_READ_TIMEOUT_S": str(CAMERA_TIMEOUTS_S["read"]),
        "EDGE_CAMERA_TOTAL_TIMEOUT_S": str(CAMERA_TIMEOUTS_S["total"]),
    }
    rows: list[dict[str, Any]] = []
    if not modes:
        return rows
    with faulty_camera(jpeg, drip_interval_s=1.0, huge_bytes=64 << 20) as camera:
        port = free_port()
        env["EDGE_CAMERA_URL"] = camera.url
        with served(gunicorn_command(port, 1), port, env) as edge:
            for mode in modes:
                say(f"camera fault: {mode} ...")
                rows.append(camera_fault_row(camera, edge.url, mode, CAMERA_FAULTS[mode]))
    return rows


def camera_fault_row(
    camera: FaultyCamera, url: str, mode: str, expected: tuple[int, str]
) -> dict[str, Any]:
    """One camera fault: the answer to it and its time; then the camera is good again and
    the next request must succeed."""
    camera.mode = mode
    started = time.monotonic()
    answer = requests.get(url + "/v1/delivery", timeout=30)
    elapsed_s = time.monotonic() - started
    code = answer.json().get("error", {}).get("code", "") if answer.status_code != 200 else ""
    camera.mode = "good"
    good_after = requests.get(url + "/v1/delivery", timeout=30).status_code == 200
    return judge_camera_fault(mode, expected, (answer.status_code, code), elapsed_s, good_after)


def judge_camera_fault(
    mode: str,
    expected: tuple[int, str],
    got: tuple[int, str],
    elapsed_s: float,
    good_after: bool,
) -> dict[str, Any]:
    """recovered: the expected error within the total timeout (+1 s), then a good answer."""
    in_time = elapsed_s < CAMERA_TIMEOUTS_S["total"] + 1.0
    status, code = got
    right = (status, code) == expected
    return {
        "name": f"edge_camera_{mode}",
        "outcome": "recovered" if right and in_time and good_after else "failed",
        "detail": f"HTTP {status} {code} in {elapsed_s:.2f} s; next request "
        + ("200" if good_after else "failed"),
        "checks": {"expected_error": right, "within_timeout": in_time, "good_after": good_after},
    }


def robot_faults(names: list[str]) -> list[dict[str, Any]]:
    """The named robot-side fault scenarios of harness.fault_matrix, in the simulation."""
    from harness.fault_matrix import run_all

    if not names:
        return []
    outcomes = run_all(progress=lambda name: say(f"robot fault: {name} ..."), names=names)
    return [
        {
            "name": o.name,
            "outcome": o.outcome,
            "detail": o.detail,
            "sim_time_s": round(o.sim_time_s, 2),
            "checks": o.checks,
        }
        for o in outcomes
    ]


def print_faults(rows: list[dict[str, Any]]) -> None:
    """The fault table."""
    print(f"\nfault matrix: {len(rows)} faults")
    print(f"{'fault':28s} {'outcome':10s} detail")
    for r in rows:
        print(f"{r['name']:28s} {r['outcome']:10s} {r['detail']}")
    safe = sum(r["outcome"] in SAFE_OUTCOMES for r in rows)
    print(f"safe (recovered or safe stop): {safe} of {len(rows)}")


def main(argv: list[str] | None = None) -> int:
    """Run what was asked, print the tables (and the JSON line)."""
    args = parse_args(argv)
    totals: dict[str, Any] = {}
    if not args.no_load:
        load = load_test(args)
        print_load(load)
        totals.update(
            requests=load["target"]["requests"],
            errors=load["target"]["errors"],
            latency_ms_p50=load["target"]["latency_ms_p50"],
            latency_ms_p95=load["target"]["latency_ms_p95"],
            latency_ms_p99=load["target"]["latency_ms_p99"],
            load=load,
        )
    if not args.no_faults:
        rows = camera_faults(args.camera_modes) + robot_faults(args.robot_faults)
        print_faults(rows)
        totals.update(
            faults_total=len(rows),
            faults_safe=sum(r["outcome"] in SAFE_OUTCOMES for r in rows),
            faults=rows,
        )
    if args.json:
        print(json.dumps(totals))
    return 0 if all_safe(totals) else 1


def all_safe(totals: dict[str, Any]) -> bool:
    """Exit status 0 only without a failed request or a failed fault (the latency target is
    reported, not enforced: it depends on the machine)."""
    return totals.get("errors", 0) == 0 and totals.get("faults_safe") == totals.get("faults_total")


if __name__ == "__main__":
    sys.exit(main())
