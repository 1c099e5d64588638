"""Route planning on the map's graph: the action at each junction from the source to a terminal.

The node path by breadth-first search (the map is a tree: the path is unique); each junction's
action from the turn between the arriving and the leaving tape heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from agv.map.frames import wrap_angle
from agv.map.model import CellMap, Edge

STRAIGHT_LIMIT_RAD = math.radians(30.0)


class Action(StrEnum):
    """What the robot does at a junction. Left/right are physical (seen from above)."""

    STRAIGHT = "straight"
    LEFT = "left"
    RIGHT = "right"


@dataclass(frozen=True)
class RouteStep:
    """One junction on a route: where, the action, the headings and the branches seen there."""

    junction: str
    position_mm: tuple[float, float]
    action: Action
    heading_in_rad: float
    heading_out_rad: float
    distance_mm: float  # along the route from its start to this junction
    branches: tuple[Action, ...]  # exits other than the way back, relative to arrival


@dataclass(frozen=True)
class Leg:
    """One direction of travel: the junction steps, the end node and the dense polyline."""

    start: str
    end: str
    steps: tuple[RouteStep, ...]
    polyline_mm: np.ndarray = field(repr=False)
    length_mm: float
    end_heading_rad: float


@dataclass(frozen=True)
class Route:
    """Source -> destination k (outbound), U-turn at the terminal, and terminal -> source (back)."""

    destination: int
    terminal: str
    terminal_mm: tuple[float, float]
    outbound: Leg
    back: Leg


class RouteError(ValueError):
    """No route to the requested destination."""


def plan_route(cell_map: CellMap, destination: int) -> Route:
    """Plan the route from the source to destination k and the way back after a U-turn."""
    if destination not in cell_map.destinations:
        raise RouteError(f"destination {destination!r} is not in map '{cell_map.name}' (1..4)")
    terminal = cell_map.destinations[destination]
    return Route(
        destination=destination,
        terminal=terminal,
        terminal_mm=cell_map.nodes[terminal],
        outbound=leg_along(cell_map, plan_path(cell_map, cell_map.source, terminal)),
        back=leg_along(cell_map, plan_path(cell_map, terminal, cell_map.source)),
    )


def plan_path(cell_map: CellMap, start: str, goal: str) -> list[str]:
    """The node names on the shortest drivable path (fewest nodes) from start to goal."""
    for name in (start, goal):
        if name not in cell_map.nodes:
            raise RouteError(f"node {name!r} is not in map '{cell_map.name}'")
    return _node_path(cell_map, start, goal)


def leg_along(cell_map: CellMap, nodes: list[str]) -> Leg:
    """The leg through the given node sequence (each consecutive pair joined by a path)."""
    if len(nodes) < 2:
        raise RouteError(f"a leg needs at least two nodes, got {nodes}")
    return _leg(cell_map, nodes)


def turn_action(turn_rad: float) -> Action:
    """Classify a heading change (cell z points down, so a growing heading is a right turn)."""
    if abs(turn_rad) < STRAIGHT_LIMIT_RAD:
        return Action.STRAIGHT
    return Action.RIGHT if turn_rad > 0.0 else Action.LEFT


def _node_path(cell_map: CellMap, start: str, goal: str) -> list[str]:
    """Return the node names on the path from start to goal with the fewest nodes, by
    breadth-first search over the paths a robot may drive (one-way paths one way only)."""
    parent: dict[str, str | None] = {start: None}
    todo = [start]
    while todo:
        node = todo.pop(0)
        for e in cell_map.edges_at(node):
            nxt = e.other(node)
            if e.leads_from(node) and nxt not in parent:
                parent[nxt] = node
                todo.append(nxt)
    if goal not in parent:
        raise RouteError(f"node '{goal}' is not reachable from '{start}'")
    path: list[str] = []
    at: str | None = goal
    while at is not None:
        path.append(at)
        at = parent[at]
    return path[::-1]


def _edge(cell_map: CellMap, a: str, b: str) -> tuple[Edge, np.ndarray]:
    """Return the edge between a and b and its points oriented from a to b."""
    for e in cell_map.edges_at(a):
        if e.other(a) == b:
            if not e.leads_from(a):
                raise RouteError(f"the path from '{e.a}' to '{e.b}' is one-way: not from '{a}'")
            return e, (e.points_mm if e.a == a else e.points_mm[::-1])
    raise RouteError(f"no path between '{a}' and '{b}'")


def _leg(cell_map: CellMap, nodes: list[str]) -> Leg:
    """Build one leg along the given node sequence."""
    steps, pieces, travelled = [], [], 0.0
    for i in range(len(nodes) - 1):
        edge, pts = _edge(cell_map, nodes[i], nodes[i + 1])
        pieces.append(pts if i == 0 else pts[1:])
        travelled += edge.length_mm
        if i + 2 < len(nodes) and len(cell_map.edges_at(nodes[i + 1])) >= 3:
            steps.append(_step(cell_map, nodes[i], nodes[i + 1], nodes[i + 2], pts, travelled))
    poly = np.vstack(pieces)
    d = poly[-1] - poly[-2]
    return Leg(nodes[0], nodes[-1], tuple(steps), poly, travelled, math.atan2(d[1], d[0]))


def _step(
    cell_map: CellMap, prev: str, node: str, nxt: str, pts_in: np.ndarray, distance_mm: float
) -> RouteStep:
    """Describe the junction `node` reached from `prev` and left toward `nxt`."""
    d = pts_in[-1] - pts_in[-2]
    heading_in = math.atan2(float(d[1]), float(d[0]))
    out_edge, _ = _edge(cell_map, node, nxt)
    heading_out = out_edge.heading_at(node)
    branches = sorted(
        (
            turn_action(wrap_angle(e.heading_at(node) - heading_in))
            for e in cell_map.edges_at(node)
            if e.other(node) != prev
        ),
        key=lambda a: list(Action).index(a),
    )
    return RouteStep(
        node,
        cell_map.nodes[node],
        turn_action(wrap_angle(heading_out - heading_in)),
        heading_in,
        heading_out,
        distance_mm,
        tuple(branches),
    )
