"""The cell map, the bottom layer of the robot side: model, YAML format, checks, routes, frames.

Holds the map's data model (`model`), its YAML file format with every problem named by line
(`format`, `checks`, `yaml_places`), the shipped maps (`maps/*.yaml`), route planning on the
map's graph (`route_plan`) and the cell and robot frames (`frames`). This module is the one
import place of the public names. Used by mission, sim, dashboard and the report; it imports
nothing else of agv (no mission, sim, dashboard, hardware), only numpy, shapely and PyYAML.
"""

from agv.map.format import (
    CellMap,
    Edge,
    MapError,
    MapProblem,
    default_map_path,
    load_map,
    loop_map_path,
    parse_map,
    second_map_path,
)
from agv.map.frames import PoseLike, cell_to_robot, robot_to_cell, wrap_angle
from agv.map.route_plan import (
    Action,
    Leg,
    Route,
    RouteError,
    RouteStep,
    leg_along,
    plan_path,
    plan_route,
    turn_action,
)

__all__ = [
    "Action",
    "CellMap",
    "Edge",
    "Leg",
    "MapError",
    "MapProblem",
    "PoseLike",
    "Route",
    "RouteError",
    "RouteStep",
    "cell_to_robot",
    "default_map_path",
    "leg_along",
    "load_map",
    "loop_map_path",
    "parse_map",
    "plan_path",
    "plan_route",
    "robot_to_cell",
    "second_map_path",
    "turn_action",
    "wrap_angle",
]
