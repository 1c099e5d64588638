"""The warm marker path of a fixed camera: the same photo again gives the full search's answer,
and a moved camera or a covered marker sends the request back to the full search."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from edge_fixtures import SyntheticScene, render_scene, shared_model

from edge.config import EdgeConfig
from edge.serve.service import EdgeService, Outcome
from edge.vision.warm_markers import recheck, remember

CFG = EdgeConfig()


def jpeg(image_bgr: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    return buf.tobytes()


def shifted(scene: SyntheticScene, dx_px: float, dy_px: float) -> bytes:
    """The scene's photo as from a camera moved by (dx, dy) px."""
    h, w = scene.image_bgr.shape[:2]
    m = np.array([[1.0, 0.0, dx_px], [0.0, 1.0, dy_px]])
    return jpeg(cv2.warpAffine(scene.image_bgr, m, (w, h), borderMode=cv2.BORDER_REPLICATE))


def is_warm(outcome: Outcome) -> bool:
    return "warm_ms" in outcome.timings_ms and "unet_ms" not in outcome.timings_ms


@pytest.fixture(scope="module")
def scene() -> SyntheticScene:
    return render_scene(5)


@pytest.fixture(scope="module")
def first(scene: SyntheticScene) -> Outcome:
    """The scene's first request (the full search), which leaves the warm state."""
    return EdgeService(CFG, shared_model()).run(lambda: scene.jpeg)


def warmed(first: Outcome) -> EdgeService:
    """A service that has seen the scene (its warm state is the first request's)."""
    service = EdgeService(CFG, shared_model())
    service.warm = first.result.warm
    assert service.warm is not None
    return service


@pytest.mark.parametrize("min_side_px", [1600, 800])  # decoded whole, and at half size
def test_warm_path_gives_the_cold_answer(scene: SyntheticScene, min_side_px: int) -> None:
    service = EdgeService(CFG.replace(decode_min_side_px=min_side_px), shared_model())
    cold = service.run(lambda: scene.jpeg)
    assert "unet_ms" in cold.timings_ms and "warm_ms" not in cold.timings_ms
    assert service.warm is not None
    warm = service.run(lambda: scene.jpeg)
    assert is_warm(warm)
    gap = np.linalg.norm(warm.result.markers.markers_px - cold.result.markers.markers_px, axis=1)
    assert gap.max() < 0.3, gap
    assert warm.result.markers.found.all() and not warm.result.markers.recovered.any()
    a, b = warm.result.chosen, cold.result.chosen
    assert a.destination == b.destination
    assert np.hypot(a.drop.x_mm - b.drop.x_mm, a.drop.y_mm - b.drop.y_mm) < 0.3
    assert abs(a.drop.radius_mm - b.drop.radius_mm) < 0.3
    assert abs(a.confidence - b.confidence) < 0.05


def test_moved_camera_falls_back_to_the_full_search(scene: SyntheticScene, first: Outcome) -> None:
    service = warmed(first)
    moved = shifted(scene, 30.0, 12.0)
    first = service.run(lambda: moved)
    assert "warm_ms" in first.timings_ms and "unet_ms" in first.timings_ms  # tried, refused
    err = np.linalg.norm(first.result.markers.markers_px - (scene.markers_px + [30, 12]), axis=1)
    assert err.max() < 0.5, err
    assert is_warm(service.run(lambda: moved))  # the new position is the warm one now


def test_small_camera_shift_is_followed(scene: SyntheticScene, first: Outcome) -> None:
    service = warmed(first)
    photo = shifted(scene, 1.5, -1.0)
    nudged = service.run(lambda: photo)
    assert is_warm(nudged)
    cold = EdgeService(CFG, shared_model()).run(lambda: photo)
    gap = np.linalg.norm(nudged.result.markers.markers_px - cold.result.markers.markers_px, axis=1)
    assert gap.max() < 0.3, gap
    moved = nudged.result.markers.markers_px - first.result.markers.markers_px
    assert np.allclose(moved.mean(axis=0), [1.5, -1.0], atol=0.3)


def test_a_covered_marker_is_not_re_checked_but_searched(
    scene: SyntheticScene, first: Outcome
) -> None:
    service = warmed(first)
    covered = scene.image_bgr.copy()
    u, v = scene.markers_px[3]
    cv2.circle(covered, (round(u), round(v)), 22, (90, 120, 150), -1)  # a hand over M3
    out = service.run(lambda: jpeg(covered))
    assert "unet_ms" in out.timings_ms  # all ten must pass for the warm path
    assert out.result.markers.recovered[3]
    assert service.warm is None  # a recovered marker is not a state to re-check


def test_recheck_refuses_another_image_size(scene: SyntheticScene, first: Outcome) -> None:
    warm = first.result.warm
    assert warm is not None
    gray = cv2.cvtColor(scene.image_bgr, cv2.COLOR_BGR2GRAY)
    assert recheck(gray, warm, CFG) is not None
    assert recheck(cv2.resize(gray, None, fx=0.5, fy=0.5), warm, CFG) is None
    blank = np.full_like(gray, 128)
    assert recheck(blank, warm, CFG) is None  # no saddles where the markers were


def test_warm_state_needs_every_marker_detected(scene: SyntheticScene, first: Outcome) -> None:
    gray = cv2.cvtColor(scene.image_bgr, cv2.COLOR_BGR2GRAY)
    markers = dataclasses.replace(first.result.markers, found=first.result.markers.found.copy())
    assert remember(markers, gray, CFG) is not None
    markers.found[2] = False
    assert remember(markers, gray, CFG) is None


def test_warm_path_can_be_switched_off(scene: SyntheticScene, first: Outcome) -> None:
    service = EdgeService(CFG.replace(warm_markers=False), shared_model())
    service.warm = first.result.warm
    assert "unet_ms" in service.run(lambda: scene.jpeg).timings_ms
