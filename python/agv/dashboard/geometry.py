"""The cell map as the dashboard draws it: tape paths, markers, destination squares, bounds."""

from __future__ import annotations

from typing import Any

import numpy as np

from agv.map import CellMap

MARGIN_MM = 90.0  # room for the marker labels and the source's name


def map_geometry(cell_map: CellMap) -> dict[str, Any]:
    """JSON-ready geometry in the cell frame (mm); bounds are [x_min, y_min, x_max, y_max]."""
    paths = [_points(edge.points_mm) for edge in cell_map.edges]
    markers = _points(cell_map.markers_mm())
    destinations = []
    for k in sorted(cell_map.destinations):
        x0, y0, x1, y1 = cell_map.square_mm(k).bounds
        destinations.append(
            {"id": k, "x_min_mm": x0, "y_min_mm": y0, "x_max_mm": x1, "y_max_mm": y1}
        )
    everything = np.vstack([e.points_mm for e in cell_map.edges] + [cell_map.markers_mm()])
    low = everything.min(axis=0) - MARGIN_MM
    high = everything.max(axis=0) + MARGIN_MM
    return {
        "name": cell_map.name,
        "tape_width_mm": cell_map.tape_width_mm,
        "marker_diameter_mm": cell_map.marker_diameter_mm,
        "paths": paths,
        "markers": markers,
        "destinations": destinations,
        "source": list(cell_map.nodes[cell_map.source]),
        "bounds_mm": [float(low[0]), float(low[1]), float(high[0]), float(high[1])],
    }


def _points(points_mm: np.ndarray) -> list[list[float]]:
    """A polyline as a list of [x, y] rounded to 0.1 mm."""
    return [[round(float(x), 1), round(float(y), 1)] for x, y in points_mm]
