"""A robot as a VDA 5050 AGV over a real Mosquitto: orders driven node by node, a base that ends
at a decision point and an update that extends it, pick and drop with the drop point as action
parameters or from the edge server, pause, cancellation, state requests, refusals in `state`,
and every message checked against the official schemas on arrival."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import harness.track_vehicle
import pytest
from harness.scripted_master import ScriptedMaster, action, status

from agv.map import load_map
from agv.map.format import default_map_path
from agv.vda5050.agent import Agent
from agv.vda5050.broker import Broker, BrokerAccess
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import Credentials
from agv.vda5050.topics import topic

CELL = load_map(default_map_path())
SPEED_MM_S = 3000.0  # fast: the protocol is under test here, not the driving


class TrackVehicle(harness.track_vehicle.TrackVehicle):
    """The harness's tape-following stand-in, on the default map (the protocol is under test
    here, not the driving)."""

    def __init__(self, node: str) -> None:
        super().__init__(CELL, node, SPEED_MM_S)


@pytest.fixture(scope="module")
def broker() -> Iterator[BrokerAccess]:
    with Broker(["agv-1"]) as access:
        yield access


@pytest.fixture
def cell(broker: BrokerAccess) -> Iterator[tuple[Agent, TrackVehicle, ScriptedMaster]]:
    master = ScriptedMaster(broker, CELL)
    vehicle = TrackVehicle("S")
    agent = Agent(vehicle, CELL, "agv-1", "S", VehicleSpec(speed_max_m_s=0.3))
    agent.connect(broker.url, Credentials("agv-1", broker.passwords["agv-1"]))
    yield agent, vehicle, master
    agent.disconnect()
    master.link.close()
    assert master.invalid == []  # everything the robot sent passed its schema on arrival


def test_online_factsheet_and_state_at_connect(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, _, master = cell
    state = master.until(lambda s: True)
    assert state["lastNodeId"] == "S" and state["agvPosition"]["x"] == pytest.approx(-0.42)
    deadline = time.monotonic() + 3
    while "factsheet" not in master.last and time.monotonic() < deadline:
        time.sleep(0.05)
    assert master.last["connection"]["connectionState"] == "ONLINE"
    assert master.last["factsheet"]["typeSpecification"]["agvKinematic"] == "DIFF"


def test_an_order_is_driven_node_by_node_with_pick_and_drop(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    agent, vehicle, master = cell
    master.order(
        "o1",
        0,
        ["S", "J1", "J2", "T2"],
        released=4,
        actions={
            "S": [action("p1", "pick")],
            "T2": [action("d1", "drop", dropPointX=0.43, dropPointY=0.15)],
        },
    )
    seen_nodes = set()

    def done(state: dict[str, Any]) -> bool:
        seen_nodes.add(state["lastNodeId"])
        return status(state, "d1") == "FINISHED"

    final = master.until(done)
    assert {"J1", "J2", "T2"} <= seen_nodes
    assert final["lastNodeId"] == "T2" and final["nodeStates"] == [] and final["edgeStates"] == []
    assert status(final, "p1") == "FINISHED" and final["loads"] == []
    assert vehicle.drops == [pytest.approx((430.0, 150.0))]
    assert final["agvPosition"]["x"] == pytest.approx(0.42, abs=1e-6)


def test_the_robot_stops_at_the_decision_point_until_the_base_is_extended(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, _, master = cell
    master.order("o2", 0, ["S", "J1", "J2", "T2"], released=2)
    stopped = master.until(lambda s: s["lastNodeId"] == "J1" and not s["driving"])
    assert [n["nodeId"] for n in stopped["nodeStates"]] == ["J2", "T2"]
    assert not any(n["released"] for n in stopped["nodeStates"])
    time.sleep(0.3)
    assert master.last["state"]["lastNodeId"] == "J1"  # still waiting
    master.order("o2", 1, ["J1", "J2", "T2"], released=3, first_seq=2)
    final = master.until(lambda s: s["lastNodeId"] == "T2")
    assert final["orderUpdateId"] == 1 and final["lastNodeSequenceId"] == 6


def test_cancel_stops_at_the_next_node_and_fails_the_waiting_drop(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    agent, vehicle, master = cell
    master.order(
        "o3", 0, ["S", "J1", "J2", "J3", "T3"], released=5, actions={"T3": [action("d3", "drop")]}
    )
    master.until(lambda s: s["driving"])
    master.instant("cancelOrder", "c1")
    final = master.until(lambda s: status(s, "c1") == "FINISHED")
    assert status(final, "d3") == "FAILED" and final["nodeStates"] == []
    assert final["lastNodeId"] in {"J1", "J2", "J3"} and not final["driving"]
    assert vehicle.drops == []
    # a new order is taken from where it stopped
    at = final["lastNodeId"]
    master.order(
        "o4", 0, [at, "J1", "S"] if at != "J1" else [at, "S"], released=3 if at != "J1" else 2
    )
    master.until(lambda s: s["orderId"] == "o4" and s["lastNodeId"] == "S")


def test_cancel_without_an_order_fails_with_no_order_to_cancel(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, _, master = cell
    master.instant("cancelOrder", "c2")
    state = master.until(lambda s: status(s, "c2") == "FAILED")
    assert any(
        e["errorType"] == "noOrderToCancel"
        and e["errorLevel"] == "WARNING"
        and {"referenceKey": "actionId", "referenceValue": "c2"} in e["errorReferences"]
        for e in state["errors"]
    )


def test_pause_holds_the_robot_and_resume_goes_on(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, vehicle, master = cell
    master.instant("startPause", "pause-1")
    master.until(lambda s: s["paused"] and status(s, "pause-1") == "FINISHED")
    master.order("o5", 0, ["S", "J1", "T1"], released=3)
    time.sleep(0.5)
    assert master.last["state"]["lastNodeId"] == "S" and (vehicle.x, vehicle.y) == CELL.nodes["S"]
    master.instant("stopPause", "pause-2")
    final = master.until(lambda s: s["lastNodeId"] == "T1")
    assert not final["paused"]


def test_a_malformed_order_is_reported_in_state_and_nothing_moves(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, vehicle, master = cell
    master.order("o6", 0, ["S", "J1", "X9"], released=3)  # X9 is not on the map
    state = master.until(lambda s: bool(s["errors"]))
    assert state["errors"][0]["errorType"] == "noRouteError" and state["orderId"] == ""
    master.link._client.publish(topic("agv-1", "order"), b'{"orderId": 1}')
    state = master.until(lambda s: any(e["errorType"] == "validationError" for e in s["errors"]))
    assert (vehicle.x, vehicle.y) == CELL.nodes["S"]


def test_a_drop_without_a_point_asks_the_vehicle_and_a_failure_is_an_error(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, vehicle, master = cell
    master.order("o7", 0, ["S", "J1", "T1"], released=3, actions={"T1": [action("d7", "drop")]})
    master.until(lambda s: status(s, "d7") == "FINISHED")
    assert vehicle.drops == [None]
    vehicle.fail_at = "J1"
    master.order("o8", 0, ["T1", "J1", "S"], released=3)
    state = master.until(lambda s: any(e["errorType"] == "vehicleError" for e in s["errors"]))
    assert "lost the line" in state["errors"][-1]["errorDescription"]


def test_state_and_factsheet_on_request_and_visualization_at_10_hz(
    cell: tuple[Agent, TrackVehicle, ScriptedMaster],
) -> None:
    _, _, master = cell
    time.sleep(0.3)
    before = dict(master.counts)
    master.instant("stateRequest", "s1")
    master.instant("factsheetRequest", "f1")
    master.until(lambda s: status(s, "s1") == "FINISHED" and status(s, "f1") == "FINISHED")
    time.sleep(1.0)
    assert master.counts["factsheet"] > before.get("factsheet", 0)
    assert master.counts["visualization"] - before.get("visualization", 0) >= 8
