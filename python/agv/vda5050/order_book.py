"""The AGV's side of VDA 5050 order handling (section 6.6): accepting a new order or an order
update by the rules of the specification's Figure 8, stitching updates onto the base, tracking
the nodes and edges still to traverse and the state of every action, and cancellation.

Pure bookkeeping: no MQTT and no motion. The robot adapter feeds it messages and progress and
reads from it what to drive next and what to report in `state`."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from agv.vda5050.schemas import problems

DONE_STATUSES = frozenset({"FINISHED", "FAILED"})


class Verdict(Enum):
    """What the order book did with a received order."""

    ACCEPTED_NEW = "accepted_new"
    ACCEPTED_UPDATE = "accepted_update"
    DUPLICATE = "duplicate"  # same orderId and orderUpdateId again: discarded (6.6.4.3)
    REJECTED = "rejected"


@dataclass(frozen=True)
class Rejection:
    """Why an order was refused: a VDA 5050 error type, a description and the references."""

    error_type: str
    description: str
    references: tuple[tuple[str, str], ...] = ()

    def as_error(self) -> dict[str, Any]:
        """The entry of `state.errors` (level WARNING: the vehicle is still ready)."""
        return {
            "errorType": self.error_type,
            "errorLevel": "WARNING",
            "errorDescription": self.description,
            "errorReferences": [
                {"referenceKey": k, "referenceValue": v} for k, v in self.references
            ],
        }


@dataclass(frozen=True)
class Node:
    """One node of an order, as received."""

    node_id: str
    sequence_id: int
    released: bool
    actions: tuple[Mapping[str, Any], ...]
    position: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class Edge:
    """One edge of an order, as received."""

    edge_id: str
    sequence_id: int
    released: bool
    start_node_id: str
    end_node_id: str
    actions: tuple[Mapping[str, Any], ...]


@dataclass
class ActionRecord:
    """An action of the order (or an instant action) and its current status."""

    action_id: str
    action_type: str
    parameters: dict[str, Any]
    blocking_type: str
    status: str = "WAITING"
    result_description: str = ""

    def as_state(self) -> dict[str, Any]:
        """The entry of `state.actionStates`."""
        entry: dict[str, Any] = {
            "actionId": self.action_id,
            "actionType": self.action_type,
            "actionStatus": self.status,
        }
        if self.result_description:
            entry["resultDescription"] = self.result_description
        return entry


def action_records(actions: Iterable[Mapping[str, Any]]) -> list[ActionRecord]:
    """ActionRecords (WAITING) for actions as VDA 5050 writes them."""
    return [
        ActionRecord(
            action_id=a["actionId"],
            action_type=a["actionType"],
            parameters={p["key"]: p["value"] for p in a.get("actionParameters", [])},
            blocking_type=a["blockingType"],
        )
        for a in actions
    ]


def _node(n: Mapping[str, Any]) -> Node:
    return Node(
        n["nodeId"], n["sequenceId"], n["released"], tuple(n["actions"]), n.get("nodePosition")
    )


def _edge(e: Mapping[str, Any]) -> Edge:
    return Edge(
        e["edgeId"],
        e["sequenceId"],
        e["released"],
        e["startNodeId"],
        e["endNodeId"],
        tuple(e["actions"]),
    )


def _structure_problems(nodes: list[Node], edges: list[Edge]) -> list[str]:
    """What the schema cannot say: the graph's shape, sequence ids and base/horizon split."""
    if not nodes:
        return ["an order needs at least one node"]
    if len(edges) != len(nodes) - 1:
        return [f"{len(nodes)} nodes need {len(nodes) - 1} edges, got {len(edges)}"]
    found = []
    for i, edge in enumerate(edges):
        before, after = nodes[i], nodes[i + 1]
        if (edge.start_node_id, edge.end_node_id) != (before.node_id, after.node_id):
            found.append(
                f"edge {edge.edge_id} runs {edge.start_node_id}->{edge.end_node_id}, "
                f"between nodes {before.node_id} and {after.node_id}"
            )
        if not before.sequence_id < edge.sequence_id < after.sequence_id:
            found.append(f"edge {edge.edge_id}: sequenceId {edge.sequence_id} out of order")
    sequence = [item for pair in zip(nodes, [*edges, None], strict=True) for item in pair if item]
    if not sequence[0].released:
        found.append("the first node must be released (part of the base)")
    released = [item.released for item in sequence]
    if False in released and True in released[released.index(False) :]:
        found.append("a released node or edge follows an unreleased one")
    return found


def _all_actions(nodes: list[Node], edges: list[Edge]) -> list[Mapping[str, Any]]:
    items: list[Node | Edge] = [*nodes, *edges]
    return [a for item in items for a in item.actions]


def _duplicate_action_ids(nodes: list[Node], edges: list[Edge]) -> list[str]:
    ids = [a["actionId"] for a in _all_actions(nodes, edges)]
    return sorted({i for i in ids if ids.count(i) > 1})


