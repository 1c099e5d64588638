"""Operator commands from the dashboard to the robot loop: run state and live PID tuning.

Tuning names are the configuration's own keys (section `control`), so a saved tuning is read
back by `--config FILE` unchanged."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

import yaml

from agv.config import TUNING_RANGES, ConfigError, check_tuning


class RunState(StrEnum):
    """What the operator asked the robot to do."""

    WAITING = "waiting"  # not started yet (dashboard runs wait for Start)
    RUNNING = "running"
    PAUSED = "paused"
    STOPPED = "stopped"  # a safe stop: wheels off, mission ends
    FINISHED = "finished"  # the run is over: no command applies any more


# what each command does in each state: the state it leads to; a pair not listed is refused
TRANSITIONS = {
    ("start", RunState.WAITING): RunState.RUNNING,
    ("start", RunState.RUNNING): RunState.RUNNING,
    ("pause", RunState.RUNNING): RunState.PAUSED,
    ("pause", RunState.PAUSED): RunState.PAUSED,
    ("resume", RunState.PAUSED): RunState.RUNNING,
    ("resume", RunState.RUNNING): RunState.RUNNING,
    ("stop", RunState.WAITING): RunState.STOPPED,
    ("stop", RunState.RUNNING): RunState.STOPPED,
    ("stop", RunState.PAUSED): RunState.STOPPED,
    ("stop", RunState.STOPPED): RunState.STOPPED,
}
ACTIONS = ("pause", "resume", "start", "stop")
REFUSALS = {
    RunState.WAITING: "the run has not started: press Start",
    RunState.PAUSED: "the run is paused: Resume continues it",
    RunState.STOPPED: "the robot was stopped: a stop is final",
    RunState.FINISHED: "the run is over: start a new one",
}


class CommandRefusedError(ValueError):
    """A known command that does not apply in the current run state (HTTP 409)."""

    def __init__(self, action: str, state: RunState) -> None:
        super().__init__(f"{action!r} refused: {REFUSALS.get(state, state.value)}")
        self.action = action
        self.state = state


class TuningError(ValueError):
    """A tuning value is unknown or outside its allowed range."""


@dataclass(frozen=True)
class Tuning:
    """PID gains and base (cruise) speed the control loop uses (applied at the next tick)."""

    kp: float = 1.0
    ki: float = 0.0
    kd: float = 1.0
    cruise_speed_mm_s: float = 150.0


class Controls:
    """Thread-safe mailbox between the dashboard (writer) and the robot loop (reader)."""

    def __init__(self, tuning: Tuning | None = None, *, wait_for_start: bool = False) -> None:
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._run_state = RunState.WAITING if wait_for_start else RunState.RUNNING
        self._tuning = tuning or Tuning()
        self._tuning_version = 0
        self._lay_area_requests = 0
        # called (in the web server's thread) on pause and stop: wheels off at once
        self.on_halt: list[Callable[[RunState], None]] = []

    @property
    def run_state(self) -> RunState:
        """The operator's current command."""
        with self._lock:
            return self._run_state

    def command(self, action: str) -> RunState:
        """Apply 'start' (waiting), 'pause', 'resume' (paused) or 'stop'; a stop is final.
        ValueError for an unknown action, CommandRefusedError for one that does not apply now
        (e.g. anything once the run is over)."""
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; expected one of {list(ACTIONS)}")
        with self._changed:
            target = TRANSITIONS.get((action, self._run_state))
            if target is None:
                raise CommandRefusedError(action, self._run_state)
            self._run_state = target
            self._changed.notify_all()
        if target in (RunState.PAUSED, RunState.STOPPED):
            for halt in self.on_halt:
                halt(target)
        return target

    def finish(self) -> None:
        """The run is over: every later command is refused."""
        with self._changed:
            self._run_state = RunState.FINISHED
            self._changed.notify_all()

    def wait_until_runnable(self, timeout_s: float) -> RunState:
        """Block while waiting or paused (up to `timeout_s`); return the state then."""
        with self._changed:
            self._changed.wait_for(
                lambda: self._run_state not in (RunState.WAITING, RunState.PAUSED), timeout_s
            )
            return self._run_state

    def request_lay_area(self) -> int:
        """Ask the simulated human to lay a new drop area; return the pending count."""
        with self._lock:
            self._lay_area_requests += 1
            return self._lay_area_requests

    def take_lay_area_requests(self) -> int:
        """Return and clear the number of pending lay-area requests."""
        with self._lock:
            n, self._lay_area_requests = self._lay_area_requests, 0
            return n

    def tuning(self) -> tuple[int, Tuning]:
        """Return (version, tuning); the version changes on every update."""
        with self._lock:
            return self._tuning_version, self._tuning

    def update_tuning(self, values: dict[str, Any]) -> Tuning:
        """Validate and apply new tuning values (names as in `Tuning`; ranges: the
        configuration's TUNING_RANGES, which MissionRunner.tune checks too)."""
        clean: dict[str, float] = {}
        for name, value in values.items():
            if name not in TUNING_RANGES:
                raise TuningError(f"unknown tuning parameter {name!r}")
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise TuningError(f"{name} must be a number, got {value!r}") from None
            try:
                check_tuning(name, number)
            except ConfigError as error:
                raise TuningError(str(error)) from None
            clean[name] = number
        with self._lock:
            self._tuning = replace(self._tuning, **clean)
            self._tuning_version += 1
            return self._tuning

    def save_tuning(self, path: Path) -> None:
        """Write the tuning into the YAML configuration file as control.kp, ... (other keys
        are kept; a TOML file is refused by name)."""
        if path.suffix == ".toml":
            raise TuningError(f"cannot save into {path}: saving writes YAML, use a .yaml file")
        data: dict[str, Any] = {}
        if path.exists():
            data = yaml.safe_load(path.read_text()) or {}
        _, tuning = self.tuning()
        control = data.setdefault("control", {})
        control.update(asdict(tuning))
        path.write_text(yaml.safe_dump(data, sort_keys=False))
