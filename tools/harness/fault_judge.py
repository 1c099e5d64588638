"""The verdict on a fault scenario, from the simulation's ground truth only: is the robot
stopped, is the object where it belongs (placed in its area, or still held), did the job do
what it should have."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from shapely.geometry import Point

from agv.map import wrap_angle
from agv.sim.drop_areas import DropAreaTruth
from agv.sim.world import PlacedObject, SimWorld

Outcome = Literal["recovered", "safe_stop", "failed"]

OBJECT_HALF_MM = 15.0  # half the placed block's side (SimConfig.object_size_mm = 30)
MIN_TOLERANCE_MM = 5.0
SETTLE_S = 0.5  # the motors' lag dies out (6 time constants)
STILL_S = 0.5  # then the robot must not move at all for this long
STILL_MM = 0.5
STILL_SPEED_MM_S = 0.5


@dataclass(frozen=True)
class FaultOutcome:
    """One fault's result: recovered (delivered despite it), safe_stop (aborted, stopped,
    nothing dropped wrongly) or failed (anything else), with the checks that decided it."""

    name: str
    outcome: Outcome
    detail: str
    sim_time_s: float
    checks: dict[str, bool] = field(default_factory=dict)


@dataclass(frozen=True)
class JobTruth:
    """What the judge needs about one job: the mission's own claims and the world's truth."""

    delivered: bool  # the mission says it delivered
    placed_by_mission: bool  # the mission opened the gripper over a drop point
    holding: bool  # the sim's gripper holds the object now
    new_objects: tuple[PlacedObject, ...]  # objects the world received during the job
    area: DropAreaTruth | None  # where the object should go


def robot_stopped(world: SimWorld) -> dict[str, bool]:
    """Checks that the wheels are off now and the robot stays put (steps the world, the
    commands left as the mission left them)."""
    commanded_off = world.wheel_commands == (0.0, 0.0)
    world.step(SETTLE_S)
    before = world.pose
    world.step(STILL_S)
    after = world.pose
    moved_mm = math.hypot(after.x_mm - before.x_mm, after.y_mm - before.y_mm)
    turned_rad = abs(wrap_angle(after.heading_rad - before.heading_rad))
    speeds = world.track_speeds_mm_s
    return {
        "wheels_commanded_off": commanded_off,
        "robot_still": moved_mm < STILL_MM and turned_rad < 1e-3,
        "tracks_at_rest": max(abs(v) for v in speeds) < STILL_SPEED_MM_S,
    }


def object_checks(job: JobTruth) -> dict[str, bool]:
    """Placed once, in its area and close to the true drop point when placed; else held and
    nothing in the world."""
    if not job.placed_by_mission:
        return {"nothing_placed": not job.new_objects, "object_still_held": job.holding}
    right = False
    if len(job.new_objects) == 1 and job.area is not None:
        placed = job.new_objects[0].placed_mm
        close = math.dist(placed, job.area.drop_point_mm) <= place_tolerance_mm(job.area)
        right = close and bool(job.area.polygon_mm.contains(Point(placed)))
    return {"placed_once_in_its_area": right, "gripper_empty": not job.holding}


def place_tolerance_mm(area: DropAreaTruth) -> float:
    """How far from the true drop point an object may land: the block then lies wholly inside
    the area's largest inscribed circle, so inside the area."""
    return max(MIN_TOLERANCE_MM, area.radius_mm - OBJECT_HALF_MM)


def placement_error_mm(job: JobTruth) -> float | None:
    """Distance of the (single) placed object from the true drop point, if one was placed."""
    if len(job.new_objects) != 1 or job.area is None:
        return None
    return math.dist(job.new_objects[0].placed_mm, job.area.drop_point_mm)


def judge(
    name: str,
    world: SimWorld,
    job: JobTruth,
    detail: str,
    sim_time_s: float,
    extra_checks: dict[str, bool] | None = None,
) -> FaultOutcome:
    """The outcome of a scenario: every check must hold; then delivered -> recovered,
    aborted -> safe_stop. Any failed check -> failed."""
    checks = {**robot_stopped(world), **object_checks(job), **(extra_checks or {})}
    if not all(checks.values()):
        bad = ", ".join(k for k, ok in checks.items() if not ok)
        return FaultOutcome(name, "failed", f"{detail} [failed: {bad}]", sim_time_s, checks)
    outcome: Outcome = "recovered" if job.delivered else "safe_stop"
    return FaultOutcome(name, outcome, detail, sim_time_s, checks)
