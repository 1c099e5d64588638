"""The edge server's pipeline, run in-process on the simulated cell's remote photo: a robot
standing in one destination's spur or at its terminal does not change the answer for another
destination."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from edge_fixtures import shared_model

from agv.sim.world import SimWorld
from edge.config import EdgeConfig
from edge.errors import NoDropAreaError
from edge.vision.pipeline import DestinationResult, compute_delivery

WIDTH_PX = 1640
AREAS = {1: 3, 3: 4}  # destination: the seed of its drop area


def photo(robot_at: tuple[float, float, float] | None) -> tuple[SimWorld, np.ndarray]:
    """A fresh world (the same seed, so the same noise) with areas in 1 and 3, another robot
    standing at robot_at, and its first remote photo."""
    world = SimWorld(seed=12)
    for k, seed in AREAS.items():
        world.lay_drop_area(k, seed)
    if robot_at is not None:
        world.add_robot(*robot_at)
    return world, world.render_remote(WIDTH_PX)


@functools.lru_cache(maxsize=4)
def answers(robot_at: tuple[float, float, float] | None) -> dict[int, DestinationResult]:
    """The edge's answer for destinations 1 and 3 (asked one at a time)."""
    _, image = photo(robot_at)
    return {
        k: compute_delivery(image, shared_model(), EdgeConfig(), destination=k).chosen
        for k in AREAS
    }


@pytest.mark.parametrize(
    "robot_at",
    [(420.0, -200.0, math.pi / 2), (420.0, -20.0, math.pi / 2), (700.0, -250.0, -math.pi / 2)],
    ids=["spur_2", "terminal_2", "spur_3_facing_back"],
)
def test_a_robot_in_another_spur_leaves_the_answer_unchanged(robot_at):
    alone, crowded = answers(None), answers(robot_at)
    for k in AREAS:
        assert crowded[k].destination == k
        assert (crowded[k].drop.x_mm, crowded[k].drop.y_mm) == (
            alone[k].drop.x_mm,
            alone[k].drop.y_mm,
        )
        assert crowded[k].confidence == alone[k].confidence


def test_the_answers_are_the_truth_and_the_robot_is_in_the_photo():
    world, image = photo((420.0, -200.0, math.pi / 2))
    for k, answer in answers(None).items():
        truth = world.drop_areas[k].drop_point_mm
        assert math.dist((answer.drop.x_mm, answer.drop.y_mm), truth) < 3.0
    _, bare = photo(None)
    top = np.array([[420.0, -200.0, -100.0]])  # the hull's top, 100 mm up
    u, v = world.remote_camera(WIDTH_PX).project(top)[0].round().astype(int)
    assert abs(int(image[v, u].mean()) - int(bare[v, u].mean())) > 40


def test_a_robot_in_the_spur_is_not_a_drop_area():
    _, image = photo((420.0, -200.0, math.pi / 2))
    with pytest.raises(NoDropAreaError):
        compute_delivery(image, shared_model(), EdgeConfig(), destination=2)
