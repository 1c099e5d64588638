"""Example 5: one delivery job in the simulated cell, as `python -m agv --jobs 1` runs it.

The same configuration (agv.__main__.build_config) and the same sim start-up (the seeded world,
the camera server in a thread, `python -m edge` as a child process on free loopback ports) and job
loop (agv.wiring.run.run_sim); prints the job and its placement error against the truth. The
edge server's log goes to a folder: the first argument, or /tmp/agv-examples/05_one_delivery.
"""

from __future__ import annotations

import sys

from agv.__main__ import build_config, parse_args
from agv.wiring.run import out_path, run_sim, sim_config_for
from agv.wiring.system import start_system


def main(argv: list[str]) -> int:
    """Run one job; 0 when it was delivered."""
    out_dir = argv[0] if argv else "/tmp/agv-examples/05_one_delivery"
    config = sim_config_for(build_config(parse_args(["--jobs", "1", "--out", out_dir])))
    with start_system(None, config.run.seed, config.sim, out_path(config)) as system:
        print(f"camera server {system.camera_url}, edge server {system.edge_url}")
        assert system.world is not None
        outcome = run_sim(config, system.world, system.edge_url, lambda line: print(" ", line))
    job = outcome.jobs[0]
    result = "delivered" if job.delivered else f"aborted: {job.reason}"
    print(f"job {job.index}: destination {job.destination}, {result}")
    print(f"edge drop point {_xy(job.drop_point_mm)} mm, truth {_xy(job.true_drop_point_mm)} mm")
    if job.placement_error_mm is not None:
        print(f"placement error {job.placement_error_mm:.1f} mm, job time {job.job_time_s:.1f} s")
    print(f"{outcome.sim_time_s:.0f} s simulated in {outcome.wall_time_s:.1f} s")
    return 0 if job.delivered else 1


def _xy(point: tuple[float, float] | None) -> str:
    """(x, y) to 0.1 mm, or 'none'."""
    return "none" if point is None else f"({point[0]:.1f}, {point[1]:.1f})"


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