@dataclass
class OrderBook:
    """The order an AGV holds, and the rules by which it takes a new one."""

    serial_number: str
    supported_actions: frozenset[str]
    known_node: Callable[[str], bool] = lambda _node_id: True
    reachable_now: Callable[[Node], bool] = lambda _node: True
    order_id: str = ""
    order_update_id: int = 0
    last_node_id: str = ""
    last_node_sequence_id: int = 0
    nodes: list[Node] = field(default_factory=list)  # still to traverse, base and horizon
    edges: list[Edge] = field(default_factory=list)
    actions: dict[str, ActionRecord] = field(default_factory=dict)
    errors: list[Rejection] = field(default_factory=list)
    instant_ids: set[str] = field(default_factory=set)  # reported, but not part of the order

    # -- accepting ---------------------------------------------------------------------------

    def receive(self, message: Mapping[str, Any]) -> tuple[Verdict, Rejection | None]:
        """Take or refuse an order message (Figure 8); a refusal is kept in `errors`."""
        verdict, rejection = self._decide(message)
        if rejection is not None:
            self.errors = [e for e in self.errors if e.error_type != rejection.error_type]
            self.errors.append(rejection)
        elif verdict in (Verdict.ACCEPTED_NEW, Verdict.ACCEPTED_UPDATE):
            self.errors = []  # order warnings last until an order is accepted (6.6.4)
        return verdict, rejection

    def _decide(self, message: Mapping[str, Any]) -> tuple[Verdict, Rejection | None]:
        invalid = self._invalid(message)
        if invalid is not None:
            return Verdict.REJECTED, invalid
        order_id, update_id = message["orderId"], message["orderUpdateId"]
        nodes = [_node(n) for n in message["nodes"]]
        edges = [_edge(e) for e in message["edges"]]
        refs = (("orderId", order_id), ("orderUpdateId", str(update_id)))
        if order_id != self.order_id:
            return self._take_new(order_id, update_id, nodes, edges, refs)
        if update_id < self.order_update_id:
            why = f"orderUpdateId {update_id} is older than the current {self.order_update_id}"
            return Verdict.REJECTED, Rejection("orderUpdateError", why, refs)
        if update_id == self.order_update_id:
            return Verdict.DUPLICATE, None
        return self._take_update(update_id, nodes, edges, refs)

    def _invalid(self, message: Mapping[str, Any]) -> Rejection | None:
        """Schema, shape, serial number and actions: validationError, noRouteError, orderError."""
        refs = tuple(
            (k, str(message[k]))
            for k in ("orderId", "orderUpdateId")
            if isinstance(message, Mapping) and k in message
        )
        found = problems("order", message)
        if found:
            return Rejection("validationError", "; ".join(found[:5]), refs)
        if message["serialNumber"] != self.serial_number:
            why = f"order for {message['serialNumber']!r} sent to {self.serial_number!r}"
            return Rejection("validationError", why, refs)
        nodes = [_node(n) for n in message["nodes"]]
        edges = [_edge(e) for e in message["edges"]]
        found = _structure_problems(nodes, edges)
        if found:
            return Rejection("validationError", "; ".join(found), refs)
        unknown = [n.node_id for n in nodes if not self.known_node(n.node_id)]
        if unknown:
            why = f"nodes not on this AGV's map: {', '.join(unknown)}"
            return Rejection("noRouteError", why, refs + tuple(("nodeId", n) for n in unknown))
        return self._unsupported_actions(nodes, edges, refs)

    def _unsupported_actions(
        self, nodes: list[Node], edges: list[Edge], refs: tuple[tuple[str, str], ...]
    ) -> Rejection | None:
        bad = [
            a for a in _all_actions(nodes, edges) if a["actionType"] not in self.supported_actions
        ]
        if bad:
            names = ", ".join(sorted({a["actionType"] for a in bad}))
            why = f"actions this AGV cannot perform: {names}"
            return Rejection(
                "orderError", why, refs + tuple(("actionId", a["actionId"]) for a in bad)
            )
        duplicates = _duplicate_action_ids(nodes, edges)
        if duplicates:
            why = f"actionIds used twice: {', '.join(duplicates)}"
            return Rejection("validationError", why, refs)
        return None

    def _take_new(
        self,
        order_id: str,
        update_id: int,
        nodes: list[Node],
        edges: list[Edge],
        refs: tuple[tuple[str, str], ...],
    ) -> tuple[Verdict, Rejection | None]:
        if self.executing():
            why = f"still executing order {self.order_id!r}: cancel it first (cancelOrder)"
            return Verdict.REJECTED, Rejection("orderError", why, refs)
        if not self.reachable_now(nodes[0]):
            why = f"the first node {nodes[0].node_id} is not where the AGV stands"
            return Verdict.REJECTED, Rejection(
                "noRouteError", why, refs + (("nodeId", nodes[0].node_id),)
            )
        self.order_id, self.order_update_id = order_id, update_id
        self.nodes, self.edges = nodes, edges
        self.actions = {a.action_id: a for a in self._records(nodes, edges)}
        self.instant_ids = set()
        return Verdict.ACCEPTED_NEW, None

    def _take_update(
        self,
        update_id: int,
        nodes: list[Node],
        edges: list[Edge],
        refs: tuple[tuple[str, str], ...],
    ) -> tuple[Verdict, Rejection | None]:
        stitch = self.decision_point()
        first = nodes[0]
        if (first.node_id, first.sequence_id) != stitch:
            why = (
                f"the update starts at {first.node_id}/{first.sequence_id}, the base ends at "
                f"{stitch[0]}/{stitch[1]}"
            )
            return Verdict.REJECTED, Rejection("orderUpdateError", why, refs)
        self.nodes = [n for n in self.nodes if n.released]  # the horizon is replaced
        self.edges = [e for e in self.edges if e.released]
        # The stitching node is either still ahead (it keeps what the first message said, 6.6.2)
        # or already traversed: either way only what follows it is new.
        nodes = nodes[1:]
        self.nodes += nodes
        self.edges += edges
        self.order_update_id = update_id
        for record in self._records(nodes, edges):
            self.actions[record.action_id] = record
        return Verdict.ACCEPTED_UPDATE, None

    @staticmethod
    def _records(nodes: list[Node], edges: list[Edge]) -> list[ActionRecord]:
        return action_records(_all_actions(nodes, edges))

    # -- progress ----------------------------------------------------------------------------

    def executing(self) -> bool:
        """Nodes left to traverse or an action not yet FINISHED or FAILED (Figure 8, (3))."""
        return bool(self.nodes) or any(
            a.status not in DONE_STATUSES
            for a in self.actions.values()
            if a.action_id not in self.instant_ids
        )

    def decision_point(self) -> tuple[str, int]:
        """(nodeId, sequenceId) of the last released node: where the AGV must stop."""
        released = [n for n in self.nodes if n.released]
        if released:
            return released[-1].node_id, released[-1].sequence_id
        return self.last_node_id, self.last_node_sequence_id

    def base_ahead(self) -> list[Node]:
        """The released nodes still to reach, in order."""
        return [n for n in self.nodes if n.released]

    def reach_node(self, sequence_id: int) -> Node:
        """Mark the base up to this node traversed; the node, whose actions are now due."""
        index = next((i for i, n in enumerate(self.nodes) if n.sequence_id == sequence_id), None)
        if index is None or not self.nodes[index].released:
            raise ValueError(f"node with sequenceId {sequence_id} is not in the released base")
        node = self.nodes[index]
        self.nodes = self.nodes[index + 1 :]
        self.edges = [e for e in self.edges if e.sequence_id > sequence_id]
        self.last_node_id, self.last_node_sequence_id = node.node_id, node.sequence_id
        return node

    def set_status(self, action_id: str, status: str, result: str = "") -> None:
        """Set an action's status (WAITING, INITIALIZING, RUNNING, PAUSED, FINISHED, FAILED)."""
        record = self.actions[action_id]
        record.status, record.result_description = status, result or record.result_description

    def add_instant(self, actions: Iterable[Mapping[str, Any]]) -> list[ActionRecord]:
        """Record instant actions so their states are reported too."""
        records = action_records(actions)
        for record in records:
            self.actions[record.action_id] = record
            self.instant_ids.add(record.action_id)
        return records

    def cancel(self) -> bool:
        """cancelOrder: fail every action not yet done and drop the nodes and edges left.
        False when there was no order to cancel (the caller reports noOrderToCancel)."""
        if not self.executing():
            return False
        for record in self.actions.values():
            if record.status not in DONE_STATUSES and record.action_id not in self.instant_ids:
                record.status, record.result_description = "FAILED", "order cancelled"
        self.nodes, self.edges = [], []
        return True

    # -- reporting ---------------------------------------------------------------------------

    def node_states(self) -> list[dict[str, Any]]:
        """`state.nodeStates`: every node still to traverse."""
        states = []
        for n in self.nodes:
            entry: dict[str, Any] = {
                "nodeId": n.node_id,
                "sequenceId": n.sequence_id,
                "released": n.released,
            }
            if n.position is not None:
                entry["nodePosition"] = dict(n.position)
            states.append(entry)
        return states

    def edge_states(self) -> list[dict[str, Any]]:
        """`state.edgeStates`: every edge still to traverse."""
        return [
            {"edgeId": e.edge_id, "sequenceId": e.sequence_id, "released": e.released}
            for e in self.edges
        ]

    def action_states(self) -> list[dict[str, Any]]:
        """`state.actionStates`."""
        return [a.as_state() for a in self.actions.values()]

    def error_states(self) -> list[dict[str, Any]]:
        """`state.errors` from the order handling."""
        return [e.as_error() for e in self.errors]
