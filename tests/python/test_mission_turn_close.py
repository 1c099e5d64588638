"""Turns in place end with the robot facing along the branch, not at the line's first sighting
(frames rendered by the simulator, the C++ pipeline, the ruckig profile; the sim clock drives)."""

from __future__ import annotations

import math

import pytest

from agv.config import AgvConfig
from agv.mission.job import JobResult
from agv.mission.route_runner import turned_since
from agv.mission.turns import turn_to_line
from agv.sim.config import DriveConfig, SimConfig
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner

UNUSED_EDGE = "http://127.0.0.1:9"  # these tests never ask the edge server
J1_MM = (140.0, -400.0)  # the branch to T1 leaves J1 at +90 deg (the default map)


def turn_on_j1(grip: float, angle_rad: float, heading_rad: float, config: AgvConfig) -> float:
    """Turn by angle_rad on J1 from heading_rad; the true heading error (deg) at the close."""
    drive = DriveConfig(slip=1.0 - grip, speed_noise=0.02, yaw_noise_rad_s=0.01)
    world = SimWorld(None, seed=11, config=SimConfig(drive=drive))
    world.set_pose(*J1_MM, heading_rad)
    runner = build_sim_runner(config, world, UNUSED_EDGE)
    runner.reset_pose(*J1_MM, heading_rad)
    behaviour = turn_to_line(angle_rad, config.turn, config.vehicle, turned_since(runner.dr))
    closed, _ = runner.drive(behaviour, JobResult(1, started_s=world.time_s))
    assert closed
    error_rad = world.pose.heading_rad - (heading_rad + angle_rad)
    return math.degrees(math.atan2(math.sin(error_rad), math.cos(error_rad)))


@pytest.mark.parametrize("grip", [1.0, 0.95, 0.85])
def test_a_right_turn_ends_facing_along_the_branch(grip: float) -> None:
    """At the first sighting the heading is ~10 deg short; the turn goes on until centred."""
    assert turn_on_j1(grip, math.pi / 2, 0.0, AgvConfig()) == pytest.approx(0.0, abs=2.5)


def test_a_left_turn_ends_facing_along_the_branch() -> None:
    """Back from T1 (facing -y), the left turn of -90 deg onto the way to S."""
    error_deg = turn_on_j1(0.95, -math.pi / 2, -math.pi / 2, AgvConfig())
    assert error_deg == pytest.approx(0.0, abs=2.5)


def test_closing_at_the_first_sighting_leaves_the_turn_short() -> None:
    """The old close (any |error| <= reacquire_error_max) stops about 10 deg before the branch."""
    config = AgvConfig()
    config.turn.centred_error_max = config.turn.reacquire_error_max
    assert turn_on_j1(1.0, math.pi / 2, 0.0, config) < -6.0
