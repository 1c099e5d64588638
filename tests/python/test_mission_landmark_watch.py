"""The landmark detector of the route runner (mission/landmark_watch.py): a junction or the
terminal confirmed over frames inside its dead-reckoning window, and the tape's coverage that
tells a drop area beyond the terminal."""

from __future__ import annotations

import math

import pytest

from agv.config import JunctionConfig
from agv.map import Action
from agv.mission.dead_reckoning import Pose
from agv.mission.landmark_watch import (
    LandmarkKind,
    LandmarkWatch,
    TapeCoverage,
    junction_shows,
)
from agv.mission.ticks import TickInput
from agv.vision import JunctionType, LineObservation

J = JunctionConfig()  # debounce 3 frames, window 80 mm, junction first seen 155.2 mm ahead


def observation(
    *, left: bool = False, right: bool = False, terminal: bool = False, coverage: float = 0.2
) -> LineObservation:
    obs = LineObservation()
    obs.path_found = not terminal
    obs.junction = JunctionType.t_junction if (left or right) else JunctionType.none
    obs.left_exit, obs.right_exit, obs.terminal, obs.coverage = left, right, terminal, coverage
    return obs


def tick(travelled_mm: float, obs: LineObservation | None) -> TickInput:
    return TickInput(0.0, 1.0 / 30.0, obs, Pose(0.0, 0.0, 0.0), travelled_mm)


def test_junction_shows_only_the_exit_the_action_needs() -> None:
    left = observation(left=True)
    assert junction_shows(left, Action.LEFT) and not junction_shows(left, Action.RIGHT)
    assert junction_shows(left, Action.STRAIGHT)  # straight on: any branch marks the junction
    assert not junction_shows(observation(), Action.STRAIGHT)
    lost = observation(left=True)
    lost.path_found = False
    assert not junction_shows(lost, Action.LEFT)


def test_a_junction_with_an_exit_the_map_has_not_there_is_not_it() -> None:
    """A dark band across the whole view (a shadow's edge, a flicker band) shows both exits:
    at a T with only a right branch that is not the junction."""
    both = observation(left=True, right=True)
    assert not junction_shows(both, Action.RIGHT, (Action.STRAIGHT, Action.RIGHT))
    assert junction_shows(both, Action.RIGHT, (Action.LEFT, Action.RIGHT))
    assert junction_shows(observation(right=True), Action.RIGHT, (Action.STRAIGHT, Action.RIGHT))
    assert not junction_shows(both, Action.STRAIGHT, (Action.STRAIGHT, Action.RIGHT))


def test_a_junction_is_confirmed_on_the_third_frame_with_its_first_sight() -> None:
    watch = LandmarkWatch(LandmarkKind.junction(Action.LEFT, J), at_mm=500.0, window_mm=80.0)
    first_sight_s_mm = 500.0 - J.lookahead_mm
    s_mm = first_sight_s_mm - 100.0  # before the window: a branch there is not this junction
    assert watch.update(tick(s_mm, observation(left=True)), s_mm, 150.0, far_mm=80.0) is None
    assert not watch.in_window and not watch.sighted
    assert watch.ahead_mm == pytest.approx(100.0)
    sightings = []
    for k, speed in enumerate((120.0, 110.0, 100.0)):
        s_mm = first_sight_s_mm - 10.0 + 5.0 * k
        sightings.append(watch.update(tick(s_mm, observation(left=True)), s_mm, speed, 80.0))
    assert sightings[:2] == [None, None]
    confirmed = sightings[2]
    assert confirmed is not None
    assert confirmed.first_travelled_mm == first_sight_s_mm - 10.0
    assert confirmed.first_speed_mm_s == 120.0
    assert confirmed.since_mm == pytest.approx(10.0)
    s_mm = first_sight_s_mm + 5.0
    assert watch.update(tick(s_mm, observation(left=True)), s_mm, 100.0, 80.0) is None  # once


def test_a_branch_that_loses_the_tape_contrast_is_a_shadow_not_the_junction() -> None:
    """A shadow entering the view from the side shows as an exit, but its floor joins the dark
    class: the contrast falls below 88 % of the plain tape's, and the run never confirms; the
    same exit with the tape's contrast does."""
    for contrast, confirmed in ((80.0, False), (98.0, True)):
        watch = LandmarkWatch(LandmarkKind.junction(Action.RIGHT, J), 500.0, 80.0)
        at = 500.0 - J.lookahead_mm
        plain = observation()
        plain.contrast = 100.0
        for k in range(5):
            watch.update(tick(at - 60.0 + k, plain), at - 60.0 + k, 90.0, 80.0)
        assert watch.tape_contrast == pytest.approx(100.0)
        exit_ = observation(right=True)
        exit_.contrast = contrast
        results = [watch.update(tick(at + k, exit_), at + k, 90.0, 80.0) for k in range(4)]
        assert any(r is not None for r in results) == confirmed


