"""The live state the robot loop publishes and the dashboard reads (thread-safe, bounded)."""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

MAX_SAMPLES = 900  # 30 s of control samples at 30 Hz
MAX_PATH_POINTS = 20000
MAX_EVENTS = 200
VIEWER_TIMEOUT_S = 3.0  # a page that polled this recently is watching


@dataclass
class ControlSample:
    """One control cycle: tracking error and wheel commands."""

    t_s: float
    error: float
    left: float
    right: float


@dataclass
class _State:
    frame_jpeg: bytes | None = None
    frame_seq: int = 0
    remote_png: bytes | None = None
    remote_seq: int = 0
    mission_state: str = "idle"
    state_reason: str = ""
    job: dict[str, Any] = field(default_factory=dict)
    pose: dict[str, float] | None = None
    pose_source: str = "true"
    estimate: dict[str, float] | None = None
    finished: str = ""
    holding: bool = False  # the loop stands at the operator's pause
    observation: dict[str, Any] = field(default_factory=dict)
    wheels: tuple[float, float] = (0.0, 0.0)
    sim_time_s: float = 0.0


class Telemetry:
    """Latest values published by the robot loop; every reader gets a consistent copy."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._frame_ready = threading.Condition(self._lock)
        self._state = _State()
        self._samples: deque[ControlSample] = deque(maxlen=MAX_SAMPLES)
        self._sample_seq = 0
        self._path: deque[tuple[float, float]] = deque(maxlen=MAX_PATH_POINTS)
        self._path_count = 0  # points ever added (the deque keeps the newest)
        self._events: deque[dict[str, Any]] = deque(maxlen=MAX_EVENTS)
        self._results: dict[int, dict[str, Any]] = {}  # job number -> its row, in job order
        self._viewer_seen_s = -1e9

    def note_viewer(self) -> None:
        """A page asked for data: someone is watching (frames are worth encoding often)."""
        with self._lock:
            self._viewer_seen_s = time.monotonic()

    def watched(self) -> bool:
        """True when a page polled within the last few seconds."""
        with self._lock:
            return time.monotonic() - self._viewer_seen_s < VIEWER_TIMEOUT_S

    def publish_frame(self, jpeg: bytes) -> None:
        """Store the newest onboard frame (JPEG with the pipeline overlay) and wake streams."""
        with self._frame_ready:
            self._state.frame_jpeg = jpeg
            self._state.frame_seq += 1
            self._frame_ready.notify_all()

    def wait_frame(self, after_seq: int, timeout_s: float) -> tuple[int, bytes | None]:
        """Block until a frame newer than `after_seq` exists (or timeout); return (seq, jpeg)."""
        with self._frame_ready:
            self._frame_ready.wait_for(lambda: self._state.frame_seq > after_seq, timeout_s)
            return self._state.frame_seq, self._state.frame_jpeg

    def publish_control(self, sample: ControlSample, observation: dict[str, Any]) -> None:
        """Record one control cycle and the pipeline's observation summary."""
        with self._lock:
            self._samples.append(sample)
            self._sample_seq += 1
            self._state.observation = observation
            self._state.wheels = (sample.left, sample.right)
            self._state.sim_time_s = sample.t_s

    def publish_pose(
        self,
        x_mm: float,
        y_mm: float,
        heading_rad: float,
        source: str,
        estimate: tuple[float, float, float] | None = None,
    ) -> None:
        """Record the robot's pose (`source` is 'true' in the sim, 'estimated' on hardware);
        in the sim `estimate` is the dead reckoning's pose beside the truth."""
        with self._lock:
            self._state.pose = {"x_mm": x_mm, "y_mm": y_mm, "heading_rad": heading_rad}
            self._state.pose_source = source
            if estimate is not None:
                keys = ("x_mm", "y_mm", "heading_rad")
                self._state.estimate = dict(zip(keys, estimate, strict=True))
            last = self._path[-1] if self._path else None
            if last is None or abs(last[0] - x_mm) + abs(last[1] - y_mm) > 2.0:
                self._path.append((round(x_mm, 1), round(y_mm, 1)))
                self._path_count += 1

    def publish_state(self, state: str, reason: str, t_s: float | None = None) -> None:
        """Record a mission state change and why it happened (t_s: on the robot's clock)."""
        with self._lock:
            self._state.mission_state = state
            self._state.state_reason = reason
            t = self._state.sim_time_s if t_s is None else t_s
            self._events.append({"t_s": round(t, 2), "state": state, "reason": reason})

    def publish_wheels_stopped(self) -> None:
        """The wheels were stopped outside a control tick (pause, stop, end of a job)."""
        with self._lock:
            self._state.wheels = (0.0, 0.0)

    def publish_holding(self, holding: bool) -> None:
        """The loop holds at a pause (True) or runs on (False)."""
        with self._lock:
            self._state.holding = holding
            if holding:
                self._state.wheels = (0.0, 0.0)

    def publish_finished(self, summary: str) -> None:
        """The run is over (its one-line summary); the page keeps showing the last state."""
        with self._lock:
            self._state.finished = summary

    def publish_note(self, text: str) -> None:
        """An operator-visible event that is not a state change (e.g. an area was laid)."""
        with self._lock:
            t_s = round(self._state.sim_time_s, 2)
            self._events.append({"t_s": t_s, "state": "note", "reason": text})

    def publish_job(self, job: dict[str, Any]) -> None:
        """Record the current job (number, destination, drop point, ...)."""
        with self._lock:
            self._state.job = dict(job)

    def publish_job_result(self, row: dict[str, Any]) -> None:
        """Record a finished job's row (key "number"; a later row of that job replaces it)."""
        with self._lock:
            self._results[int(row["number"])] = dict(row)

    def job_results(self) -> list[dict[str, Any]]:
        """The finished jobs' rows, in job order."""
        with self._lock:
            return [dict(self._results[n]) for n in sorted(self._results)]

    def publish_remote_image(self, png: bytes) -> None:
        """Store the last remote-camera visualization (markers, rectified square, circle)."""
        with self._lock:
            self._state.remote_png = png
            self._state.remote_seq += 1

    def remote_image(self) -> tuple[int, bytes | None]:
        """Return (sequence number, PNG) of the last remote visualization."""
        with self._lock:
            return self._state.remote_seq, self._state.remote_png

    def snapshot(self, samples_after: int = 0) -> dict[str, Any]:
        """Return the state as JSON-ready data, with control samples newer than `samples_after`."""
        with self._lock:
            s = self._state
            new = min(max(self._sample_seq - samples_after, 0), len(self._samples))
            samples = list(self._samples)[len(self._samples) - new :]
            return {
                "mission_state": s.mission_state,
                "state_reason": s.state_reason,
                "job": s.job,
                "pose": s.pose,
                "pose_source": s.pose_source,
                "estimate": s.estimate,
                "finished": s.finished,
                "holding": s.holding,
                "observation": s.observation,
                "wheels": {"left": s.wheels[0], "right": s.wheels[1]},
                "sim_time_s": s.sim_time_s,
                "frame_seq": s.frame_seq,
                "remote_seq": s.remote_seq,
                "sample_seq": self._sample_seq,
                "samples": [[c.t_s, _finite(c.error), c.left, c.right] for c in samples],
                "events": list(self._events)[-20:],
                "jobs": [dict(self._results[n]) for n in sorted(self._results)],
            }

    def path(self, after: int = 0) -> tuple[int, list[tuple[float, float]]]:
        """Return (points ever added, the kept points added after the first `after`) of the
        path driven (cell frame, mm)."""
        with self._lock:
            new = min(max(self._path_count - after, 0), len(self._path))
            return self._path_count, list(self._path)[len(self._path) - new :]


def _finite(value: float) -> float | None:
    """JSON has no NaN: a missing value (no path seen) is null."""
    return value if math.isfinite(value) else None
