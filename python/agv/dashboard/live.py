"""`python -m agv --dashboard`: the dashboard served beside a run and wired into its loop.

`LiveDashboard.start()` serves the page; `attach(runner, session)` (called by the run before
its first job) subscribes the publisher, installs the operator gate as the runner's hold,
and waits for Start; `linger()` keeps serving after the jobs until Ctrl-C or a time limit.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from agv.config import AgvConfig
from agv.dashboard.app import DashboardContext, DashboardServer
from agv.dashboard.controls import Controls, RunState, Tuning
from agv.dashboard.geometry import map_geometry
from agv.dashboard.operator import POLL_S, OperatorGate, Pace
from agv.dashboard.publisher import LivePublisher
from agv.dashboard.telemetry import Telemetry
from agv.hardware.sim import SimClock
from agv.map import CellMap
from agv.mission.job import MissionRunner


@dataclass(frozen=True)
class DashboardOptions:
    """The command line's dashboard choices."""

    port: int = 8088
    start_at_once: bool = False  # False: the run waits for the Start button
    linger_s: float | None = None  # None: serve after the run until Ctrl-C
    speed: float = 1.0  # sim time per wall second (0: as fast as possible)
    config_path: Path | None = None  # where "save" writes the tuning


def tuning_from(config: AgvConfig) -> Tuning:
    """The tuning sliders' start values: the configuration's own."""
    c = config.control
    return Tuning(kp=c.kp, ki=c.ki, kd=c.kd, cruise_speed_mm_s=c.cruise_speed_mm_s)


def outcome_text(rows: list[dict[str, Any]], stopped: bool, summary: str) -> str:
    """The finished run in one line: jobs delivered, the operator's stop, the run's summary."""
    delivered = sum(bool(row["delivered"]) for row in rows)
    parts = [f"delivered {delivered}/{len(rows)} jobs"]
    if stopped:
        parts.append("stopped by the operator")
    return f"Run finished: {', '.join(parts)} ({summary})"


class HasPose(Protocol):
    """Something with a true pose: the simulated world."""

    @property
    def pose(self) -> Any:
        """The robot's true pose (x_mm, y_mm, heading_rad)."""


class SimulatedSession(Protocol):
    """What the dashboard uses of a simulated run (agv.wiring.sim_session.SimSession): its
    world's true pose, the start of each job, the operator's stop, and the simulated human."""

    job_listeners: list[Callable[[int, int, Any], None]]
    report_listeners: list[Callable[[dict[str, Any]], None]]  # each job's report.json entry
    should_stop: Callable[[], bool]

    @property
    def world(self) -> HasPose:
        """The simulated world."""

    def lay_requested_area(self, rng: np.random.Generator) -> int:
        """The human lays an area now; returns its destination."""


class LiveDashboard:
    """One run's dashboard: server, telemetry, controls, and the wiring into the loop."""

    def __init__(
        self, config: AgvConfig, cell_map: CellMap, edge_url: str, options: DashboardOptions
    ) -> None:
        self.options = options
        self.edge_url = edge_url
        self.edge_api_token = config.edge.api_token
        self.seed = config.run.seed
        self.telemetry = Telemetry()
        self.controls = Controls(tuning_from(config), wait_for_start=not options.start_at_once)
        simulated = config.run.robot == "sim"
        self.ctx = DashboardContext(
            self.telemetry, self.controls, map_geometry(cell_map), options.config_path, simulated
        )
        self.server: DashboardServer | None = None
        self.publisher: LivePublisher | None = None
        self._laid = 0
        self._stopped = False  # the operator's Stop ended the run

    def start(self) -> str:
        """Serve the page on 127.0.0.1; returns its address."""
        self.server = DashboardServer(self.ctx, "127.0.0.1", self.options.port)
        return self.server.url

    def attach(self, runner: MissionRunner, session: SimulatedSession | None) -> bool:
        """Wire the loop to the page, then wait for Start; False if Stop came first."""
        true_pose = (lambda: session.world.pose) if session is not None else None
        self.publisher = LivePublisher(
            self.telemetry, runner, self.edge_url, true_pose, api_token=self.edge_api_token
        )
        self.publisher.attach()
        pace = Pace(self.options.speed)
        clock = runner.robot.clock
        if isinstance(clock, SimClock):
            clock.after_step.append(pace.wait)
        lay = (lambda: self._lay(session)) if session is not None else None
        gate = OperatorGate(self.controls, self.telemetry, runner, pace, lay)
        runner.set_hold(gate)
        self.controls.on_halt.append(lambda _state: gate.halt_wheels())
        if session is not None:
            session.job_listeners.append(self.publisher.on_job_start)
            session.report_listeners.append(self.publisher.on_job_report)
            session.should_stop = lambda: self.controls.run_state is RunState.STOPPED
        self.telemetry.publish_state("idle", self._waiting_text())
        while self.controls.wait_until_runnable(POLL_S) not in (RunState.RUNNING, RunState.STOPPED):
            gate.apply_requests()
        gate.apply_requests()
        if self.controls.run_state is RunState.STOPPED:
            self.telemetry.publish_state("idle", "stopped before Start: no job run")
            return False
        return True

    def _waiting_text(self) -> str:
        if self.controls.run_state is RunState.WAITING:
            return "waiting for Start"
        return "starting"

    def _lay(self, session: SimulatedSession) -> int:
        """The simulated human lays a requested area (seeded: the n-th request of the run)."""
        self._laid += 1
        rng = np.random.default_rng([self.seed, 1000 + self._laid])
        k = session.lay_requested_area(rng)
        self.telemetry.publish_note(
            f"the human laid a drop area in destination {k} (the next job goes there)"
        )
        return k

    def jobs_over(self) -> None:
        """The jobs are over (the report is still being written): refuse every later command
        and say so on the page."""
        if self.controls.run_state is not RunState.FINISHED:
            self._stopped = self.controls.run_state is RunState.STOPPED
            self.controls.finish()
        self.telemetry.publish_wheels_stopped()
        rows = self.telemetry.job_results()
        self.telemetry.publish_finished(outcome_text(rows, self._stopped, "writing the report"))

    def finished(self, summary: str) -> None:
        """The run is over: say so on the page (how many jobs were delivered, whether the
        operator stopped it), refuse every later command, and let the drawings arrive."""
        self.jobs_over()
        if self.publisher is not None:
            self.publisher.close()
        rows = self.telemetry.job_results()
        self.telemetry.publish_finished(outcome_text(rows, self._stopped, summary))

    def linger(self) -> None:
        """Keep serving: for linger_s seconds, or until Ctrl-C when it is None."""
        end_s = None if self.options.linger_s is None else time.monotonic() + self.options.linger_s
        try:
            while end_s is None or time.monotonic() < end_s:
                left_s = POLL_S if end_s is None else end_s - time.monotonic()
                time.sleep(max(0.0, min(POLL_S, left_s)))
        except KeyboardInterrupt:
            pass  # Ctrl-C is how the operator ends the linger: the run is already over

    def close(self) -> None:
        """Stop serving."""
        if self.server is not None:
            self.server.stop()
            self.server = None
