"""The cell map as the fleet dashboard draws it: nodes, tape edges (keyed by their traffic
block), destination squares, the source and the bounds, in the cell frame (mm)."""

from __future__ import annotations

from typing import Any

import numpy as np

from agv.fleet.traffic import edge_block
from agv.map import CellMap

MARGIN_MM = 200.0  # room for the node labels and a robot's footprint and name at the edge


def fleet_map_geometry(cell_map: CellMap) -> dict[str, Any]:
    """JSON-ready geometry; bounds are [x_min, y_min, x_max, y_max]."""
    edges = [
        {
            "block": edge_block(e.a, e.b),
            "a": e.a,
            "b": e.b,
            "one_way": e.one_way,
            "points_mm": _points(e.points_mm),
        }
        for e in cell_map.edges
    ]
    destinations = []
    for k in sorted(cell_map.destinations):
        x0, y0, x1, y1 = cell_map.square_mm(k).bounds
        destinations.append(
            {
                "id": k,
                "node": cell_map.destinations[k],
                "x_min_mm": x0,
                "y_min_mm": y0,
                "x_max_mm": x1,
                "y_max_mm": y1,
            }
        )
    corners = [e.points_mm for e in cell_map.edges]
    corners += [np.array([[d["x_min_mm"], d["y_min_mm"]], [d["x_max_mm"], d["y_max_mm"]]])
                for d in destinations]  # fmt: skip
    everything = np.vstack(corners)
    low, high = everything.min(axis=0) - MARGIN_MM, everything.max(axis=0) + MARGIN_MM
    return {
        "name": cell_map.name,
        "tape_width_mm": cell_map.tape_width_mm,
        "nodes": {n: [round(x, 1), round(y, 1)] for n, (x, y) in cell_map.nodes.items()},
        "edges": edges,
        "destinations": destinations,
        "source": cell_map.source,
        "bounds_mm": [float(low[0]), float(low[1]), float(high[0]), float(high[1])],
    }


def _points(points_mm: np.ndarray) -> list[list[float]]:
    """A polyline as a list of [x, y] rounded to 0.1 mm."""
    return [[round(float(x), 1), round(float(y), 1)] for x, y in points_mm]
