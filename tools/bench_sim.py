"""Benchmark the simulated cell: real-time factor with every 30 fps onboard frame rendered.

Drives the robot along planned routes with a pure-pursuit controller on the true pose (a stand-in
for the robot loop), renders every onboard frame, and times the remote camera. Prints a table;
with --json the last line is one JSON object (realtime_factor, per-part timings).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import cv2
import numpy as np

from agv.map import plan_route
from agv.sim.remote_scene import render_remote_scene
from agv.sim.world import SimWorld

FPS = 30.0


def pursue(
    world: SimWorld, path_mm: np.ndarray, lookahead_mm: float = 120.0
) -> tuple[float, float]:
    """Return wheel commands that steer toward the path point one lookahead ahead."""
    p = world.pose
    d = np.hypot(path_mm[:, 0] - p.x_mm, path_mm[:, 1] - p.y_mm)
    i = int(np.argmin(d))
    ahead = i + int(
        np.searchsorted(
            np.cumsum(np.r_[0, np.hypot(*np.diff(path_mm[i:], axis=0).T)]), lookahead_mm
        )
    )
    tx, ty = path_mm[min(ahead, len(path_mm) - 1)]
    err = math.atan2(ty - p.y_mm, tx - p.x_mm) - p.heading_rad
    err = math.atan2(math.sin(err), math.cos(err))
    turn = max(-0.5, min(0.5, 1.2 * err))
    base = 0.6 if abs(err) < 0.6 else 0.0
    return max(-1.0, min(1.0, base + turn)), max(-1.0, min(1.0, base - turn))


def dense(polyline_mm: np.ndarray, step_mm: float = 5.0) -> np.ndarray:
    """Return the polyline resampled every step_mm."""
    seg = np.hypot(*np.diff(polyline_mm, axis=0).T)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.arange(0.0, s[-1], step_mm)
    return np.stack([np.interp(t, s, polyline_mm[:, 0]), np.interp(t, s, polyline_mm[:, 1])], 1)


def run_drive(world: SimWorld, sim_seconds: float) -> dict[str, float]:
    """Drive routes to each destination and back; return timing figures."""
    paths = []
    for k in (1, 2, 3, 4):
        route = plan_route(world.cell_map, k)
        paths += [dense(route.outbound.polyline_mm), dense(route.back.polyline_mm)]
    render_s, step_s, frames, leg = [], [], 0, 0
    dt = 1.0 / FPS
    start = time.perf_counter()
    while world.time_s < sim_seconds:
        path = paths[leg % len(paths)]
        if math.dist((world.pose.x_mm, world.pose.y_mm), path[-1]) < 25.0:
            leg += 1
            end_x, end_y = (float(v) for v in path[-1])
            world.set_pose(end_x, end_y, world.pose.heading_rad + math.pi)  # the U-turn
            continue
        world.set_wheels(*pursue(world, path))
        t0 = time.perf_counter()
        world.step(dt)
        t1 = time.perf_counter()
        world.render_onboard()
        t2 = time.perf_counter()
        step_s.append(t1 - t0)
        render_s.append(t2 - t1)
        frames += 1
    wall = time.perf_counter() - start
    return {
        "sim_s": world.time_s,
        "wall_s": wall,
        "frames": frames,
        "legs": leg,
        "realtime_factor": world.time_s / wall,
        "onboard_ms_median": 1e3 * statistics.median(render_s),
        "onboard_ms_p95": 1e3 * float(np.percentile(render_s, 95)),
        "physics_ms_per_frame_median": 1e3 * statistics.median(step_s),
    }


def time_remote(world: SimWorld, repeats: int) -> dict[str, float]:
    """Time full-resolution remote frames: render, render + JPEG, and a fresh jittered scene."""
    world.render_remote()  # builds the remap maps once
    render, jpeg = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        world.render_remote()
        t1 = time.perf_counter()
        world.render_remote_jpeg()
        t2 = time.perf_counter()
        render.append(t1 - t0)
        jpeg.append(t2 - t1)
    scenes = []
    for seed in range(max(2, repeats // 2)):
        t0 = time.perf_counter()
        render_remote_scene(seed)
        scenes.append(time.perf_counter() - t0)
    return {
        "remote_render_ms_median": 1e3 * statistics.median(render),
        "remote_jpeg_ms_median": 1e3 * statistics.median(jpeg),
        "remote_scene_ms_median": 1e3 * statistics.median(scenes[1:]),
    }


def main() -> None:
    """Run the benchmark and print a table (and JSON with --json)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sim-seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--remote-repeats", type=int, default=5)
    parser.add_argument("--cv-threads", type=int, default=None, help="cv2.setNumThreads")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    args = parser.parse_args()
    if args.cv_threads is not None:
        cv2.setNumThreads(args.cv_threads)
    world = SimWorld(seed=args.seed)
    for k in (1, 2, 3, 4):
        world.lay_drop_area(k)
    result = run_drive(world, args.sim_seconds)
    result.update(time_remote(world, args.remote_repeats))
    result["cv_threads"] = cv2.getNumThreads()
    rows = [
        ("simulated time", f"{result['sim_s']:.1f} s ({result['frames']} frames, 30 fps)"),
        ("wall time", f"{result['wall_s']:.2f} s (OpenCV threads: {result['cv_threads']})"),
        ("real-time factor", f"{result['realtime_factor']:.1f}x (target >= 20x)"),
        (
            "onboard frame",
            f"{result['onboard_ms_median']:.2f} ms median, {result['onboard_ms_p95']:.2f} ms p95",
        ),
        ("physics per frame", f"{result['physics_ms_per_frame_median']:.3f} ms (200 Hz steps)"),
        ("remote 3280x2464 render", f"{result['remote_render_ms_median']:.0f} ms median"),
        ("remote render + JPEG", f"{result['remote_jpeg_ms_median']:.0f} ms median"),
        ("new jittered scene + JPEG", f"{result['remote_scene_ms_median']:.0f} ms median"),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{width}}  value")
    print(f"{'-' * width}  {'-' * 40}")
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    if args.json:
        print(
            json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in result.items()})
        )


if __name__ == "__main__":
    main()
