"""Our robot driven by a master control someone else wrote: the vda5050-sdk package from PyPI
(its MasterClient, OrderBuilder and models) sends a pick at the source and a drop at a terminal
over a real Mosquitto; the robot carries them out and the SDK sees it in `state`."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from typing import Any

import pytest
from harness.track_vehicle import TrackVehicle
from vda5050 import MasterClient, MasterConfig
from vda5050.domain.order import OrderBuilder
from vda5050.model.common import Action, ActionParameter
from vda5050.model.enums import BlockingType

from agv.map import load_map
from agv.map.format import default_map_path
from agv.vda5050.agent import Agent
from agv.vda5050.broker import Broker, BrokerAccess
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import Credentials
from agv.vda5050.map_units import node_position
from agv.vda5050.topics import MANUFACTURER

CELL = load_map(default_map_path())


@pytest.fixture
def robot() -> Iterator[tuple[BrokerAccess, TrackVehicle]]:
    with Broker(["agv-1"]) as access:
        vehicle = TrackVehicle(CELL, "S")
        agent = Agent(vehicle, CELL, "agv-1", "S", VehicleSpec(0.3))
        agent.connect(access.url, Credentials("agv-1", access.passwords["agv-1"]))
        yield access, vehicle
        agent.disconnect()


def sdk_order() -> Any:
    """Built with the SDK's own builder: S -> J1 -> J2 -> T2, pick at S, drop at T2."""
    builder = OrderBuilder(order_id="sdk-1", manufacturer=MANUFACTURER, serial_number="agv-1")
    actions = {
        "S": [Action(action_type="pick", action_id="sdk-pick", blocking_type=BlockingType.HARD)],
        "T2": [
            Action(
                action_type="drop",
                action_id="sdk-drop",
                blocking_type=BlockingType.HARD,
                action_parameters=[
                    ActionParameter(key="dropPointX", value=0.40),
                    ActionParameter(key="dropPointY", value=0.12),
                ],
            )
        ],
    }
    path = ["S", "J1", "J2", "T2"]
    for i, node in enumerate(path):
        pos = node_position(CELL, node)
        builder.add_node(
            node, x=pos["x"], y=pos["y"], map_id=pos["mapId"], actions=actions.get(node)
        )
        if i + 1 < len(path):
            builder.add_edge(node, path[i + 1])
    return builder.build()


def test_the_sdk_master_has_our_robot_pick_and_drop(
    robot: tuple[BrokerAccess, TrackVehicle],
) -> None:
    access, vehicle = robot

    async def run() -> dict[str, str]:
        config = MasterConfig(
            broker_url=access.url,
            username="master",
            password=access.passwords["master"],
            client_id="sdk-master",
            validate_messages=True,
        )
        statuses: dict[str, str] = {}
        finished = asyncio.Event()
        seen = asyncio.Event()
        async with MasterClient(config) as master:

            @master.on_state
            def on_state(state: Any, _key: Any) -> None:
                seen.set()
                for a in state.action_states:
                    statuses[a.action_id] = str(a.action_status.value)
                if statuses.get("sdk-drop") in ("FINISHED", "FAILED"):
                    finished.set()

            await asyncio.wait_for(seen.wait(), timeout=10)
            result = await master.dispatch(sdk_order(), f"{MANUFACTURER}/agv-1")
            assert result.accepted, result
            await asyncio.wait_for(finished.wait(), timeout=20)
        return statuses

    statuses = asyncio.run(run())
    assert statuses == {"sdk-pick": "FINISHED", "sdk-drop": "FINISHED"}
    assert vehicle.drops == [pytest.approx((400.0, 120.0))]
    assert (vehicle.x, vehicle.y) == CELL.nodes["T2"]