def test_a_missing_frame_breaks_a_junction_run_but_not_a_terminal_run() -> None:
    junction = LandmarkWatch(LandmarkKind.junction(Action.RIGHT, J), 500.0, 80.0)
    terminal = LandmarkWatch(LandmarkKind.terminal(J), 500.0, 80.0)
    seen_j, seen_t = observation(right=True), observation(terminal=True)
    at_j, at_t = 500.0 - J.lookahead_mm, 500.0 - J.terminal_lookahead_mm
    frames = [seen_j, None, seen_j, seen_j, seen_j]
    results = [
        junction.update(tick(at_j + k, f), at_j + k, 90.0, 80.0) for k, f in enumerate(frames)
    ]
    frames = [seen_t, None, seen_t, seen_t, seen_t]
    ends = [terminal.update(tick(at_t + k, f), at_t + k, 90.0) for k, f in enumerate(frames)]
    junction_sighting, terminal_sighting = results[-1], ends[-1]
    assert results[:-1] == [None] * 4 and ends[:-1] == [None] * 4
    assert junction_sighting is not None and terminal_sighting is not None
    assert junction_sighting.first_travelled_mm == at_j + 2.0  # the run began again after it
    assert terminal_sighting.first_travelled_mm == at_t  # the first sight before the gap holds


def test_a_frame_without_it_ends_the_run_for_both_kinds() -> None:
    for kind, seen in (
        (LandmarkKind.junction(Action.LEFT, J), observation(left=True)),
        (LandmarkKind.terminal(J), observation(terminal=True)),
    ):
        watch = LandmarkWatch(kind, 500.0, 80.0)
        at = 500.0 - kind.lookahead_mm
        for k, obs in enumerate([seen, seen, observation(), seen, seen]):
            assert watch.update(tick(at + k, obs), at + k, 90.0, 80.0) is None
        assert watch.sighted  # a new run from the fourth frame
        sighting = watch.update(tick(at + 5.0, seen), at + 5.0, 90.0, 80.0)
        assert sighting is not None and sighting.first_travelled_mm == at + 3.0


def test_the_window_closes_far_mm_after_the_first_sight_and_then_it_is_left_behind() -> None:
    watch = LandmarkWatch(LandmarkKind.junction(Action.LEFT, J), 500.0, 80.0)
    first_sight_s_mm = 500.0 - J.lookahead_mm
    s_mm = first_sight_s_mm + 100.0
    watch.update(tick(s_mm, observation(left=True)), s_mm, 90.0, far_mm=80.0)
    assert not watch.in_window and not watch.seen and watch.left_behind(80.0)
    watch.update(tick(s_mm, observation(left=True)), s_mm, 90.0, far_mm=120.0)  # slip: wider
    assert watch.in_window and watch.seen and not watch.left_behind(120.0)


def test_the_terminal_window_has_no_far_edge() -> None:
    watch = LandmarkWatch(LandmarkKind.terminal(J), 500.0, 80.0)
    s_mm = 1e4  # far past the end
    watch.update(tick(s_mm, observation(terminal=True)), s_mm, 40.0)
    assert watch.in_window and watch.seen and watch.ahead_mm < 0.0
    assert math.isinf(LandmarkWatch(LandmarkKind.terminal(J), 1.0, 1.0).to_go_mm)


def test_tape_coverage_learns_before_the_window_and_tells_dark_ahead_inside_it() -> None:
    tape = TapeCoverage(J)  # prior 0.2, weight 0.2, dark ahead beyond 1.3 x the mean
    assert tape.mean == 0.2
    assert not tape.dark_ahead(observation(coverage=0.1), in_window=False)
    assert tape.mean == pytest.approx(0.18)
    assert not tape.dark_ahead(observation(coverage=0.23), in_window=True)  # 0.23 < 0.234
    assert tape.dark_ahead(observation(coverage=0.24), in_window=True)
    assert tape.dark_ahead(observation(coverage=0.1, left=True), in_window=True)  # a side exit
    assert tape.mean == pytest.approx(0.18)  # inside the window it learns nothing
    assert not tape.dark_ahead(None, in_window=True)
    assert not tape.dark_ahead(observation(terminal=True, coverage=0.9), in_window=True)
