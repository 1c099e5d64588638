"""Benchmark the simulated cell with several robots: wall seconds per simulated second.

Each robot runs in its own thread over the shared lockstep clock at the control rate, renders
its onboard frame every tick (the other robots in it) and steers round the loop map's one-way
loop with a pure-pursuit controller on its true pose (a stand-in for the robot loop). Prints a
table; with --json the last line is one JSON object with `runs[]`.
"""

from __future__ import annotations

import argparse
import json
import math
import threading
import time

import numpy as np
from bench_sim import dense, pursue

from agv.hardware.lockstep import Lockstep
from agv.hardware.sim import make_sim_robot
from agv.map import load_map, loop_map_path
from agv.runtime.rate_loop import FixedRateLoop
from agv.sim.world import SimWorld

RATE_HZ = 30.0


def loop_polyline(world: SimWorld) -> np.ndarray:
    """The one-way loop's centre line, resampled every 5 mm, closed."""
    edges = {e.a: e for e in world.cell_map.edges if e.one_way}
    node, points = next(iter(edges)), list[np.ndarray]()
    for _ in edges:
        edge = edges[node]
        points.extend(edge.points_mm[:-1])
        node = edge.b
    points.append(points[0])
    return dense(np.array(points, dtype=float))


def place_robots(world: SimWorld, path: np.ndarray, count: int) -> None:
    """Robot 0 and count - 1 more spread evenly along the loop, each facing along it."""
    for i in range(count):
        k = int(i * len(path) / count)
        (x, y), (x1, y1) = path[k], path[min(k + 1, len(path) - 1)]
        heading = math.atan2(y1 - y, x1 - x)
        if i == 0:
            world.set_pose(float(x), float(y), heading)
        else:
            world.add_robot(float(x), float(y), heading)


def _finite_or_none(value: float) -> float | None:
    """JSON has no infinity: None for a value that is not finite (one robot: no closest)."""
    return value if math.isfinite(value) else None


def run(count: int, sim_s: float, seed: int) -> dict[str, float | None]:
    """Drive `count` robots for sim_s of simulated time; return the timing figures."""
    world = SimWorld(load_map(loop_map_path()), seed=seed)
    path = loop_polyline(world)
    place_robots(world, path, count)
    lockstep = Lockstep(world)
    robots = [make_sim_robot(world, lambda _j: (0.0, 0.0, 0.0), i, lockstep) for i in range(count)]
    render_s = [0.0] * count

    def drive(i: int) -> None:
        robot, handle = robots[i], world.robot(i)

        def tick(t_s: float) -> bool:
            started = time.perf_counter()
            robot.camera.read()
            render_s[i] += time.perf_counter() - started
            robot.wheels.set(*pursue(handle, path))  # type: ignore[arg-type]
            return t_s < sim_s

        FixedRateLoop(robot.clock, 1.0 / RATE_HZ).run(tick)
        lockstep.leave(i)

    threads = [threading.Thread(target=drive, args=(i,)) for i in range(count)]
    started, cpu_started = time.perf_counter(), time.process_time()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall_s, cpu_s = time.perf_counter() - started, time.process_time() - cpu_started
    frames = count * round(world.time_s * RATE_HZ)
    return {
        "robots": count,
        "sim_s": world.time_s,
        "wall_s": wall_s,
        "wall_s_per_sim_s": wall_s / world.time_s,
        "cpu_s_per_sim_s": cpu_s / world.time_s,
        "render_ms_mean": 1e3 * sum(render_s) / max(frames, 1),
        "closest_approach_mm": _finite_or_none(world.closest_approach_mm),
        "contacts": len(world.contacts),
    }


def _number(value: float | None) -> float:
    """A table cell: infinity for None."""
    return math.inf if value is None else value


def main() -> None:
    """Run the benchmark and print the table (and JSON with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="1,2,4,8", help="comma-separated robot counts")
    parser.add_argument("--sim-s", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--seed", type=int, default=0, help="the world's seed")
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    args = parser.parse_args()
    runs = [run(int(n), args.sim_s, args.seed) for n in args.robots.split(",")]
    head = ("robots", "sim s", "wall/sim", "cpu/sim", "frame ms", "closest mm")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (6, 6, 8, 8, 8, 10), strict=True)))
    for r in runs:
        print(
            f"{r['robots']:>6} {r['sim_s']:>6.1f} {r['wall_s_per_sim_s']:>8.3f}"
            f" {r['cpu_s_per_sim_s']:>8.3f} {r['render_ms_mean']:>8.2f}"
            f" {_number(r['closest_approach_mm']):>10.1f}"
        )
    if args.json:
        print(json.dumps({"rate_hz": RATE_HZ, "runs": runs}))


if __name__ == "__main__":
    main()
