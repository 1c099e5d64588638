"""Marker stage: U-Net heatmap on the real master sample, saddle refinement, the 2 x 5 layout fit
(outliers, missing markers), and the whole stage on a rendered scene with truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from edge_fixtures import render_scene, shared_model

from edge.config import EdgeConfig
from edge.errors import MarkersNotFoundError
from edge.train.data import load_master
from edge.vision.candidates import heatmap_candidates
from edge.vision.heatmap import marker_heatmap, reduce_image
from edge.vision.layout import _project, fit_layout, layout_mm
from edge.vision.markers import detect_markers
from edge.vision.model import WEIGHTS_PATH
from edge.vision.saddle import refine_saddle, saddle_score

CFG = EdgeConfig()


def test_shipped_weights_are_small() -> None:
    assert WEIGHTS_PATH.stat().st_size < 5_000_000


def test_master_sample_marker_is_found_at_its_label() -> None:
    image_rgb, mask = load_master()
    ys, xs = np.nonzero(mask)
    truth = np.array([xs.mean(), ys.mean()])
    for scale in (0.25, 0.5):  # the marker at about 18 and 36 px diameter
        small = cv2.resize(image_rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        heat = marker_heatmap(shared_model(), small)
        cands = heatmap_candidates(heat, scale)
        assert len(cands) >= 1
        best = cands[0]
        assert np.hypot(best.u_px - truth[0], best.v_px - truth[1]) < 6
        pred = cv2.resize((heat > 0.5).astype(np.uint8), mask.shape[::-1]) > 0
        iou = (pred & (mask > 0)).sum() / (pred | (mask > 0)).sum()
        assert iou > 0.5


# where the four quadrants meet in master.png, read off a 4x enlargement by eye; the label's
# disc is centred about 5 px away from it (the label is a hand-drawn disc)
MASTER_SADDLE_PX = (360.0, 361.5)


def test_master_sample_saddle_refines_to_the_quadrant_meeting_point() -> None:
    image_rgb, mask = load_master()
    gray = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2GRAY)
    ys, xs = np.nonzero(mask)
    u, v = xs.mean(), ys.mean()
    refined = refine_saddle(gray, u, v, 36)
    assert refined is not None
    assert np.hypot(refined[0] - MASTER_SADDLE_PX[0], refined[1] - MASTER_SADDLE_PX[1]) < 1.0
    assert np.hypot(refined[0] - u, refined[1] - v) < 7
    assert refined[2] > 0.5


def _supersampled_marker(centre: tuple[float, float], radius: float, angle_deg: float):
    """A cross-hair drawn at 8x and area-averaged down (exact anti-aliasing, no drawing bias)."""
    k = 8
    big = np.full((200 * k, 200 * k), 180, np.uint8)
    c = (round(((centre[0] + 0.5) * k - 0.5) * 16), round(((centre[1] + 0.5) * k - 0.5) * 16))
    for q in range(4):
        cv2.ellipse(
            big,
            c,
            (int(radius * k * 16),) * 2,
            angle_deg,
            90 * q,
            90 * (q + 1),
            240 if q % 2 else 15,
            -1,
            cv2.LINE_8,
            4,
        )
    return cv2.resize(big, (200, 200), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize(("centre", "angle"), [((100.3, 99.6), 20), ((97.5, 101.25), -35)])
def test_saddle_refinement_is_sub_pixel_on_a_drawn_marker(centre, angle) -> None:
    img = cv2.GaussianBlur(_supersampled_marker(centre, 30, angle), (0, 0), 1.0)
    refined = refine_saddle(img, centre[0] + 4.0, centre[1] - 3.0, 30)
    assert refined is not None
    assert np.hypot(refined[0] - centre[0], refined[1] - centre[1]) < 0.2


def test_saddle_score_rejects_an_edge_and_a_plain_blob() -> None:
    edge = np.zeros((100, 100), np.uint8)
    edge[:, 50:] = 255
    blob = np.full((100, 100), 200, np.uint8)
    cv2.circle(blob, (50, 50), 20, 20, -1)
    assert saddle_score(edge.astype(np.float32), 50, 50, 15) == 0.0
    assert saddle_score(blob.astype(np.float32), 50, 50, 15) < 0.1


def _projected_layout(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h = np.array([[2.3, 0.1, 400], [-0.05, 2.2, 900], [1e-5, 2e-5, 1]])
    h[:2, :2] += rng.uniform(-0.1, 0.1, (2, 2))
    return _project(h, layout_mm()) + rng.normal(0, 0.4, (10, 2))


@pytest.mark.parametrize("seed", range(5))
def test_layout_fit_orders_markers_and_rejects_outliers(seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = _projected_layout(seed)
    pts = np.concatenate([truth, rng.uniform(0, 3200, (5, 2))])
    perm = rng.permutation(len(pts))
    fit = fit_layout(pts[perm])
    assert fit is not None
    assert list(perm[fit.assignment]) == list(range(10))
    assert fit.residual_px < 1.5


def test_layout_fit_with_two_missing_markers() -> None:
    truth = _projected_layout(7)
    keep = [0, 1, 2, 4, 5, 6, 7, 8]  # M3 and M9 missing
    fit = fit_layout(truth[keep])
    assert fit is not None
    assert list(fit.assignment) == [0, 1, 2, -1, 3, 4, 5, 6, 7, -1]
    predicted = _project(fit.homography, layout_mm())
    assert np.linalg.norm(predicted[[3, 9]] - truth[[3, 9]], axis=1).max() < 3


def test_layout_fit_gives_up_on_too_few_points() -> None:
    assert fit_layout(np.zeros((2, 2))) is None


def test_detect_markers_on_a_rendered_scene() -> None:
    scene = render_scene(11)
    result = detect_markers(scene.image_bgr, shared_model(), CFG)
    assert result.found.all()
    err = np.linalg.norm(result.markers_px - scene.markers_px, axis=1)
    assert err.max() < 1.5
    assert result.residual_px < 2.0


def test_a_missing_marker_is_recovered_and_flagged() -> None:
    scene = render_scene(12, missing=(4,))
    result = detect_markers(scene.image_bgr, shared_model(), CFG)
    assert list(np.nonzero(result.recovered)[0]) == [4]
    assert np.linalg.norm(result.markers_px[4] - scene.markers_px[4]) < 3


def test_no_markers_is_a_typed_error() -> None:
    scene = render_scene(13, markers=False, size=(820, 616))
    with pytest.raises(MarkersNotFoundError, match="found 0 of 10 markers"):
        detect_markers(scene.image_bgr, shared_model(), CFG)


def test_reduce_image_scale() -> None:
    small, scale = reduce_image(np.zeros((2464, 3280, 3), np.uint8), 512)
    assert small.shape == (385, 512, 3)
    assert scale == pytest.approx(512 / 3280)
