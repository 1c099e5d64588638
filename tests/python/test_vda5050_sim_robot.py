"""The simulated robot's mission driven by VDA 5050 orders over a real Mosquitto: out to a
terminal with pick and drop (the drop point as action parameters), the object placed where the
order says, and back to the source after a U-turn."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from harness.scripted_master import ScriptedMaster, action, status

from agv.config import AgvConfig
from agv.sim.world import SimWorld
from agv.vda5050.agent import Agent
from agv.vda5050.broker import Broker
from agv.vda5050.factsheet import VehicleSpec
from agv.vda5050.link import Credentials
from agv.wiring.run import build_sim_runner
from agv.wiring.vda5050_vehicle import MissionVehicle

pytestmark = pytest.mark.slow


@pytest.fixture
def sim_robot() -> Iterator[tuple[SimWorld, MissionVehicle, ScriptedMaster]]:
    with Broker(["agv-1"]) as access:
        world = SimWorld(seed=11)
        runner = build_sim_runner(AgvConfig(), world, "http://127.0.0.1:9")
        vehicle = MissionVehicle(runner, world.cell_map)
        agent = Agent(vehicle, world.cell_map, "agv-1", "S", VehicleSpec(0.15))
        agent.connect(access.url, Credentials("agv-1", access.passwords["agv-1"]))
        master = ScriptedMaster(access, world.cell_map)
        yield world, vehicle, master
        agent.disconnect()
        master.link.close()
        assert master.invalid == []


def test_out_and_back_by_orders(sim_robot: tuple[SimWorld, MissionVehicle, ScriptedMaster]) -> None:
    world, vehicle, master = sim_robot
    master.order(
        "out",
        0,
        ["S", "J1", "J2", "T2"],
        released=4,
        actions={
            "S": [action("p", "pick")],
            "T2": [action("d", "drop", dropPointX=0.43, dropPointY=0.12)],
        },
    )
    done = master.until(lambda s: status(s, "d") in ("FINISHED", "FAILED"), timeout_s=120)
    assert status(done, "d") == "FINISHED", done["errors"]
    placed = world.objects[-1].placed_mm
    assert math.dist(placed, (430.0, 120.0)) < 6.0
    assert done["loads"] == []
    master.order("back", 0, ["T2", "J2", "J1", "S"], released=4)
    home = master.until(
        lambda s: s["orderId"] == "back" and s["lastNodeId"] == "S" and not s["driving"],
        timeout_s=120,
    )
    x, y = home["agvPosition"]["x"] * 1000, home["agvPosition"]["y"] * 1000
    assert math.dist((x, y), world.cell_map.nodes["S"]) < 120.0  # stopped at the tape's end
    assert math.dist((world.pose.x_mm, world.pose.y_mm), (x, y)) < 15.0  # and knows it
