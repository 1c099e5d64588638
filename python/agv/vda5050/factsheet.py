"""The AGV's factsheet (section 6.15): what the robot is and which actions it performs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agv.vda5050.messages import Headers

# The actions this AGV performs, with their parameters (metres, cell frame).
ORDER_ACTIONS = ("pick", "drop")
INSTANT_ACTIONS = ("startPause", "stopPause", "cancelOrder", "stateRequest", "factsheetRequest")
SUPPORTED_ACTIONS = frozenset(ORDER_ACTIONS + INSTANT_ACTIONS)


@dataclass(frozen=True)
class VehicleSpec:
    """The physical figures a factsheet reports, in SI units."""

    speed_max_m_s: float
    width_m: float = 0.16
    length_m: float = 0.22
    height_m: float = 0.25
    max_load_kg: float = 0.05
    acceleration_max_m_s2: float = 0.5


def _action(
    action_type: str,
    scopes: list[str],
    description: str,
    parameters: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    # No blockingTypes: the official 2.1.0 schema declares it an array whose value must be one
    # of the enum strings, which no array is, so any value would fail validation. Every action
    # of this AGV blocks (HARD).
    entry: dict[str, Any] = {
        "actionType": action_type,
        "actionDescription": description,
        "actionScopes": scopes,
    }
    if parameters:
        entry["actionParameters"] = parameters
    return entry


def agv_actions() -> list[dict[str, Any]]:
    """protocolFeatures.agvActions."""
    drop_point = [
        {
            "key": "dropPointX",
            "valueDataType": "FLOAT",
            "isOptional": True,
            "description": "drop point x in the cell frame (m); absent: ask the edge server",
        },
        {
            "key": "dropPointY",
            "valueDataType": "FLOAT",
            "isOptional": True,
            "description": "drop point y in the cell frame (m)",
        },
    ]
    return [
        _action("pick", ["NODE"], "take the object at the source"),
        _action(
            "drop", ["NODE"], "place the object at the drop point beyond a terminal", drop_point
        ),
        _action("startPause", ["INSTANT"], "hold every motion at a safe point"),
        _action("stopPause", ["INSTANT"], "resume"),
        _action("cancelOrder", ["INSTANT"], "stop and drop the order"),
        _action("stateRequest", ["INSTANT"], "publish state now"),
        _action("factsheetRequest", ["INSTANT"], "publish the factsheet now"),
    ]


def factsheet(headers: Headers, spec: VehicleSpec) -> dict[str, Any]:
    """The factsheet message of this AGV."""
    return headers.next("factsheet") | {
        "typeSpecification": {
            "seriesName": "JETANK",
            "seriesDescription": "tracked line-following robot with a 4-DoF arm",
            "agvKinematic": "DIFF",
            "agvClass": "CARRIER",
            "maxLoadMass": spec.max_load_kg,
            "localizationTypes": ["GRID"],  # the tape network's nodes
            "navigationTypes": ["PHYSICAL_LINE_GUIDED"],
        },
        "physicalParameters": {
            "speedMin": 0.0,
            "speedMax": spec.speed_max_m_s,
            "accelerationMax": spec.acceleration_max_m_s2,
            "decelerationMax": spec.acceleration_max_m_s2,
            "heightMax": spec.height_m,
            "width": spec.width_m,
            "length": spec.length_m,
        },
        "protocolLimits": {
            "maxStringLens": {},
            "maxArrayLens": {},
            "timing": {
                "minOrderInterval": 0.1,
                "minStateInterval": 0.1,
                "defaultStateInterval": 1.0,
                "visualizationInterval": 0.1,
            },
        },
        "protocolFeatures": {"optionalParameters": [], "agvActions": agv_actions()},
        "agvGeometry": {},
        "loadSpecification": {"loadPositions": ["gripper"]},
    }
