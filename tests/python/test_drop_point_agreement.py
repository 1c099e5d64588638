"""The drop point has one definition and two implementations: the simulator's truth
(agv.sim.drop_truth) and the edge server's (edge.vision.droppoint). They must agree on the same
shapes."""

import math

import pytest
from shapely.geometry import Polygon, box

from agv.sim.drop_areas import SHAPE_KINDS, lay_drop_area
from agv.sim.drop_truth import clip_to_square, true_drop_point
from edge.vision.droppoint import drop_point

SPACING_MM = 280.0


def _square(k: int) -> Polygon:
    return box(SPACING_MM * (k - 1), 0.0, SPACING_MM * k, SPACING_MM)


@pytest.mark.parametrize("kind", SHAPE_KINDS)
def test_both_implementations_agree_on_random_areas(kind: str) -> None:
    errors, radius_gaps = [], []
    for seed in range(12):
        k = 1 + seed % 4
        truth = lay_drop_area(k, seed, kind=kind)
        sim = true_drop_point(truth.polygon_mm, _square(k))
        ours = drop_point(clip_to_square(truth.polygon_mm, _square(k)))
        radius_gaps.append(abs(sim.radius_mm - ours.radius_mm))
        errors.append(math.dist(sim.point_mm, (ours.x_mm, ours.y_mm)))
    # The radii differ only by the truth's 0.05 mm search precision.
    assert max(radius_gaps) <= 0.06
    # Points differ by far less than the benchmark's 1.5 mm median target (measured: at most
    # 0.13 mm over these 60 shapes). A shape whose two lobes tie within the tolerance could flip
    # between lobes; none of these does.
    assert sorted(errors)[len(errors) // 2] < 0.05
    assert max(errors) < 0.5


@pytest.mark.parametrize(
    ("shape", "expected"),
    [
        (box(300, 50, 400, 90), (350.0, 70.0)),  # a 100 x 40 rectangle: its middle, not an end
        (box(20, 20, 120, 120), (70.0, 70.0)),
    ],
)
def test_both_give_the_middle_of_the_ridge(shape: Polygon, expected: tuple[float, float]) -> None:
    k = 1 + int(shape.bounds[0] // SPACING_MM)
    sim = true_drop_point(shape, _square(k))
    ours = drop_point(shape)
    assert math.dist(sim.point_mm, expected) < 0.05
    assert math.dist((ours.x_mm, ours.y_mm), expected) < 0.05
