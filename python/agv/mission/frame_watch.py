"""The camera's silence during a turn or a search: the job aborts (and so the wheels stop) at
most frame_timeout_s after the last frame asked for, never a tick later."""

from __future__ import annotations

from agv.mission.ticks import MissionAbortError, TickInput


class FrameWatch:
    """Counts the time a behaviour asked for frames and got none; raises MissionAbortError
    when waiting one more tick would pass timeout_s (math.inf: never)."""

    def __init__(self, timeout_s: float, during: str) -> None:
        self.timeout_s = timeout_s
        self.during = during
        self.no_frame_s = 0.0

    def update(self, tick: TickInput, asked: bool) -> None:
        """After a tick whose command asked (or not) for a frame."""
        if not asked:
            return
        if tick.observation is not None:
            self.no_frame_s = 0.0
            return
        self.no_frame_s += tick.dt_s
        if self.no_frame_s + tick.dt_s > self.timeout_s + 1e-9:
            raise MissionAbortError(
                f"no camera frame for {self.no_frame_s:.2f} s during {self.during}: stopped"
            )
