"""The visual fix at a tape end (agv.mission.visual_fix, terminal_fix): the robot's pose measured
from one onboard frame against the map's tape end, checked against the simulator's truth under
every named light condition, its refusals, and how it corrects the dead reckoning."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from agv.config import VehicleConfig
from agv.map import plan_route
from agv.mission.dead_reckoning import DeadReckoning, Pose
from agv.mission.terminal_fix import apply_terminal_fix
from agv.mission.visual_fix import NoFixError, TapeEndFixer, TapeView, fix_pose
from agv.sim.config import SimConfig
from agv.sim.light_conditions import CONDITIONS, light_condition
from agv.sim.lighting import Lighting
from agv.sim.world import SimWorld

TERMINALS_X_MM = (140.0, 420.0, 700.0)  # the default map's straight branches end at y = -20
END_Y_MM = -20.0
UP_RAD = math.pi / 2  # the branches arrive heading +y


@pytest.fixture(scope="module")
def world() -> SimWorld:
    return SimWorld(None, seed=3)


@pytest.fixture(scope="module")
def fixer(world: SimWorld) -> TapeEndFixer:
    return TapeEndFixer(world.config.onboard_camera, world.cell_map.tape_width_mm)


def random_stop(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A pose where a robot stops short of a terminal: (tape end x, x, y, heading)."""
    end_x = float(rng.choice(TERMINALS_X_MM))
    ahead_mm = rng.uniform(95.0, 140.0)  # the tape end this far ahead of the track centre
    return (
        end_x,
        end_x + rng.uniform(-6.0, 6.0),
        END_Y_MM - ahead_mm,
        UP_RAD + math.radians(rng.uniform(-3.0, 3.0)),
    )


def measured_error(world: SimWorld, fixer: TapeEndFixer, rng: np.random.Generator) -> float:
    """Place the robot at a random stop, fix its pose from one frame: the miss in mm."""
    end_x, x, y, heading = random_stop(rng)
    world.set_pose(x, y, heading)
    view = fixer.measure(world.render_onboard())
    fix = fix_pose(view, (end_x, END_Y_MM), UP_RAD)
    assert abs(math.degrees(fix.heading_rad - heading)) < 0.5
    return math.hypot(fix.x_mm - x, fix.y_mm - y)


def test_the_fix_lies_within_a_millimetre_of_the_truth_in_the_nominal_light(
    world: SimWorld, fixer: TapeEndFixer
) -> None:
    rng = np.random.default_rng(11)
    errors = [measured_error(world, fixer, rng) for _ in range(12)]
    assert max(errors) < 1.0, errors
    assert float(np.median(errors)) < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CONDITIONS))
def test_the_fix_lies_within_3_mm_of_the_truth_under_every_light_condition(name: str) -> None:
    world = SimWorld(None, seed=5, config=SimConfig(light_condition=name))
    fixer = TapeEndFixer(world.config.onboard_camera, world.cell_map.tape_width_mm)
    rng = np.random.default_rng(len(name))
    errors = []
    for _ in range(5):
        world.step(float(rng.uniform(0.5, 3.0)))  # exposure steps and flicker move on
        errors.append(measured_error(world, fixer, rng))
    assert max(errors) < 3.0, errors


def test_a_view_without_the_tape_end_gives_no_fix(world: SimWorld, fixer: TapeEndFixer) -> None:
    world.set_pose(-100.0, -400.0, 0.0)  # mid-stretch: the tape runs on past the view
    with pytest.raises(NoFixError, match="end is not in view"):
        fixer.measure(world.render_onboard())
    world.set_pose(300.0, -250.0, 0.0)  # bare floor between the branches
    with pytest.raises(NoFixError, match="tape edges found in"):
        fixer.measure(world.render_onboard())


def test_fix_pose_inverts_the_view_of_a_known_pose() -> None:
    """The tape end 110 mm ahead and 4 mm to the left, the tape turned 2 degrees: the pose
    that sees it so, and the same pose from the view turned about its rows' middle."""
    view = TapeView(110.0, 4.0 - math.tan(math.radians(2.0)) * 110.0, math.radians(2.0), 0.0,
                    30, 100.0)  # fmt: skip
    fix = fix_pose(view, (140.0, END_Y_MM), UP_RAD)
    assert fix.heading_rad == pytest.approx(UP_RAD + math.radians(2.0))
    end_seen = (
        fix.x_mm + 110.0 * math.cos(fix.heading_rad) + 4.0 * math.sin(fix.heading_rad),
        fix.y_mm + 110.0 * math.sin(fix.heading_rad) - 4.0 * math.cos(fix.heading_rad),
    )
    assert end_seen == pytest.approx((140.0, END_Y_MM), abs=1e-9)
    same = view.with_angle(view.angle_rad)
    assert same == view
    turned = view.with_angle(0.0)
    at_rows = view.lateral_mm + math.tan(view.angle_rad) * view.rows_at_mm
    assert turned.lateral_mm == pytest.approx(at_rows)


