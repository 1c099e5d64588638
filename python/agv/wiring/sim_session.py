"""A run of delivery jobs in the simulated cell, with the simulated human and the ground truth.

Before each job the human lays a new drop area (seeded): the first jobs go to every destination
once in a shuffled order, as in the paper's demo, later ones to random destinations. Served
destinations still hold their old area, so they are passed to the edge server as exclude=.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from shapely.geometry import LineString, Point

from agv.hardware.sim import SimArm
from agv.map import plan_route
from agv.mission.job import JobResult, MissionRunner, TickRecord
from agv.report import JobReport
from agv.sim.lighting import random_lighting
from agv.sim.world import SimWorld
from agv.wiring.job_report import robot_report


def _outline(polygon: Any) -> list[tuple[float, float]]:
    """The exterior ring of a drop area (its largest part), for the placement figure."""
    if hasattr(polygon, "geoms"):
        polygon = max(polygon.geoms, key=lambda g: g.area)
    return [(float(x), float(y)) for x, y in polygon.exterior.coords]


def _outcome_text(report: JobReport) -> str:
    """One progress line about a finished job."""
    if not report.delivered:
        return f"FAILED after {report.job_time_s:.1f} s: {report.reason}"
    return (
        f"delivered to destination {report.destination}, placement error "
        f"{report.placement_error_mm:.1f} mm, {report.job_time_s:.1f} s"
    )


def human_destinations(jobs: int, seed: int) -> list[int]:
    """Where the simulated human lays each job's area: 1..4 shuffled, then random ones."""
    rng = np.random.default_rng([seed, 7])
    order: list[int] = []
    while len(order) < jobs:
        order.extend(int(k) for k in rng.permutation([1, 2, 3, 4]))
    return order[:jobs]


