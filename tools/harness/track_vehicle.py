"""A vehicle that moves along the map's tape on the wall clock, node to node, for tests of the
VDA 5050 protocol and of the master control (the mission drives the real and simulated robots;
here only the messages are under test)."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import numpy as np

from agv.map import CellMap
from agv.vda5050.agent import VehicleError


class TrackVehicle:
    """Follows the tape between nodes at a fixed speed; pick and drop take no time."""

    def __init__(self, cell_map: CellMap, node: str, speed_mm_s: float = 3000.0) -> None:
        self.cell_map = cell_map
        self.x, self.y = cell_map.nodes[node]
        self.heading = 0.0
        self.holding = False
        self.drops: list[tuple[float, float] | None] = []
        self.speed = 0.0
        self.cruise_mm_s = speed_mm_s
        self.fail_at: str | None = None
        self._go = threading.Event()
        self._go.set()

    def pose_mm(self) -> tuple[float, float, float]:
        """Where it is."""
        return self.x, self.y, self.heading

    def speed_mm_s(self) -> float:
        """How fast it goes now."""
        return self.speed

    def drive(self, nodes: list[str], on_node: Callable[[str], bool]) -> None:
        """Along the tape from nodes[0] through every node."""
        for a, b in zip(nodes, nodes[1:], strict=False):
            edge = next((e for e in self.cell_map.edges_at(a) if e.other(a) == b), None)
            if edge is None:
                raise VehicleError(f"no tape between {a} and {b}")
            pts = edge.points_mm if edge.a == a else edge.points_mm[::-1]
            for p, q in zip(pts, pts[1:], strict=False):
                self._go.wait()
                self.heading = math.atan2(q[1] - p[1], q[0] - p[0])
                self.speed = self.cruise_mm_s
                time.sleep(float(np.hypot(*(q - p))) / self.cruise_mm_s)
                self.x, self.y = float(q[0]), float(q[1])
            self.speed = 0.0
            if b == self.fail_at:
                raise VehicleError(f"lost the line before {b}")
            if not on_node(b):
                return

    def pick(self) -> None:
        """Take the object."""
        self.holding = True

    def drop(self, point_mm: tuple[float, float] | None) -> tuple[float, float]:
        """Put it down where asked."""
        self.drops.append(point_mm)
        self.holding = False
        return point_mm or (self.x, self.y + 150.0)

    def set_paused(self, paused: bool) -> None:
        """Hold or go on."""
        (self._go.clear if paused else self._go.set)()
