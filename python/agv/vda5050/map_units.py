"""The one place where the map's millimetres become VDA 5050's metres and back."""

from __future__ import annotations

from typing import Any

from agv.map import CellMap

MM_PER_M = 1000.0


def to_m(value_mm: float) -> float:
    """Millimetres to metres."""
    return value_mm / MM_PER_M


def to_mm(value_m: float) -> float:
    """Metres to millimetres."""
    return value_m * MM_PER_M


def node_position(cell_map: CellMap, node_id: str) -> dict[str, Any]:
    """A node's `nodePosition` (m, cell frame; mapId is the map's name)."""
    x_mm, y_mm = cell_map.nodes[node_id]
    return {"x": to_m(x_mm), "y": to_m(y_mm), "mapId": cell_map.name}


def agv_position(cell_map: CellMap, x_mm: float, y_mm: float, theta_rad: float) -> dict[str, Any]:
    """`agvPosition` from a pose in the cell frame."""
    return {
        "x": to_m(x_mm),
        "y": to_m(y_mm),
        "theta": theta_rad,
        "mapId": cell_map.name,
        "positionInitialized": True,
    }
