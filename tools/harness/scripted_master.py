"""A scripted master control for tests: sends orders and instant actions to one robot over
VDA 5050 and keeps every message it gets back (each checked against its schema on arrival)."""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from typing import Any

from agv.map import CellMap
from agv.vda5050.broker import BrokerAccess
from agv.vda5050.link import BrokerUrl, Credentials, Link
from agv.vda5050.map_units import node_position
from agv.vda5050.messages import Headers
from agv.vda5050.topics import topic


class ScriptedMaster:
    """The test's master control: sends orders and instant actions, keeps what arrives."""

    def __init__(self, access: BrokerAccess, cell_map: CellMap, serial: str = "agv-1") -> None:
        self.cell_map, self.serial = cell_map, serial
        self.link = Link(
            BrokerUrl.parse(access.url), Credentials("master", access.passwords["master"]), "master"
        )
        self.link.connect()
        self.invalid: list[list[str]] = []
        self.link.on_invalid = lambda _t, _k, found: self.invalid.append(found)
        self.states: queue.Queue[dict[str, Any]] = queue.Queue()
        self.last: dict[str, dict[str, Any]] = {}
        self.counts: dict[str, int] = {}
        for kind in ("state", "connection", "visualization", "factsheet"):
            self.link.listen(topic(self.serial, kind), kind, self._keep(kind))
        self.headers = Headers(serial)

    def _keep(self, kind: str) -> Callable[[str, dict[str, Any]], None]:
        def keep(_t: str, message: dict[str, Any]) -> None:
            self.last[kind] = message
            self.counts[kind] = self.counts.get(kind, 0) + 1
            if kind == "state":
                self.states.put(message)

        return keep

    def until(
        self, test: Callable[[dict[str, Any]], bool], timeout_s: float = 8.0
    ) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                state = self.states.get(timeout=0.1)
            except queue.Empty:
                continue
            if test(state):
                return state
        raise AssertionError(f"no such state in {timeout_s} s; last: {self.last.get('state')}")

    def order(
        self,
        order_id: str,
        update: int,
        path: list[str],
        released: int,
        first_seq: int = 0,
        actions: dict[str, list[dict[str, Any]]] | None = None,
    ) -> None:
        """Send the order made by order_message (node positions from the map)."""
        message = order_message(
            self.headers, order_id, update, path, released, first_seq, actions, self.cell_map
        )
        self.link.send(topic(self.serial, "order"), "order", message)

    def instant(self, action_type: str, action_id: str) -> None:
        message = self.headers.next("instantActions") | {
            "actions": [{"actionId": action_id, "actionType": action_type, "blockingType": "HARD"}]
        }
        self.link.send(topic(self.serial, "instantActions"), "instantActions", message)


def action(action_id: str, action_type: str, **params: float) -> dict[str, Any]:
    return {
        "actionId": action_id,
        "actionType": action_type,
        "blockingType": "HARD",
        "actionParameters": [{"key": k, "value": v} for k, v in params.items()],
    }


def status(state: dict[str, Any], action_id: str) -> str | None:
    return next(
        (a["actionStatus"] for a in state["actionStates"] if a["actionId"] == action_id), None
    )


def order_message(
    headers: Headers,
    order_id: str,
    update_id: int,
    path: list[str],
    released: int,
    first_sequence_id: int = 0,
    actions: dict[str, list[dict[str, Any]]] | None = None,
    cell_map: CellMap | None = None,
) -> dict[str, Any]:
    """An order along `path` whose first `released` nodes are the base; sequence ids 2 i from
    first_sequence_id for nodes, odd between; node positions from the map when given."""
    actions = actions or {}
    nodes, edges = [], []
    for i, node in enumerate(path):
        seq = first_sequence_id + 2 * i
        where = (
            {"nodePosition": node_position(cell_map, node)}
            if cell_map is not None and node in cell_map.nodes
            else {}
        )
        nodes.append(
            {"nodeId": node, "sequenceId": seq, "released": i < released, **where,
             "actions": actions.get(node, [])}
        )  # fmt: skip
        if i:
            edges.append(
                {"edgeId": f"{path[i - 1]}-{node}", "sequenceId": seq - 1, "released": i < released,
                 "startNodeId": path[i - 1], "endNodeId": node, "actions": []}
            )  # fmt: skip
    return headers.next("order") | {
        "orderId": order_id,
        "orderUpdateId": update_id,
        "nodes": nodes,
        "edges": edges,
    }
