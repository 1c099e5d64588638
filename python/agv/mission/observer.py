"""What a running mission shows, and how it is held: the interface of a display or recorder
(MissionRunner.observe) and of an operator's pause and stop (MissionRunner.set_hold)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from agv.edge_client import Delivery
from agv.mission.dead_reckoning import Pose
from agv.mission.states import Transition
from agv.mission.ticks import WheelCommand
from agv.vision import LineObservation


@dataclass
class TickRecord:
    """What each tick leaves for the report and the dashboard."""

    t_s: float
    pose: Pose
    command: WheelCommand
    observation: LineObservation | None


class SeenFrame:
    """A camera frame the line pipeline looked at in a tick, with its observation."""

    def __init__(
        self,
        t_s: float,
        image_bgr: np.ndarray,
        observation: LineObservation,
        draw: Callable[[np.ndarray, LineObservation], np.ndarray],
    ) -> None:
        self.t_s = t_s
        self.image_bgr = image_bgr
        self.observation = observation
        self._draw = draw

    def overlay_bgr(self) -> np.ndarray:
        """A copy of the frame with the pipeline's drawing of the observation (drawn on call)."""
        return self._draw(self.image_bgr, self.observation)


class MissionObserver(Protocol):
    """Everything a display of the mission gets, each in the robot loop's own thread."""

    def on_tick(self, record: TickRecord) -> None:
        """One control tick: the command sent, the pose estimate, the observation if any."""

    def on_frame(self, frame: SeenFrame) -> None:
        """The frame the pipeline looked at this tick (after on_tick; not on blind ticks)."""

    def on_state(self, transition: Transition) -> None:
        """A state change of the mission, with its reason."""

    def on_delivery(self, delivery: Delivery) -> None:
        """The edge server's answer for the job under way."""


class Hold(Protocol):
    """The operator's pause and stop, asked at the start of every tick and every stand."""

    def __call__(self) -> float:
        """Block while the robot must stand (the wheels are off); return the clock seconds
        held (0.0 when running on); raise MissionAbortError to stop the job."""
