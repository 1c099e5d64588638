"""The cell layout (marker spacing, columns, marker size, destinations) has one source, the map:
it is handed to the edge server a run starts, and checked against one named with --edge."""

from __future__ import annotations

import math
from typing import Any

import requests

from agv.map import CellMap

# the edge server's configuration keys of the layout, and its variables for them (EDGE_<KEY>)
LAYOUT_KEYS = ("marker_spacing_mm", "marker_columns", "marker_radius_mm", "destinations")


class LayoutError(RuntimeError):
    """The edge server's layout is not the map's; the message names both values."""


def map_layout(cell_map: CellMap) -> dict[str, float | int]:
    """The map's layout in the edge server's keys (markers: two rows, one column more than
    there are destinations)."""
    return {
        "marker_spacing_mm": float(cell_map.marker_spacing_mm),
        "marker_columns": len(cell_map.markers_mm()) // 2,
        "marker_radius_mm": float(cell_map.marker_diameter_mm) / 2.0,
        "destinations": len(cell_map.destinations),
    }


def layout_environment(layout: dict[str, float | int]) -> dict[str, str]:
    """The EDGE_* variables that give an edge server this layout."""
    return {f"EDGE_{key.upper()}": repr(layout[key]) for key in LAYOUT_KEYS}  # exact floats


def layout_differences(wanted: dict[str, float | int], served: dict[str, Any]) -> list[str]:
    """'key: map X, edge server Y' for each layout key that differs (a missing one too)."""
    out = []
    for key in LAYOUT_KEYS:
        theirs = served.get(key)
        same = isinstance(theirs, int | float) and math.isclose(
            float(theirs), float(wanted[key]), rel_tol=1e-9, abs_tol=1e-9
        )
        if not same:
            out.append(f"{key}: map {wanted[key]:g}, edge server {theirs!r}")
    return out


def served_layout(edge_url: str, timeout_s: float = 5.0) -> dict[str, Any] | str:
    """The layout an edge server reports on /healthz, or why there is none to check (it does
    not answer now, or reports no layout)."""
    try:
        answer = requests.get(f"{edge_url.rstrip('/')}/healthz", timeout=timeout_s)
        body = answer.json() if answer.status_code == 200 else None
    except (requests.RequestException, ValueError) as error:
        return f"it does not answer on /healthz now ({error.__class__.__name__})"
    if body is None:
        return f"its /healthz answered HTTP {answer.status_code}"
    layout = body.get("layout") if isinstance(body, dict) else None
    return layout if isinstance(layout, dict) else "it reports no cell layout"


def check_edge_layout(edge_url: str, cell_map: CellMap) -> str | None:
    """LayoutError when the edge server's layout differs from the map's; None when it matches,
    or why it could not be checked (the run goes on: the mission waits for a server that is
    down)."""
    served = served_layout(edge_url)
    if isinstance(served, str):
        return served
    differences = layout_differences(map_layout(cell_map), served)
    if differences:
        raise LayoutError(
            f"--edge {edge_url}: its cell layout is not the map's ({cell_map.path}): "
            + "; ".join(differences)
            + " (set the edge server's EDGE_<KEY> variables, or use a map of its layout)"
        )
    return None
