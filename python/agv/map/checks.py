"""Validation of a parsed map: each problem with its key path, line and reason."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agv.map.model import (
    SQUARE_COUNT,
    CellMap,
    Edge,
    MapProblem,
    quarter_offset,
    round_corners,
)
from agv.map.yaml_places import Place, place_text

MIN_JUNCTION_SPACING_MM = 250.0
MIN_GAP_END_MM = 50.0  # a tape gap keeps this far from the path's ends (junctions, terminals)
ANGLE_TOLERANCE_RAD = math.radians(5.0)


class MapChecker:
    """Collects problems while turning the plain YAML value into a CellMap."""

    def __init__(self, lines: dict[Place, int]) -> None:
        self.lines = lines
        self.problems: list[MapProblem] = []

    def fail(self, place: Place, reason: str) -> None:
        """Record a problem at place, with the YAML line of the place or its nearest parent."""
        line = next(
            (self.lines[place[:n]] for n in range(len(place), -1, -1) if place[:n] in self.lines),
            None,
        )
        self.problems.append(MapProblem(place_text(place), line, reason))

    def number(self, value: Any, place: Place, positive: bool = True) -> float | None:
        """Return value as a float (> 0 when positive), or record a problem and return None."""
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            self.fail(place, f"expected a number, got {value!r}")
            return None
        if positive and value <= 0:
            self.fail(place, f"must be > 0, got {value!r}")
            return None
        return float(value)

    def point(self, value: Any, place: Place) -> tuple[float, float] | None:
        """Return value as (x_mm, y_mm), or record a problem and return None."""
        if not (isinstance(value, list) and len(value) == 2):
            self.fail(place, f"expected [x_mm, y_mm], got {value!r}")
            return None
        x, y = (self.number(v, (*place, i), positive=False) for i, v in enumerate(value))
        return None if x is None or y is None else (x, y)

    def build(self, data: Any, source: str) -> CellMap | None:
        """Return the CellMap of the parsed YAML value, or None when any problem was recorded."""
        if not isinstance(data, dict):
            self.fail((), f"expected a mapping at the top, got {type(data).__name__}")
            return None
        for key in ("name", "tape_width_mm", "nodes", "paths", "source", "destinations"):
            if key not in data:
                self.fail((), f"missing required key '{key}'")
        known = {
            "name",
            "tape_width_mm",
            "marker_spacing_mm",
            "marker_diameter_mm",
            "nodes",
            "paths",
            "source",
            "destinations",
        }
        for key in data:
            if key not in known:
                self.fail((key,), f"unknown key '{key}' (known: {', '.join(sorted(known))})")
        if self.problems:
            return None
        tape = self.number(data["tape_width_mm"], ("tape_width_mm",))
        spacing = self.number(data.get("marker_spacing_mm", 280.0), ("marker_spacing_mm",))
        diameter = self.number(data.get("marker_diameter_mm", 30.0), ("marker_diameter_mm",))
        nodes = self.nodes(data["nodes"])
        edges = self.paths(data["paths"], nodes)
        src = self.node_ref(data["source"], ("source",), nodes)
        dests = self.destinations(data["destinations"], nodes)
        if self.problems or tape is None or spacing is None or diameter is None or src is None:
            return None
        cell = CellMap(
            str(data["name"]), source, tape, spacing, diameter, nodes, tuple(edges), src, dests
        )
        self.topology(cell)
        return cell

    def nodes(self, value: Any) -> dict[str, tuple[float, float]]:
        """Return the named nodes (x_mm, y_mm); record each bad or misplaced one."""
        if not isinstance(value, dict) or not value:
            self.fail(("nodes",), "expected a non-empty mapping name -> [x_mm, y_mm]")
            return {}
        out = {}
        for name, pos in value.items():
            pt = self.point(pos, ("nodes", name))
            if pt is not None:
                if pt[1] >= 0.0:
                    self.fail(("nodes", name), f"y_mm={pt[1]} must be < 0 (paths lie at y < 0)")
                out[str(name)] = pt
        return out

    def node_ref(self, value: Any, place: Place, nodes: dict[str, Any]) -> str | None:
        """Return value when it names a node, else record a problem and return None."""
        if not isinstance(value, str) or value not in nodes:
            self.fail(place, f"unknown node {value!r} (nodes: {', '.join(nodes)})")
            return None
        return value

    def paths(self, value: Any, nodes: dict[str, tuple[float, float]]) -> list[Edge]:
        """Return the tape edges of the paths list; record each bad path."""
        if not isinstance(value, list) or not value:
            self.fail(("paths",), "expected a non-empty list of {points: [...]}")
            return []
        edges = []
        for i, item in enumerate(value):
            edge = self.path(item, ("paths", i), nodes)
            if edge is not None:
                edges.append(edge)
        return edges

    def path(self, item: Any, place: Place, nodes: dict[str, tuple[float, float]]) -> Edge | None:
        """Return one path as an Edge with rounded corners, or record a problem and return None."""
        if not isinstance(item, dict) or not isinstance(item.get("points"), list):
            self.fail(place, f"expected {{points: [NODE, ..., NODE]}}, got {item!r}")
            return None
        raw = item["points"]
        if len(raw) < 2:
            self.fail((*place, "points"), f"needs at least 2 points, got {len(raw)}")
            return None
        pts: list[tuple[float, float]] = []
        for j, p in enumerate(raw):
            at = (*place, "points", j)
            if j in (0, len(raw) - 1) and not isinstance(p, str):
                self.fail(at, f"a path must start and end at a named node, got {p!r}")
                return None
            pt = nodes.get(p) if isinstance(p, str) else self.point(p, at)
            if pt is None:
                if isinstance(p, str):
                    self.fail(at, f"unknown node {p!r}")
                return None
            if pt[1] >= 0.0:
                self.fail(at, f"y_mm={pt[1]} must be < 0 (paths lie at y < 0)")
            pts.append(pt)
        radius = self.number(
            item.get("corner_radius_mm", 0.0), (*place, "corner_radius_mm"), positive=False
        )
        try:
            dense = round_corners(np.array(pts, dtype=np.float64), radius or 0.0)
        except ValueError as exc:
            self.fail((*place, "corner_radius_mm"), str(exc))
            return None
        length = float(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum())
        gaps = self.gaps(item.get("gaps_mm", []), (*place, "gaps_mm"), length)
        if gaps is None:
            return None
        one_way = item.get("one_way", False)
        if not isinstance(one_way, bool):
            self.fail((*place, "one_way"), f"expected true or false, got {one_way!r}")
            return None
        return Edge(raw[0], raw[-1], dense, length, gaps, one_way)

    def gaps(
        self, value: Any, place: Place, length_mm: float
    ) -> tuple[tuple[float, float], ...] | None:
        """Return a path's tape gaps [[start_mm, length_mm], ...], sorted, each inside the path
        (at least MIN_GAP_END_MM from its ends) and apart; record each bad one."""
        if not isinstance(value, list):
            self.fail(place, f"expected a list of [start_mm, length_mm], got {value!r}")
            return None
        gaps: list[tuple[float, float]] = []
        for i, gap in enumerate(value):
            pair = self.point(gap, (*place, i)) if isinstance(gap, list) else None
            if pair is None:
                if not isinstance(gap, list):
                    self.fail((*place, i), f"expected [start_mm, length_mm], got {gap!r}")
                return None
            start, size = pair
            if size <= 0.0 or start < MIN_GAP_END_MM or start + size > length_mm - MIN_GAP_END_MM:
                self.fail(
                    (*place, i),
                    f"gap [{start:g}, {size:g}] must have a length > 0 and lie within "
                    f"[{MIN_GAP_END_MM:g}, {length_mm - MIN_GAP_END_MM:.0f}] mm of the path "
                    f"(length {length_mm:.0f} mm)",
                )
                return None
            gaps.append((start, size))
        gaps.sort()
        for (s0, n0), (s1, _) in zip(gaps[:-1], gaps[1:], strict=True):
            if s1 < s0 + n0:
                self.fail(place, f"gaps starting at {s0:g} and {s1:g} mm overlap")
                return None
        return tuple(gaps)

    def destinations(self, value: Any, nodes: dict[str, Any]) -> dict[int, str]:
        """Return the terminal node of each destination 1..4; record missing or extra ones."""
        if not isinstance(value, dict):
            self.fail(("destinations",), "expected a mapping 1..4 -> terminal node")
            return {}
        out = {}
        for k in range(1, SQUARE_COUNT + 1):
            if k not in value:
                self.fail(("destinations",), f"missing destination {k}")
                continue
            name = self.node_ref(value[k], ("destinations", k), nodes)
            if name is not None:
                out[k] = name
        for k in value:
            if k not in range(1, SQUARE_COUNT + 1):
                self.fail(("destinations", k), f"destination must be 1..4, got {k!r}")
        return out

    def topology(self, cell: CellMap) -> None:
        """Record terminals that end no or several paths, misplaced terminals, bad junctions."""
        for name in cell.nodes:
            if not cell.edges_at(name):
                self.fail(("nodes", name), f"node '{name}' is on no path")
        for name in [cell.source, *cell.destinations.values()]:
            degree = len(cell.edges_at(name))
            if degree != 1:
                self.fail(("nodes", name), f"terminal '{name}' must end one path, it ends {degree}")
        for k, name in cell.destinations.items():
            x, y = cell.nodes[name]
            x0 = cell.marker_spacing_mm * (k - 1)
            if not (x0 < x < x0 + cell.marker_spacing_mm and -80.0 <= y < 0.0):
                self.fail(
                    ("destinations", k),
                    f"terminal '{name}' at ({x}, {y}) is not at the near"
                    f" edge of square {k} (x in ({x0}, {x0 + cell.marker_spacing_mm}),"
                    " y in [-80, 0))",
                )
        for name in cell.junctions():
            self.junction_angles(cell, name)
        self.junction_spacing(cell)
        self.connected(cell)

    def junction_angles(self, cell: CellMap, name: str) -> None:
        """Record a junction whose branches do not meet at multiples of 90 degrees."""
        headings = [e.heading_at(name) for e in cell.edges_at(name)]
        for h in headings:
            if quarter_offset(h - headings[0]) > ANGLE_TOLERANCE_RAD:
                self.fail(
                    ("nodes", name),
                    f"junction '{name}' has a branch at "
                    f"{math.degrees(h - headings[0]):.1f} deg: branches must meet at 90 deg",
                )
                return

    def junction_spacing(self, cell: CellMap) -> None:
        """Record adjacent junctions closer than MIN_JUNCTION_SPACING_MM."""
        juncs = set(cell.junctions())
        for e in cell.edges:
            if e.a in juncs and e.b in juncs and e.length_mm < MIN_JUNCTION_SPACING_MM:
                self.fail(
                    ("nodes", e.b),
                    f"junctions '{e.a}' and '{e.b}' are {e.length_mm:.0f} mm"
                    f" apart (need >= {MIN_JUNCTION_SPACING_MM:.0f})",
                )

    def connected(self, cell: CellMap) -> None:
        """Record destinations that cannot be reached from the source, or the source from them
        (one-way paths are driven their way only)."""
        from_source = _reachable(cell, cell.source)
        for k, name in cell.destinations.items():
            if name not in from_source:
                self.fail(
                    ("destinations", k), f"terminal '{name}' is not reachable from the source"
                )
            elif cell.source not in _reachable(cell, name):
                self.fail(
                    ("destinations", k), f"the source is not reachable from terminal '{name}'"
                )


def _reachable(cell: CellMap, start: str) -> set[str]:
    """The nodes a robot at `start` can drive to."""
    seen, todo = {start}, [start]
    while todo:
        node = todo.pop()
        for e in cell.edges_at(node):
            if e.leads_from(node) and (n := e.other(node)) not in seen:
                seen.add(n)
                todo.append(n)
    return seen
