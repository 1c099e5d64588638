"""VDA 5050 order handling on the AGV (section 6.6, Figure 8): new orders, updates and their
stitching, duplicates, deprecated updates, malformed orders, unsupported actions, unknown
nodes, cancellation. Every order used here is first checked against the official schema."""

from __future__ import annotations

from typing import Any

import pytest
from harness.scripted_master import order_message

from agv.vda5050.messages import Headers, timestamp
from agv.vda5050.order_book import OrderBook, Verdict
from agv.vda5050.schemas import InvalidMessageError, problems, validate

MAP_NODES = {"S", "J1", "J2", "T1", "T2"}


def order(
    order_id: str,
    update_id: int,
    path: list[str],
    released: int,
    first_sequence_id: int = 0,
    actions: dict[str, list[dict[str, Any]]] | None = None,
) -> dict[str, Any]:
    """An order for agv-1 along `path` whose first `released` nodes are the base."""
    return order_message(
        Headers("agv-1"), order_id, update_id, path, released, first_sequence_id, actions
    )


def drop(action_id: str = "drop-1", action_type: str = "drop") -> dict[str, Any]:
    return {
        "actionId": action_id,
        "actionType": action_type,
        "blockingType": "HARD",
        "actionParameters": [{"key": "dropPointX", "value": 0.42}],
    }


def rename_node_j1_to_x9(message: dict[str, Any]) -> None:
    message["nodes"][1]["nodeId"] = "X9"
    message["edges"][0]["endNodeId"] = message["edges"][1]["startNodeId"] = "X9"


def book() -> OrderBook:
    return OrderBook("agv-1", frozenset({"pick", "drop"}), known_node=MAP_NODES.__contains__)


def test_a_new_order_is_taken_and_reported_node_by_node() -> None:
    b = book()
    message = order("o1", 0, ["S", "J1", "T1"], released=3, actions={"T1": [drop()]})
    validate("order", message)
    assert b.receive(message) == (Verdict.ACCEPTED_NEW, None)
    assert [n["nodeId"] for n in b.node_states()] == ["S", "J1", "T1"]
    assert [e["edgeId"] for e in b.edge_states()] == ["S-J1", "J1-T1"]
    assert b.action_states() == [
        {"actionId": "drop-1", "actionType": "drop", "actionStatus": "WAITING"}
    ]
    assert b.actions["drop-1"].parameters == {"dropPointX": 0.42}
    b.reach_node(0)
    b.reach_node(2)
    assert b.decision_point() == ("T1", 4) and b.last_node_id == "J1"
    assert [e["edgeId"] for e in b.edge_states()] == ["J1-T1"]
    node = b.reach_node(4)
    assert node.actions[0]["actionType"] == "drop" and b.executing()  # the drop still waits
    b.set_status("drop-1", "FINISHED")
    assert not b.executing() and (b.last_node_id, b.last_node_sequence_id) == ("T1", 4)


@pytest.mark.parametrize(
    ("spoil", "error_type", "phrase"),
    [
        (lambda m: m.pop("nodes"), "validationError", "'nodes' is a required property"),
        (lambda m: m["nodes"][0].update(sequenceId=-1), "validationError", "minimum"),
        (lambda m: m["edges"].pop(), "validationError", "3 nodes need 2 edges"),
        (lambda m: m["edges"][0].update(endNodeId="T2"), "validationError", "runs S->T2"),
        (lambda m: m.update(serialNumber="agv-2"), "validationError", "sent to 'agv-1'"),
        (rename_node_j1_to_x9, "noRouteError", "X9"),
        (lambda m: m["nodes"][2]["actions"].append(drop("a9", "weld")), "orderError", "weld"),
        (lambda m: m["nodes"][1]["actions"].append(drop()), "validationError", "used twice"),
    ],
)
def test_a_malformed_order_is_refused_with_an_error_and_nothing_taken(
    spoil: Any, error_type: str, phrase: str
) -> None:
    b = book()
    message = order("o1", 0, ["S", "J1", "T1"], released=3, actions={"T1": [drop()]})
    spoil(message)
    verdict, rejection = b.receive(message)
    assert verdict is Verdict.REJECTED and rejection is not None
    assert rejection.error_type == error_type and phrase in rejection.description
    assert b.order_id == "" and b.node_states() == []
    assert [e["errorType"] for e in b.error_states()] == [error_type]


def test_released_after_unreleased_is_malformed() -> None:
    message = order("o1", 0, ["S", "J1", "T1"], released=1)
    message["nodes"][2]["released"] = True
    message["edges"][1]["released"] = True
    _, rejection = book().receive(message)
    assert rejection is not None and "follows an unreleased" in rejection.description


def test_unsupported_action_names_the_action_as_reference() -> None:
    message = order("o1", 0, ["S", "T1"], released=2, actions={"T1": [drop("a9", "weld")]})
    _, rejection = book().receive(message)
    assert rejection is not None and ("actionId", "a9") in rejection.references