class SimSession:
    """Runs jobs on a SimWorld with the human scenario; collects truth for each job."""

    def __init__(
        self,
        world: SimWorld,
        runner: MissionRunner,
        seed: int,
        lighting_changes: bool = False,
        progress: Callable[[str], None] = lambda _m: None,
    ) -> None:
        self.world = world
        self.runner = runner
        self.seed = seed
        self.lighting_changes = lighting_changes
        self.progress = progress
        self.served: set[int] = set()
        # areas the human laid when asked (the dashboard's button), each awaiting its job
        self.requested_areas: dict[int, Any] = {}
        self.job_listeners: list[Callable[[int, int, Any], None]] = []  # (index, k, area)
        # called with each finished job's report.json entry (the dashboard's results table)
        self.report_listeners: list[Callable[[dict[str, Any]], None]] = []
        self.should_stop: Callable[[], bool] = lambda: False  # the operator's stop
        self._current_k: int | None = None  # the destination of the job under way
        self._true_path: list[tuple[float, float]] = []
        runner.tick_listeners.append(self._record)
        arm = runner.robot.arm
        if not isinstance(arm, SimArm):
            raise TypeError(f"a SimSession needs the sim backend's arm, got {type(arm).__name__}")
        self.arm = arm

    def _record(self, record: TickRecord) -> None:
        pose = self.world.pose
        self._true_path.append((pose.x_mm, pose.y_mm))

    def run(self, jobs: int) -> list[JobReport]:
        """Run the jobs; each report holds the truth and the errors."""
        reports = []
        for index, human_k in enumerate(human_destinations(jobs, self.seed), start=1):
            if self.should_stop():
                break
            reports.append(self.run_job(index, human_k))
        return reports

    def lay_requested_area(self, rng: np.random.Generator) -> int:
        """The human lays an area now in a random destination neither served nor being served
        (one without a waiting area if possible); a later job goes there. Returns it."""
        busy = self.served | ({self._current_k} if self._current_k is not None else set())
        free = [k for k in self.world.cell_map.destinations if k not in busy]
        waiting = [k for k in free if k not in self.requested_areas]
        others = [k for k in self.world.cell_map.destinations if k != self._current_k]
        choices = waiting or free or others
        k = int(rng.choice(choices))
        if k in self.served:
            self.world.clear_objects()
            self.served.discard(k)
        self.requested_areas[k] = self.world.lay_drop_area(k, rng)
        return k

    def run_job(self, index: int, human_k: int) -> JobReport:
        """Lay the human's area in destination human_k, then run one job."""
        rng = np.random.default_rng([self.seed, index])
        if self.lighting_changes:
            self.world.set_lighting(random_lighting(rng, 1.0))
        if self.requested_areas:
            human_k = next(iter(self.requested_areas))
            area = self.requested_areas.pop(human_k)
            self.progress(f"job {index}: to the area laid on request in destination {human_k}")
        else:
            if human_k in self.served:
                self.world.clear_objects()
            area = self.world.lay_drop_area(human_k, rng)
            self.served.discard(human_k)
            self.progress(f"job {index}: the human lays a drop area in destination {human_k}")
        for listener in self.job_listeners:
            listener(index, human_k, area)
        placed_before = len(self.arm.placed)
        self._true_path = []
        self._current_k = human_k
        try:
            result = self.runner.run_job(index, exclude=sorted(self.served))
        finally:
            self._current_k = None
        chosen = result.destination
        if chosen is not None and chosen != human_k and chosen in self.requested_areas:
            # the edge server chose another waiting area: that one was this job's
            self.requested_areas[human_k] = area
            human_k, area = chosen, self.requested_areas.pop(chosen)
        placed = self.arm.placed[placed_before:]
        report = self._report(result, human_k, area, placed[-1].placed_mm if placed else None)
        for report_listener in self.report_listeners:
            report_listener(report.as_json())
        if result.destination is not None and result.drop_point_mm is not None:
            self.served.add(result.destination)
        self.progress(f"job {index}: {_outcome_text(report)}")
        if not result.delivered and not self.should_stop():
            self.progress(f"job {index}: the human carries the robot back to the source")
            self.put_back_at_source()
        return report

    def put_back_at_source(self) -> None:
        """After a failed job the human puts the robot back at the source, gripper empty."""
        x_mm, y_mm, heading_rad = self.world.cell_map.source_pose()
        self.world.set_pose(x_mm, y_mm, heading_rad)
        self.arm.holding = False
        self.runner.holding = False
        self.runner.reset_pose(x_mm, y_mm, heading_rad)

    def _report(
        self, result: JobResult, human_k: int, area: Any, placed: tuple[float, float] | None
    ) -> JobReport:
        truth = (float(area.drop_point_mm[0]), float(area.drop_point_mm[1]))
        placement_error = None if placed is None else math.dist(placed, truth)
        edge_error = (
            None if result.drop_point_mm is None else math.dist(result.drop_point_mm, truth)
        )
        inside = placed is not None and area.polygon_mm.contains(Point(placed))
        delivered = result.delivered and result.destination == human_k and inside
        reason = result.reason
        if result.delivered and not delivered:
            reason = (
                "object not inside the drop area"
                if result.destination == human_k
                else (f"edge chose destination {result.destination}, the area is in {human_k}")
            )
        return dataclasses.replace(
            robot_report(result),
            human_destination=human_k,
            true_drop_point_mm=truth,
            true_radius_mm=float(area.radius_mm),
            placed_mm=placed,
            placement_error_mm=placement_error,
            edge_error_mm=edge_error,
            delivered=delivered,
            reason=reason,
            tracking_rms_mm=self._tracking_rms(result),
            true_path_mm=list(self._true_path),
            true_area_mm=_outline(area.polygon_mm),
        )

    def _tracking_rms(self, result: JobResult) -> float | None:
        """RMS distance of the true track centre from the route's tape while driving."""
        if result.destination is None or not self._true_path:
            return None
        route = plan_route(self.world.cell_map, result.destination)
        tape = LineString(np.vstack([route.outbound.polyline_mm, route.back.polyline_mm]))
        d = np.array([tape.distance(Point(p)) for p in self._true_path[::3]])
        return float(np.sqrt(np.mean(d * d)))
