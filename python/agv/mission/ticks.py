"""What a behaviour sees each control tick and what it answers: the types of the drive loop."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import Any

from agv.mission.dead_reckoning import Pose
from agv.vision import LineObservation


@dataclass(frozen=True)
class WheelCommand:
    """Track commands in [-1, 1]; `look` says whether the next tick needs the camera's
    observation (blind phases skip the pipeline; the loop still takes the newest frame every
    tick, to know the camera is alive)."""

    left: float
    right: float
    look: bool = True


STOP = WheelCommand(0.0, 0.0, look=False)
STAND_AND_LOOK = WheelCommand(0.0, 0.0, look=True)


@dataclass(frozen=True)
class TickInput:
    """One control tick: clock time, time since the last tick, the newest observation (None when
    no fresh frame arrived or the last command did not look), the dead-reckoning pose, the path
    length driven so far and the time since the last fresh frame (the loop takes the newest
    frame every tick, blind or not: 0.0 when one came this tick)."""

    t_s: float
    dt_s: float
    observation: LineObservation | None
    pose: Pose
    travelled_mm: float
    no_frame_s: float = 0.0


def frame_overdue(tick: TickInput, timeout_s: float) -> bool:
    """Waiting one more tick without a frame would pass timeout_s since the last fresh frame:
    whatever moves must stop now (so the wheels stop at most timeout_s after it, never later)."""
    return tick.no_frame_s + tick.dt_s > timeout_s + 1e-9


# A behaviour yields one command per tick, receives the next tick, and returns its outcome.
Behaviour = Generator[WheelCommand, TickInput, Any]


class MissionAbortError(RuntimeError):
    """The job cannot go on; the robot is stopped safely and the message says why."""
