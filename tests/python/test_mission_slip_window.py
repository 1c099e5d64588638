"""The junction window's slip allowance (junction_debounce.slip_extra_mm, route_runner's
slip_room_mm) and how the dead reckoning learns the grip (dead_reckoning.learn_grip)."""

from __future__ import annotations

import numpy as np
import pytest

from agv.config import AgvConfig, ConfigError, apply_overrides
from agv.map import Action, Leg, RouteStep, plan_route
from agv.map.checks import MIN_JUNCTION_SPACING_MM
from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.junction_debounce import slip_extra_mm
from agv.mission.route_runner import slip_room_mm
from agv.sim.world import SimWorld


def test_slip_extra_is_the_allowance_times_the_distance_driven_up_to_the_room() -> None:
    assert slip_extra_mm(400.0, 0.3, 500.0) == pytest.approx(120.0)
    assert slip_extra_mm(400.0, 0.3, 90.0) == 90.0  # capped
    assert slip_extra_mm(-5.0, 0.3, 90.0) == 0.0  # never a narrower window
    assert slip_extra_mm(400.0, 0.0, 90.0) == 0.0  # allowance 0: the old +-window_mm
    with pytest.raises(ValueError, match="slip_allowance 1.0"):
        slip_extra_mm(400.0, 1.0, 90.0)


def test_the_config_refuses_an_allowance_outside_0_to_1() -> None:
    assert AgvConfig().junction.slip_allowance == 0.3
    with pytest.raises(ConfigError, match=r"junction.slip_allowance=1.2"):
        apply_overrides(AgvConfig(), ["junction.slip_allowance=1.2"])


def straight_leg(junction_spacing_mm: float, count: int, tail_mm: float) -> Leg:
    """A straight leg along +x: `count` junctions `junction_spacing_mm` apart, then the end."""
    first_mm = 400.0
    steps = tuple(
        RouteStep(f"J{i + 1}", (first_mm + i * junction_spacing_mm, 0.0), Action.STRAIGHT,
                  0.0, 0.0, first_mm + i * junction_spacing_mm, (Action.LEFT,))
        for i in range(count)
    )  # fmt: skip
    length_mm = first_mm + (count - 1) * junction_spacing_mm + tail_mm
    polyline = np.array([[0.0, 0.0], [length_mm, 0.0]])
    return Leg("S", "T", steps, polyline, length_mm, 0.0)


def far_edge_mm(config: AgvConfig, step: RouteStep, extra_mm: float) -> float:
    """Dead-reckoned arc position where the widened window of step closes."""
    j = config.junction
    return step.distance_mm - j.lookahead_mm + j.window_mm + extra_mm


@pytest.mark.parametrize("spacing_mm", [MIN_JUNCTION_SPACING_MM, 280.0, 600.0])
def test_the_widened_window_never_reaches_the_next_junctions_window(spacing_mm: float) -> None:
    config = AgvConfig()
    j = config.junction
    leg = straight_leg(spacing_mm, 3, tail_mm=380.0)
    for step, after in zip(leg.steps, leg.steps[1:], strict=False):
        room_mm = slip_room_mm(config.junction, leg, step)
        # however far the robot has driven, the window stops at the next junction's own one
        widest_mm = far_edge_mm(config, step, slip_extra_mm(1e6, 0.99, room_mm))
        next_near_edge_mm = after.distance_mm - j.lookahead_mm - j.window_mm
        # slip leaves the truth short of the dead reckoning: the camera is then at least
        # window_mm before the point where the next branch first shows
        assert widest_mm == pytest.approx(next_near_edge_mm)
    # at the map checks' minimum spacing: 250 - 2 x 80 = 90 mm of room
    if spacing_mm == MIN_JUNCTION_SPACING_MM:
        assert slip_room_mm(config.junction, leg, leg.steps[0]) == pytest.approx(90.0)
    # the last junction's window stops at the terminal's near edge
    last = leg.steps[-1]
    widest_mm = far_edge_mm(config, last, slip_room_mm(config.junction, leg, last))
    assert widest_mm == pytest.approx(leg.length_mm - j.terminal_lookahead_mm - j.window_mm)


def test_junctions_closer_than_two_windows_get_no_widening() -> None:
    config = AgvConfig()
    leg = straight_leg(150.0, 2, tail_mm=380.0)
    assert slip_room_mm(config.junction, leg, leg.steps[0]) == 0.0


def test_on_the_default_map_the_window_to_j1_may_grow_by_120_mm() -> None:
    route = plan_route(SimWorld(None, seed=1).cell_map, 4)  # S -> J1 -> J2 -> J3 -> T4
    config = AgvConfig()
    rooms = [slip_room_mm(config.junction, route.outbound, s) for s in route.outbound.steps]
    assert rooms[:2] == [pytest.approx(280.0 - 160.0)] * 2
    assert rooms[2] > 0.0


def test_the_grip_is_a_running_mean_but_a_jump_over_0_2_is_taken_whole() -> None:
    dr = DeadReckoning(Pose(0.0, 0.0, 0.0), 250.0, 150.0, lag_s=0.0)
    limits = (0.7, 1.05)
    dr.learn_grip(map_mm=405.0, driven_mm=450.0, weight=0.5, limits=limits)
    assert dr.grip == pytest.approx(0.95)  # measured 0.9: within noise, halfway
    dr.learn_grip(map_mm=405.0 * 0.72 / 0.95, driven_mm=405.0, weight=0.5, limits=limits)
    assert dr.grip == pytest.approx(0.72)  # measured 0.72, 0.23 off: the grip changed
    dr.learn_grip(map_mm=100.0, driven_mm=1000.0, weight=0.5, limits=limits)
    assert dr.grip == 0.7  # clamped