def test_the_terminal_fix_corrects_the_dead_reckoning_and_learns_the_grip(
    world: SimWorld, fixer: TapeEndFixer
) -> None:
    """The dead reckoning was corrected at J1 (an anchor on the branch) and has since driven
    318 mm by its reckoning, 270 mm in truth (15 % slip): the fix puts it at the true pose and
    the grip at 0.85."""
    leg = plan_route(world.cell_map, 1).outbound
    dr = DeadReckoning(Pose(140.0, -400.0, UP_RAD), 250.0, 150.0, 0.08)
    dr.correct(140.0, -400.0)  # the turn at J1
    dr.travelled_mm += 270.0 / 0.85
    dr.correct(141.0, -110.0, UP_RAD + 0.01)  # where the dead reckoning stopped
    dr.anchors.pop()  # ... which is no map correction
    true_y = -400.0 + 270.0
    world.set_pose(139.0, true_y, UP_RAD)
    record = apply_terminal_fix(fixer, world.render_onboard(), dr, leg, VehicleConfig())
    assert record.applied and record.residual_mm is not None and record.residual_mm < 0.1
    assert (dr.pose.x_mm, dr.pose.y_mm) == pytest.approx((139.0, true_y), abs=0.5)
    assert dr.pose.heading_rad == pytest.approx(UP_RAD, abs=math.radians(0.3))
    assert record.grip == pytest.approx(0.85, abs=0.005)
    weight = (270.0 / 0.85) / 400.0  # a stretch of 400 mm teaches the grip at full weight
    assert dr.grip == pytest.approx(1.0 + weight * (0.85 - 1.0), abs=0.005)
    assert record.correction_mm == pytest.approx(math.hypot(2.0, 20.0), abs=0.5)


def test_the_terminal_fix_refuses_a_fix_far_from_the_dead_reckoning(
    world: SimWorld, fixer: TapeEndFixer
) -> None:
    leg = plan_route(world.cell_map, 1).outbound
    dr = DeadReckoning(Pose(140.0, -300.0, UP_RAD), 250.0, 150.0, 0.08)
    world.set_pose(140.0, -130.0, UP_RAD)
    record = apply_terminal_fix(fixer, world.render_onboard(), dr, leg, VehicleConfig())
    assert not record.applied and "from the dead reckoning" in record.refused
    assert (dr.pose.x_mm, dr.pose.y_mm) == (140.0, -300.0)


def test_a_narrow_tape_width_is_refused(world: SimWorld) -> None:
    with pytest.raises(ValueError, match="tape_width_mm=5"):
        TapeEndFixer(world.config.onboard_camera, 5.0)


def test_a_dark_shadow_edge_across_the_tape_end_does_not_move_the_end() -> None:
    """The hard shadows of seed 5 at 30 % of the light: one's edge crosses T3's tape end, the
    floor beside the end lies half in it. The end is where the edges stop (before: measured
    against the floor beside the tape, the end moved 8.5 to 9.3 mm)."""
    shadows = light_condition("hard_shadows", 5).lighting
    dark = tuple(dataclasses.replace(cast, gain=0.3) for cast in shadows.casts)
    world = SimWorld(None, seed=5, config=SimConfig(lighting=Lighting(casts=dark)))
    fixer = TapeEndFixer(world.config.onboard_camera, world.cell_map.tape_width_mm)
    for x_mm, y_mm, turned_deg in ((696.2, -123.5, -0.9), (695.4, -145.2, 2.38)):
        world.set_pose(x_mm, y_mm, UP_RAD + math.radians(turned_deg))
        view = fixer.measure(world.render_onboard())
        fix = fix_pose(view, (700.0, END_Y_MM), UP_RAD)
        assert math.hypot(fix.x_mm - x_mm, fix.y_mm - y_mm) < 0.5
