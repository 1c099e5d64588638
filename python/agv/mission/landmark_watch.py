"""Landmarks on a leg confirmed by the camera: a junction with the exit the route needs, or the
terminal (the tape's end), seen in a run of frames inside the window where the dead reckoning
expects it; the first frame of that run is the measurement (where and how fast it came).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from agv.config import JunctionConfig
from agv.map import Action
from agv.mission.junction_debounce import Debouncer
from agv.mission.ticks import TickInput
from agv.vision import JunctionType, LineObservation


@dataclass(frozen=True)
class LandmarkKind:
    """What sets one kind of landmark apart: the frames that confirm it, how far ahead of the
    track centre it is at first sight, what a frame of it shows, whether a tick without an
    observation breaks a run of sightings (gap_breaks_sight), and the least share of the plain
    tape's contrast a sighting must keep (0: any; a shadow entering the view as an exit turns
    shadowed floor dark, so the dark class's mean rises and the contrast falls)."""

    frames: int
    lookahead_mm: float
    shows: Callable[[LineObservation], bool]
    gap_breaks_sight: bool
    contrast_share: float = 0.0

    @classmethod
    def junction(
        cls,
        action: Action,
        junction: JunctionConfig,
        branches: tuple[Action, ...] = (Action.LEFT, Action.RIGHT),
    ) -> LandmarkKind:
        """A junction with the exit that `action` takes (straight on: either side's), and no
        side exit that the map's `branches` do not have there."""
        return cls(
            junction.debounce_frames,
            junction.lookahead_mm,
            lambda observation: junction_shows(observation, action, branches),
            gap_breaks_sight=True,
            contrast_share=JUNCTION_CONTRAST_SHARE,
        )

    @classmethod
    def terminal(cls, junction: JunctionConfig) -> LandmarkKind:
        """The end of the tape: the ROI empties (a frame that did not come keeps the sight)."""
        return cls(
            junction.terminal_frames,
            junction.terminal_lookahead_mm,
            lambda observation: bool(observation.terminal),
            gap_breaks_sight=False,
        )


def junction_shows(
    observation: LineObservation,
    action: Action,
    branches: tuple[Action, ...] = (Action.LEFT, Action.RIGHT),
) -> bool:
    """The frame shows a junction that has the exit the planned action needs, and no exit on a
    side where the map has none (a dark band across the whole view, e.g. a shadow or a
    flicker band, shows both)."""
    if not observation.path_found or observation.junction == JunctionType.none:
        return False
    if observation.left_exit and Action.LEFT not in branches:
        return False
    if observation.right_exit and Action.RIGHT not in branches:
        return False
    if action == Action.LEFT:
        return bool(observation.left_exit)
    if action == Action.RIGHT:
        return bool(observation.right_exit)
    return bool(observation.left_exit or observation.right_exit)


@dataclass(frozen=True)
class Sighting:
    """A confirmed landmark: the dead reckoning's travel and speed at the first frame of the
    confirming run, and its travel at the frame that completed the run."""

    first_travelled_mm: float
    first_speed_mm_s: float
    confirmed_travelled_mm: float

    @property
    def since_mm(self) -> float:
        """How far the robot drove from the first sight to the confirmation."""
        return self.confirmed_travelled_mm - self.first_travelled_mm


JUNCTION_CONTRAST_SHARE = 0.88  # a real branch is tape: its view keeps the tape's contrast
CONTRAST_WEIGHT = 0.2  # each plain-tape frame's weight in the running contrast


class LandmarkWatch:
    """Watches for one landmark at arc position at_mm of the leg, tick by tick.

    Its window opens window_mm before the arc position where the landmark should first show
    (at_mm - lookahead) and closes far_mm after it (far_mm may grow tick by tick: slip)."""

    def __init__(self, kind: LandmarkKind, at_mm: float, window_mm: float) -> None:
        self.kind = kind
        self.at_mm = at_mm
        self.window_mm = window_mm
        self._debounce = Debouncer(kind.frames)
        self._first: tuple[float, float] | None = None  # travelled, speed at first sight
        self.to_go_mm = math.inf  # from the track centre to the landmark, at the last tick
        self.in_window = False
        self.seen = False  # the last tick's frame showed it, inside the window
        self.tape_contrast: float | None = None  # running mean over frames of plain tape

    @property
    def ahead_mm(self) -> float:
        """How far the robot still has to go to the landmark's first sight (< 0: past it)."""
        return self.to_go_mm - self.kind.lookahead_mm

    @property
    def sighted(self) -> bool:
        """A run of sightings is under way (or confirmed the landmark)."""
        return self._first is not None

    def update(
        self, tick: TickInput, s_mm: float, speed_mm_s: float, far_mm: float = math.inf
    ) -> Sighting | None:
        """Feed one tick at arc position s_mm, driving at speed_mm_s; the Sighting on the tick
        that confirms the landmark, else None."""
        observation = tick.observation
        self.to_go_mm = self.at_mm - s_mm
        self.in_window = -far_mm <= self.ahead_mm <= self.window_mm
        keeps = observation is not None and self._keeps_contrast(observation)
        self.seen = (
            self.in_window and observation is not None and keeps and self.kind.shows(observation)
        )
        if self.seen and self._first is None:
            self._first = (tick.travelled_mm, speed_mm_s)
        elif not self.seen and (self.kind.gap_breaks_sight or observation is not None):
            self._first = None
        if self._debounce.update(self.seen) and self._first is not None:
            return Sighting(self._first[0], self._first[1], tick.travelled_mm)
        return None

    def _keeps_contrast(self, observation: LineObservation) -> bool:
        """Learn the plain tape's contrast from a frame without a junction; a frame with one
        must keep contrast_share of it."""
        plain = observation.path_found and observation.junction == JunctionType.none
        if plain:
            c = float(observation.contrast)
            mean = self.tape_contrast
            self.tape_contrast = c if mean is None else mean + CONTRAST_WEIGHT * (c - mean)
            return True
        mean = self.tape_contrast
        return mean is None or float(observation.contrast) >= self.kind.contrast_share * mean

    def left_behind(self, margin_mm: float) -> bool:
        """The robot is more than margin_mm past the landmark's first sight."""
        return self.to_go_mm < self.kind.lookahead_mm - margin_mm


class TapeCoverage:
    """What the tape alone covers of the ROI, a running mean taken before the terminal's
    window; inside it, more dark than that (or a side exit) is a drop area beyond the end."""

    def __init__(self, junction: JunctionConfig) -> None:
        self.mean = junction.tape_coverage_prior
        self._weight = junction.tape_coverage_weight
        self._factor = junction.dark_ahead_factor

    def dark_ahead(self, observation: LineObservation | None, in_window: bool) -> bool:
        """Learn from a frame before the window; inside it, whether more dark than the tape's
        shows ahead."""
        if observation is None or not observation.path_found:
            return False
        if not in_window:
            self.mean += self._weight * (observation.coverage - self.mean)
        return in_window and (
            observation.coverage > self._factor * self.mean
            or bool(observation.left_exit or observation.right_exit)
        )
