"""The operator's commands applied inside the robot loop, at the start of every control tick.

Pause: the wheels stop and the tick waits (the sim clock stands still; on hardware the held
time is reported so the dead reckoning and the job timeout leave it out). Stop: the wheels stop
and the job aborts with a reason. Tuning and lay-area requests are applied here, in the loop's
own thread. In the sim a Pace, hooked to the sim clock's steps (outside the tick, so the loop's
latency figures stay the work of the tick), keeps simulated time at a speed x the wall clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict

from agv.config import ConfigError
from agv.dashboard.controls import Controls, RunState
from agv.dashboard.telemetry import Telemetry
from agv.mission.job import MissionRunner
from agv.mission.ticks import MissionAbortError

STOP_REASON = "stopped by the operator (dashboard)"
POLL_S = 0.25
MAX_BEHIND_S = 0.25  # further behind the wall clock than this: re-anchor instead of racing


class Pace:
    """Keeps simulated time at `speed` x the wall clock (speed 0: as fast as possible)."""

    def __init__(
        self,
        speed: float,
        wall_s: Callable[[], float] = time.monotonic,
        sleep_s: Callable[[float], None] = time.sleep,
    ) -> None:
        if speed < 0.0:
            raise ValueError(f"pace speed {speed} must be >= 0 (0: as fast as possible)")
        self.speed = speed
        self._wall_s = wall_s
        self._sleep_s = sleep_s
        self._anchor: tuple[float, float] | None = None

    def wait(self, sim_s: float) -> None:
        """Sleep until the wall clock catches up with sim_s."""
        if self.speed == 0.0:
            return
        now_s = self._wall_s()
        if self._anchor is None:
            self._anchor = (sim_s, now_s)
        ahead_s = self._anchor[1] + (sim_s - self._anchor[0]) / self.speed - now_s
        if ahead_s > 0.0:
            self._sleep_s(ahead_s)
        elif ahead_s < -MAX_BEHIND_S:
            self._anchor = (sim_s, now_s)

    def reset(self) -> None:
        """Forget the anchor (after a pause nothing is to be caught up)."""
        self._anchor = None


class OperatorGate:
    """The runner's hold (MissionRunner.set_hold) for the dashboard: pause, stop, tuning,
    lay-area requests."""

    def __init__(
        self,
        controls: Controls,
        telemetry: Telemetry,
        runner: MissionRunner,
        pace: Pace | None = None,
        lay_area: Callable[[], object] | None = None,
    ) -> None:
        self.controls = controls
        self.telemetry = telemetry
        self.runner = runner
        self.pace = pace
        self.lay_area = lay_area
        self._tuning_version = controls.tuning()[0]

    def __call__(self) -> float:
        """Run at the start of a tick; returns the clock seconds held (0 unless paused)."""
        self.apply_requests()
        if self.controls.run_state is RunState.RUNNING:
            return 0.0
        return self._hold()

    def _hold(self) -> float:
        """Wheels off; wait for Start (then 0 s on the sim clock) or raise on Stop."""
        self.halt_wheels()
        clock = self.runner.robot.clock
        held_from_s = clock.now_s()
        self.telemetry.publish_holding(True)
        try:
            while True:
                state = self.controls.wait_until_runnable(POLL_S)
                if state in (RunState.STOPPED, RunState.FINISHED):
                    raise MissionAbortError(STOP_REASON)
                if state is RunState.RUNNING:
                    break
                self.apply_requests()
        finally:
            self.telemetry.publish_holding(False)
        if self.pace is not None:
            self.pace.reset()
        return clock.now_s() - held_from_s

    def halt_wheels(self) -> None:
        """Both tracks to zero now (also called from the web server's thread)."""
        self.runner.wheels.stop()
        self.telemetry.publish_wheels_stopped()

    def apply_requests(self) -> None:
        """New tuning into the runner (MissionRunner.tune); lay the areas asked for."""
        version, tuning = self.controls.tuning()
        if version != self._tuning_version:
            self._tuning_version = version
            try:
                self.runner.tune(**asdict(tuning))
            except ConfigError as error:  # a start value from the config file out of range
                self.telemetry.publish_note(f"tuning not applied: {error}")
        if self.lay_area is not None:
            for _ in range(self.controls.take_lay_area_requests()):
                self.lay_area()