def test_the_same_update_twice_is_discarded_and_an_older_one_refused() -> None:
    b = book()
    b.receive(order("o1", 0, ["S", "J1"], released=2))
    b.receive(order("o1", 1, ["J1", "T1"], released=2, first_sequence_id=2))
    assert b.receive(order("o1", 1, ["J1", "T1"], released=2, first_sequence_id=2)) == (
        Verdict.DUPLICATE,
        None,
    )
    verdict, rejection = b.receive(order("o1", 0, ["S", "J1"], released=2))
    assert verdict is Verdict.REJECTED and rejection is not None
    assert rejection.error_type == "orderUpdateError" and "older" in rejection.description
    assert b.order_update_id == 1 and [n["nodeId"] for n in b.node_states()] == ["S", "J1", "T1"]


def test_an_update_stitches_onto_the_decision_point_and_replaces_the_horizon() -> None:
    b = book()
    b.receive(order("o1", 0, ["S", "J1", "J2", "T2"], released=2))  # base S J1, horizon J2 T2
    b.reach_node(0)
    assert b.decision_point() == ("J1", 2)
    verdict, _ = b.receive(order("o1", 1, ["J1", "T1"], released=2, first_sequence_id=2))
    assert verdict is Verdict.ACCEPTED_UPDATE
    assert [(n["nodeId"], n["sequenceId"]) for n in b.node_states()] == [("J1", 2), ("T1", 4)]
    assert all(n["released"] for n in b.node_states())


def test_an_update_that_does_not_start_at_the_decision_point_is_refused() -> None:
    b = book()
    b.receive(order("o1", 0, ["S", "J1", "J2"], released=2))
    _, rejection = b.receive(order("o1", 1, ["J2", "T2"], released=2, first_sequence_id=4))
    assert rejection is not None and rejection.error_type == "orderUpdateError"
    assert "base ends at J1/2" in rejection.description
    assert [n["nodeId"] for n in b.node_states()] == ["S", "J1", "J2"]


def test_an_update_after_the_base_was_completed_continues_from_the_last_node() -> None:
    b = book()
    b.receive(order("o1", 0, ["S", "J1"], released=2))
    b.reach_node(0)
    b.reach_node(2)
    assert not b.executing()
    _, wrong = b.receive(order("o1", 1, ["J1", "T1"], released=2, first_sequence_id=6))
    assert wrong is not None and wrong.error_type == "orderUpdateError"
    verdict, _ = b.receive(order("o1", 2, ["J1", "T1"], released=2, first_sequence_id=2))
    assert verdict is Verdict.ACCEPTED_UPDATE and b.errors == []
    assert [n["nodeId"] for n in b.node_states()] == ["T1"]


def test_a_new_order_while_executing_is_refused_until_cancelled() -> None:
    b = book()
    b.receive(order("o1", 0, ["S", "J1", "T1"], released=3, actions={"T1": [drop()]}))
    _, rejection = b.receive(order("o2", 0, ["S", "J2"], released=2))
    assert rejection is not None and rejection.error_type == "orderError"
    assert b.cancel() is True
    assert b.actions["drop-1"].status == "FAILED" and b.node_states() == []
    assert b.receive(order("o2", 0, ["S", "J2"], released=2))[0] is Verdict.ACCEPTED_NEW
    assert b.order_id == "o2" and b.errors == []


def test_cancel_without_an_order_says_so() -> None:
    assert book().cancel() is False


def test_a_new_order_must_start_where_the_agv_stands() -> None:
    b = OrderBook("agv-1", frozenset({"drop"}), reachable_now=lambda node: node.node_id == "S")
    _, rejection = b.receive(order("o1", 0, ["J1", "T1"], released=2))
    assert rejection is not None and rejection.error_type == "noRouteError"
    assert ("nodeId", "J1") in rejection.references


def test_errors_are_valid_state_errors() -> None:
    b = book()
    b.receive(order("o1", 0, ["S", "X9"], released=2))
    error_list = b.error_states()
    state_items = {"errors": error_list}
    # the errors array alone, checked against the state schema's definition of it
    assert not [p for p in problems("state", state_items) if p.startswith("errors")]


def test_headers_count_per_topic_and_carry_the_protocol_version() -> None:
    h = Headers("agv-1")
    assert [h.next("state")["headerId"] for _ in range(3)] == [0, 1, 2]
    assert h.next("connection")["headerId"] == 0
    assert h.next("state")["version"] == "2.1.0"
    assert timestamp().endswith("Z") and len(timestamp()) == len("2017-04-15T11:40:03.12Z")


def test_validate_names_every_problem() -> None:
    with pytest.raises(InvalidMessageError, match="orderId"):
        validate("order", {"headerId": 0})
