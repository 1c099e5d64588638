"""The cell map's data model (docs/frames.md): nodes, tape edges, terminals, markers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon, box

SQUARE_COUNT = 4


@dataclass(frozen=True)
class MapProblem:
    """One validation problem: where (key path and line) and why."""

    place: str
    line: int | None
    reason: str

    def __str__(self) -> str:
        where = f"line {self.line}, {self.place}" if self.line else self.place
        return f"{where}: {self.reason}"


class MapError(ValueError):
    """A map file failed to load; `problems` lists every error with its place and reason."""

    def __init__(self, source: str, problems: list[MapProblem]) -> None:
        self.source = source
        self.problems = problems
        super().__init__(f"{source}: " + "; ".join(str(p) for p in problems))


@dataclass(frozen=True)
class Edge:
    """A tape segment between two named nodes, as a dense polyline from `a` to `b`."""

    a: str
    b: str
    points_mm: np.ndarray = field(repr=False)
    length_mm: float
    # stretches without tape: (start_mm along the path from `a`, length_mm); the route still
    # runs through them (the tape is worn or torn there, the map does not know)
    gaps_mm: tuple[tuple[float, float], ...] = ()
    # a one-way path may be driven from `a` to `b` only (a loop where robots follow each other)
    one_way: bool = False

    def leads_from(self, node: str) -> bool:
        """Whether a robot at `node` may drive along this edge."""
        return node == self.a or (node == self.b and not self.one_way)

    def heading_at(self, node: str) -> float:
        """Heading (rad) of travel leaving `node` along this edge."""
        pts = self.points_mm if node == self.a else self.points_mm[::-1]
        d = pts[1] - pts[0]
        return math.atan2(float(d[1]), float(d[0]))

    def other(self, node: str) -> str:
        """Return the node at the other end."""
        return self.b if node == self.a else self.a


@dataclass(frozen=True)
class CellMap:
    """A validated cell: nodes, tape edges, source, destination terminals, marker layout."""

    name: str
    path: str
    tape_width_mm: float
    marker_spacing_mm: float
    marker_diameter_mm: float
    nodes: dict[str, tuple[float, float]]
    edges: tuple[Edge, ...]
    source: str
    destinations: dict[int, str]

    def edges_at(self, node: str) -> list[Edge]:
        """Return the edges touching `node`."""
        return [e for e in self.edges if node in (e.a, e.b)]

    def junctions(self) -> list[str]:
        """Return the names of nodes where three or more edges meet."""
        return [n for n in self.nodes if len(self.edges_at(n)) >= 3]

    def markers_mm(self) -> np.ndarray:
        """Return the 10 x 2 marker centres M0..M9 in the cell frame."""
        s = self.marker_spacing_mm
        return np.array([[s * i, s * row] for row in range(2) for i in range(5)], dtype=np.float64)

    def square_mm(self, destination: int) -> Polygon:
        """Return destination k's square in the cell frame."""
        s = self.marker_spacing_mm
        return box(s * (destination - 1), 0.0, s * destination, s)

    def source_pose(self) -> tuple[float, float, float]:
        """Return the start pose (x_mm, y_mm, heading_rad) at the source, facing along the path."""
        x, y = self.nodes[self.source]
        return x, y, self.edges_at(self.source)[0].heading_at(self.source)


def round_corners(points_mm: np.ndarray, radius_mm: float, step_mm: float = 5.0) -> np.ndarray:
    """Return the polyline with each inner vertex replaced by a circular arc of the given radius."""
    if radius_mm <= 0.0 or len(points_mm) < 3:
        return points_mm
    out = [points_mm[0]]
    for i in range(1, len(points_mm) - 1):
        a, p, b = points_mm[i - 1], points_mm[i], points_mm[i + 1]
        u_in, u_out = (p - a) / np.linalg.norm(p - a), (b - p) / np.linalg.norm(b - p)
        turn = math.atan2(u_in[0] * u_out[1] - u_in[1] * u_out[0], float(u_in @ u_out))
        t = radius_mm * math.tan(abs(turn) / 2.0)
        if t > min(np.linalg.norm(p - a), np.linalg.norm(b - p)) + 1e-9:
            raise ValueError(f"corner radius {radius_mm} mm does not fit at point {i} {p.tolist()}")
        start = p - t * u_in
        normal = np.array([-u_in[1], u_in[0]]) * math.copysign(1.0, turn)
        centre = start + radius_mm * normal
        a0 = math.atan2(*(start - centre)[::-1])
        n = max(2, int(abs(turn) * radius_mm / step_mm) + 1)
        for s in np.linspace(0.0, turn, n):
            out.append(centre + radius_mm * np.array([math.cos(a0 + s), math.sin(a0 + s)]))
    out.append(points_mm[-1])
    return np.array(out, dtype=np.float64)


def quarter_offset(angle_rad: float) -> float:
    """Distance (rad) of an angle from the nearest multiple of 90 degrees."""
    q = math.pi / 2.0
    return abs(angle_rad - q * round(angle_rad / q))
