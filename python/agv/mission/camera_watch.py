"""Camera liveness in every motion: the drive loop takes the newest frame every tick (a blind
phase throws it away unlooked at) and stops the job before the wheels turn on past
frame_timeout_s since the last fresh frame, whichever behaviour commands them."""

from __future__ import annotations

from agv.mission.ticks import TickInput, WheelCommand, frame_overdue


class CameraWatch:
    """The time of the last fresh frame of one drive. A drive starts from a standstill, so its
    start counts as a frame: the wheels never turn longer than timeout_s without one."""

    def __init__(self, timeout_s: float, started_s: float) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"frame timeout {timeout_s} s must be positive")
        self.timeout_s = timeout_s
        self.last_frame_s = started_s

    def saw(self, t_s: float, fresh: bool) -> float:
        """Note this tick's read (a fresh frame or none); the seconds since the last fresh one."""
        if fresh:
            self.last_frame_s = t_s
        return t_s - self.last_frame_s

    def held(self, held_s: float) -> None:
        """The robot stood held (paused) for held_s: that time does not count as camera silence."""
        self.last_frame_s += held_s

    def must_stop(self, tick: TickInput, command: WheelCommand) -> bool:
        """The command would keep the wheels turning into a tick past the timeout."""
        moving = command.left != 0.0 or command.right != 0.0
        return moving and frame_overdue(tick, self.timeout_s)
