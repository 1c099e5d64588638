"""VDA 5050 orders for one journey of a robot: the node path with sequence ids, the released
base and the horizon, `pick` at the source and `drop` (with the drop point) at the terminal."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from agv.map import CellMap
from agv.vda5050.map_units import node_position, to_m
from agv.vda5050.messages import Headers


@dataclass
class Journey:
    """One trip of one robot under one orderId: the path, and what is released of it."""

    order_id: str
    path: list[str]
    pick_at_start: bool = False
    drop_point_mm: tuple[float, float] | None = None
    released_to: int = 0  # index into path of the decision point
    update_id: int = -1  # none sent yet
    sent_from: int = 0  # index of the first node of the last message
    action_ids: dict[str, str] = field(default_factory=dict)  # "pick"/"drop" -> actionId

    def node_actions(self, index: int) -> list[dict[str, Any]]:
        """The actions at the path's node `index`."""
        if index == 0 and self.pick_at_start:
            return [self._action("pick", [])]
        if index == len(self.path) - 1 and self.drop_point_mm is not None:
            x, y = self.drop_point_mm
            return [self._action("drop", [("dropPointX", to_m(x)), ("dropPointY", to_m(y))])]
        return []

    def _action(self, kind: str, params: list[tuple[str, float]]) -> dict[str, Any]:
        action_id = self.action_ids.setdefault(kind, f"{self.order_id}-{kind}")
        return {
            "actionId": action_id,
            "actionType": kind,
            "blockingType": "HARD",
            "actionParameters": [{"key": k, "value": v} for k, v in params],
        }


def order_message(
    headers: Headers, cell_map: CellMap, journey: Journey, start: int
) -> dict[str, Any]:
    """The order (update) from path index `start` (the stitching node) to the end, released up
    to journey.released_to; sequence ids are fixed by the index in the path (2 i for nodes)."""
    nodes, edges = [], []
    for i in range(start, len(journey.path)):
        node = journey.path[i]
        released = i <= journey.released_to
        actions = journey.node_actions(i) if i > start or journey.update_id < 0 else []
        nodes.append(
            {
                "nodeId": node,
                "sequenceId": 2 * i,
                "released": released,
                "nodePosition": node_position(cell_map, node),
                "actions": actions,
            }
        )
        if i > start:
            before = journey.path[i - 1]
            edges.append(
                {
                    "edgeId": f"{before}-{node}",
                    "sequenceId": 2 * i - 1,
                    "released": released,
                    "startNodeId": before,
                    "endNodeId": node,
                    "actions": [],
                }
            )
    journey.update_id += 1
    journey.sent_from = start
    return headers.next("order") | {
        "orderId": journey.order_id,
        "orderUpdateId": journey.update_id,
        "nodes": nodes,
        "edges": edges,
    }
