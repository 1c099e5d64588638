"""Assembles a run of delivery jobs: backend, pipeline, edge client, watchdog, runner, report.

`run_sim` runs the jobs in the simulated cell (a SimSession with the simulated human and the
ground truth), `run_jetank` on the real robot; both give a RunOutcome for the table and report.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agv.config import AgvConfig, LineConfig
from agv.edge_client import EdgeClient
from agv.hardware.interface import Robot
from agv.map import CellMap, default_map_path, load_map
from agv.mission.job import MissionRunner
from agv.mission.placement import ArmPlanner
from agv.report import JobReport
from agv.runtime.latest_frame import LatestFrameReader
from agv.runtime.watchdog import MotorWatchdog
from agv.sim.world import SimWorld
from agv.vision import LinePipeline
from agv.wiring.job_report import robot_report
from agv.wiring.sim_session import SimSession


@dataclass
class RunOutcome:
    """What a run produced, for the table and the report."""

    jobs: list[JobReport]
    cell_map: CellMap
    runner: MissionRunner
    sim_time_s: float
    wall_time_s: float

    def loop_summary(self) -> dict[str, float]:
        """Control-loop latency percentiles and missed deadlines over the whole run."""
        stats = self.runner.loop_stats
        return {
            "loop_latency_ms_p50": stats.latency_ms_percentile(50),
            "loop_latency_ms_p99": stats.latency_ms_percentile(99),
            "loop_ticks": float(stats.ticks),
            "loop_missed_deadlines": float(stats.missed_deadlines),
        }


def make_pipeline(line: LineConfig) -> LinePipeline:
    """The C++ line pipeline with the configuration's line section."""
    return LinePipeline(line.to_params())


def make_runner(
    robot: Robot,
    config: AgvConfig,
    cell_map: CellMap,
    edge_url: str,
    planner: ArmPlanner,
    frame_source: Callable[[float], Any],
    edge_latency_s: float | None = None,
) -> MissionRunner:
    """A mission runner whose wheels go through the motor watchdog (edge_latency_s: see
    MissionRunner; None on hardware)."""
    watchdog = MotorWatchdog(robot.wheels, config.watchdog.timeout_s, robot.clock.now_s)
    edge = EdgeClient(edge_url, config.edge)
    return MissionRunner(
        robot,
        watchdog,
        config,
        cell_map,
        edge,
        make_pipeline(config.line),
        planner,
        frame_source,
        edge_latency_s,
    )


def build_sim_runner(config: AgvConfig, world: SimWorld, edge_url: str) -> MissionRunner:
    """A mission runner on the sim backend; the watchdog is checked after every sim step."""
    from agv.hardware.sim import make_sim_robot

    planner = ArmPlanner(config.arm, config.placement)
    robot = make_sim_robot(world, planner.forward_mm)
    runner = make_runner(
        robot,
        config,
        world.cell_map,
        edge_url,
        planner,
        lambda _t: robot.camera.read(),
        config.edge.sim_latency_s,
    )
    robot.clock.after_step.append(runner.wheels.check)  # type: ignore[attr-defined]
    return runner


# called once the runner exists, before the first job (the dashboard wires itself in here
# and waits for Start); False: the operator stopped before any job, run none
LiveHook = Callable[[MissionRunner, SimSession | None], bool]


def run_sim(
    config: AgvConfig,
    world: SimWorld,
    edge_url: str,
    progress: Callable[[str], None],
    live: LiveHook | None = None,
) -> RunOutcome:
    """Jobs in the simulated cell; the sim clock drives the loop (no sleeping)."""
    runner = build_sim_runner(config, world, edge_url)
    session = SimSession(world, runner, config.run.seed, config.run.lighting_changes, progress)
    go = live is None or live(runner, session)
    started_s = time.perf_counter()
    jobs = session.run(config.run.jobs) if go else []
    return RunOutcome(jobs, world.cell_map, runner, world.time_s, time.perf_counter() - started_s)


def run_jetank(
    config: AgvConfig,
    edge_url: str,
    progress: Callable[[str], None],
    live: LiveHook | None = None,
) -> RunOutcome:
    """Jobs on the real JETANK: newest-frame reader thread and a watchdog thread."""
    started_s = time.perf_counter()
    jobs: list[JobReport] = []
    served: set[int] = set()
    with jetank_runner(config, edge_url, progress) as runner:
        go = live is None or live(runner, None)
        for index in range(1, config.run.jobs + 1 if go else 1):
            progress(f"job {index}: asking the edge server")
            result = runner.run_job(index, exclude=sorted(served))
            jobs.append(robot_report(result))
            if not result.delivered:
                progress(f"job {index} failed: {result.reason}; stopping the run")
                break
            if result.destination is not None:
                served.add(result.destination)
    wall_s = time.perf_counter() - started_s
    return RunOutcome(jobs, runner.cell_map, runner, wall_s, wall_s)


@contextmanager
def jetank_runner(
    config: AgvConfig, edge_url: str, progress: Callable[[str], None]
) -> Iterator[MissionRunner]:
    """A mission runner on the open JETANK, its camera reader and watchdog running; whatever
    happens inside, its motors and buses are closed at the end."""
    from agv.hardware.jetank.backend import make_jetank_robot

    cell_map = load_map(config.run.map_path or default_map_path())
    planner = ArmPlanner(config.arm, config.placement)
    robot = make_jetank_robot(config.jetank, config.arm, progress)
    reader = LatestFrameReader(robot.camera, config.control.stale_frame_s)
    period_s = 1.0 / config.control.rate_hz
    runner: MissionRunner | None = None
    try:
        runner = make_runner(
            robot, config, cell_map, edge_url, planner, lambda t: reader.latest(t, period_s)
        )
        runner.wheels.start(config.watchdog.poll_period_s)
        reader.start()
        yield runner
    finally:
        reader.stop()
        if runner is not None:
            runner.wheels.close()
        robot.close()


def sim_config_for(config: AgvConfig) -> AgvConfig:
    """The config with the run's realtime and slip choices applied to the simulator's."""
    sim = dataclasses.replace(config.sim, realtime=config.run.realtime)
    if config.run.slip:
        drive = dataclasses.replace(sim.drive, slip=0.05, speed_noise=0.02, yaw_noise_rad_s=0.01)
        sim = dataclasses.replace(sim, drive=drive)
    return dataclasses.replace(config, sim=sim)


def out_path(config: AgvConfig) -> Path:
    """The report folder."""
    return Path(config.run.out_dir)
