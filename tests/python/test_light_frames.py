"""The line pipeline's centre on rendered frames with known truth (harness.light_frames), under
the nominal light and each named light condition: within 2 px of the tape's true centroid."""

from __future__ import annotations

import numpy as np
import pytest
from harness.light_frames import tape_centroid_u_px, truth_frames

from agv.config import LineConfig
from agv.sim.cameras import FisheyeCamera
from agv.sim.light_conditions import CONDITIONS
from agv.vision import LinePipeline

# the conditions the C++ pipeline does not hold yet (lost views or centres off by more than 2 px)
NOT_YET = {"arm_shadow", "tape_glare"}


def test_the_truth_moves_with_the_offset_and_is_symmetric() -> None:
    camera, line = FisheyeCamera(), LineConfig()
    centre = tape_centroid_u_px(camera, line, 0.0, 0.0)
    assert centre == pytest.approx((camera.width - 1) / 2.0, abs=1e-6)
    left = tape_centroid_u_px(camera, line, 5.0, 0.0)  # robot left of the tape: tape to its right
    right = tape_centroid_u_px(camera, line, -5.0, 0.0)
    assert left > centre + 5.0 and left - centre == pytest.approx(centre - right, abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="pipeline not robust yet"))
        if n in NOT_YET
        else n
        for n in ["", *CONDITIONS]
    ],
)
def test_the_pipeline_centre_lies_within_2_px_of_the_truth(name: str) -> None:
    pipeline = LinePipeline(LineConfig().to_params())
    misses = []
    for frame in truth_frames(name, 10, seed=3):
        observation = pipeline.process(frame.image_bgr)
        assert observation.path_found, (name, frame.x_mm)
        misses.append(abs(observation.centroid_x_px - frame.centre_u_px))
    assert max(misses) <= 2.0, misses
    assert float(np.median(misses)) <= 1.0
