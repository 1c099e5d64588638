"""The simulated cell around a fleet: where each robot starts, and the simulated person who lays
a drop area in every destination and, after each delivery, takes the object away and lays a new
one; the true drop point of every delivery the edge server hands out is kept for judging."""

from __future__ import annotations

import threading
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from agv.edge_client import Delivery
from agv.fleet.master import DeliverySource
from agv.map import CellMap
from agv.sim.drop_areas import DropAreaTruth
from agv.sim.world import SimWorld


class FleetSizeError(ValueError):
    """The map has too few dead ends for the robots asked for."""


@dataclass(frozen=True)
class StartPose:
    """Where one robot stands at start: a dead-end node, facing out of its spur."""

    node: str
    x_mm: float
    y_mm: float
    heading_rad: float


def dead_ends(cell_map: CellMap) -> list[str]:
    """The map's nodes with one tape edge, sorted."""
    return sorted(n for n in cell_map.nodes if len(cell_map.edges_at(n)) == 1)


def start_poses(cell_map: CellMap, robots: int) -> list[StartPose]:
    """Robot 0 at the source, the others at the dead ends that are not destinations first, then
    at destination terminals; FleetSizeError when the map has fewer dead ends than robots + 1
    (one must stay free for the robots to move)."""
    ends = dead_ends(cell_map)
    if robots < 1:
        raise FleetSizeError(f"robots={robots}: at least 1")
    if len(ends) < robots + 1:
        raise FleetSizeError(
            f"robots={robots}: the map {cell_map.name!r} has {len(ends)} dead ends "
            f"({', '.join(ends)}), room for at most {len(ends) - 1} robots"
        )
    terminals = set(cell_map.destinations.values())
    others = [n for n in ends if n != cell_map.source and n not in terminals]
    order = [cell_map.source, *others, *sorted(terminals)][:robots]
    return [_facing_out(cell_map, node) for node in order]


def _facing_out(cell_map: CellMap, node: str) -> StartPose:
    x_mm, y_mm = cell_map.nodes[node]
    heading = cell_map.edges_at(node)[0].heading_at(node)
    return StartPose(node, float(x_mm), float(y_mm), float(heading))


class Person:
    """The simulated person: lays the drop areas (seeded) and clears delivered objects."""

    def __init__(self, world: SimWorld, seed: int) -> None:
        self.world = world
        self.rng = np.random.default_rng([seed, 13])
        self.laid = 0

    def lay_everywhere(self) -> None:
        """A drop area in every destination."""
        for destination in sorted(self.world.cell_map.destinations):
            self.world.lay_drop_area(destination, self.rng)
            self.laid += 1

    def after_delivery(self, destination: int) -> None:
        """Take the delivered object(s) away and lay a new area in the destination."""
        self.world.clear_objects()
        self.world.lay_drop_area(destination, self.rng)
        self.laid += 1


class JudgedEdge:
    """The edge server as the master's delivery source, with the true drop area noted for each
    delivery it hands out (the truth when the master assigns the job)."""

    def __init__(self, edge: DeliverySource, world: SimWorld) -> None:
        self.edge, self.world = edge, world
        self.truth: dict[tuple[float, float], DropAreaTruth] = {}
        self.requests = 0
        self.refusals = 0
        self._lock = threading.Lock()

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        """The edge server's answer; the area lying in its destination now is recorded."""
        with self._lock:
            self.requests += 1
        try:
            answer = self.edge.delivery(exclude=exclude, destination=destination)
        except Exception:
            with self._lock:
                self.refusals += 1
            raise
        area = self.world.drop_areas.get(answer.destination)
        if area is not None:
            with self._lock:
                self.truth[(answer.drop_point_x_mm, answer.drop_point_y_mm)] = area
        return answer

    def truth_for(self, drop_point_mm: tuple[float, float] | None) -> DropAreaTruth | None:
        """The true area behind the drop point the master was given (None if unknown)."""
        if drop_point_mm is None:
            return None
        with self._lock:
            return self.truth.get(drop_point_mm)
