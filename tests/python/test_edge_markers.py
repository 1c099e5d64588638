"""Marker stage: U-Net heatmap on the real master sample, the quadrant score, saddle refinement,
the 2 x 5 layout fit (outliers, missing markers), the lens fit's leave-one-out residuals, and the
whole stage on a rendered scene with truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from edge_fixtures import render_scene, shared_model

from edge.config import EdgeConfig
from edge.errors import MarkersNotFoundError, ModelLoadError
from edge.train.data import load_master
from edge.vision.candidates import heatmap_candidates
from edge.vision.heatmap import marker_heatmap, window_heat
from edge.vision.homography import project
from edge.vision.layout import fit_layout, layout_mm
from edge.vision.lens import Lens, fit_lens_residuals
from edge.vision.markers import detect_markers
from edge.vision.model import WEIGHTS_PATH, MarkerUNet, load_model, save_model
from edge.vision.normalise import normalise_gray, reduced_gray
from edge.vision.quadrant import checker_score, quadrant_candidates, ring_scores
from edge.vision.saddle import corner_in_window, refine_saddle, saddle_score

CFG = EdgeConfig()


def test_shipped_weights_are_small() -> None:
    assert WEIGHTS_PATH.stat().st_size < 1_000_000


def test_an_rgb_model_file_is_refused_with_a_typed_error(tmp_path) -> None:
    path = tmp_path / "rgb.pt"
    save_model(MarkerUNet(in_channels=3), path)
    with pytest.raises(ModelLoadError, match="takes 3 input channels"):
        load_model(path)


def _master_gray(scale: float) -> np.ndarray:
    image_rgb, _ = load_master()
    small = cv2.resize(image_rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(small, cv2.COLOR_RGB2GRAY)


def test_master_sample_marker_is_found_at_its_label() -> None:
    _, mask = load_master()
    ys, xs = np.nonzero(mask)
    truth = np.array([xs.mean(), ys.mean()])
    for scale in (0.15, 0.3):  # the marker at about 11 and 21 px diameter
        heat = marker_heatmap(shared_model(), normalise_gray(_master_gray(scale)))
        cands = heatmap_candidates(heat, scale)
        assert len(cands) >= 1
        best = cands[0]  # the heatmap finds it to about 2 px of its input; the saddle refines
        assert np.hypot(best.u_px - truth[0], best.v_px - truth[1]) < 2 / scale
        pred = cv2.resize((heat > 0.5).astype(np.uint8), mask.shape[::-1]) > 0
        iou = (pred & (mask > 0)).sum() / (pred | (mask > 0)).sum()
        assert iou > 0.5


def test_master_sample_marker_is_seen_in_a_window_whatever_the_light() -> None:
    _, mask = load_master()
    ys, xs = np.nonzero(mask)
    centre = (np.array([[xs.mean(), ys.mean()]]) + 0.5) * 0.25 - 0.5
    gray = _master_gray(0.25).astype(np.float64)
    for look in (gray, 0.3 * gray, 255 * (gray / 255) ** 2.2, np.clip(gray * 2.5, 0, 255)):
        heat = window_heat(shared_model(), normalise_gray(look.astype(np.uint8)), centre, 24)
        assert heat.shape == (1, 56, 56)
        assert heat[0, 24:33, 24:33].max() > 0.5
    floor = normalise_gray(gray[2:50, 10:90].astype(np.uint8))  # plain wood: no marker
    assert window_heat(shared_model(), floor, np.array([[30.0, 30.0]]), 24).max() < 0.5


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


def test_corner_in_window_finds_a_covered_marker_not_a_flat_patch_or_an_edge() -> None:
    """corner_in_window: a marker whose lower half a finger covers up to just below the centre
    still has its corner where the quadrants meet; a flat patch and a straight edge have none."""
    centre = (100.3, 99.6)
    img = cv2.GaussianBlur(_supersampled_marker(centre, 30, 20), (0, 0), 1.0).astype(np.float32)
    covered = img.copy()
    covered[int(centre[1]) + 3 :, 60:140] = 150.0  # the finger: uniform, from 3 px below
    found = corner_in_window(covered.astype(np.uint8), centre[0] + 2.0, centre[1] - 1.5, 30)
    assert found is not None
    assert np.hypot(found[0] - centre[0], found[1] - centre[1]) < 0.5
    flat = np.full((200, 200), 120, np.uint8)
    edge = flat.copy()
    edge[:, 100:] = 20
    assert corner_in_window(flat, 100.0, 100.0, 30) is None
    assert corner_in_window(edge, 100.0, 100.0, 30) is None


def _projected_layout(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h = np.array([[2.3, 0.1, 400], [-0.05, 2.2, 900], [1e-5, 2e-5, 1]])
    h[:2, :2] += rng.uniform(-0.1, 0.1, (2, 2))
    return project(h, layout_mm()) + rng.normal(0, 0.4, (10, 2))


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
    predicted = project(fit.homography, layout_mm())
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


def test_reduced_gray_scale() -> None:
    small, scale = reduced_gray(np.zeros((2464, 3280, 3), np.uint8), 820)
    assert small.shape == (616, 820) and small.dtype == np.uint8
    assert scale == pytest.approx(0.25)
    same, one = reduced_gray(np.zeros((616, 820), np.uint8), 820)
    assert same.shape == (616, 820) and one == 1.0


def test_normalised_input_ignores_gain_and_offset() -> None:
    gray = _master_gray(0.25).astype(np.float64)
    base = normalise_gray(gray.astype(np.uint8))
    dim = normalise_gray((0.4 * gray + 20).astype(np.uint8))
    # equal up to the 8-bit rounding of the dimmed copy and the contrast floor
    assert np.abs(dim - base)[10:-10, 10:-10].mean() < 0.08
    assert base.min() >= -1 and base.max() <= 1


def test_quadrant_score_tells_a_cross_hair_from_an_edge_a_bar_and_a_corner() -> None:
    img = np.full((60, 240), 180, np.float32)
    img[20:30, 10:20] = img[30:40, 20:30] = 20  # cross-hair at (20, 30)
    img[:, 70:] = 40  # an edge at x = 70 ...
    img[:, 110:] = 180
    img[26:34, 130:170] = 20  # ... a bar (tape) ...
    img[30:, 200:] = 20  # ... and a corner of a dark shape at (200, 30)
    score = checker_score(img, 3)
    assert score[30, 20] > 0.9
    for x, y in ((70, 30), (150, 30), (200, 30)):
        assert score[y - 2 : y + 3, x - 2 : x + 3].max() < 0.5
    rings = ring_scores(img, np.array([[19.5, 29.5], [150.0, 30.0]]), np.array([3.0, 6.0]))
    assert rings[0].min() > 0.8 and rings[1].min() < 0.3


def test_quadrant_candidates_are_one_per_marker_in_full_resolution_px() -> None:
    scene = render_scene(14)
    small, scale = reduced_gray(scene.image_bgr, 820)
    cands = quadrant_candidates(small, scale, 0.01 * small.shape[1])
    pts = np.array([[c.u_px, c.v_px] for c in cands])
    nearest = np.linalg.norm(scene.markers_px[:, None] - pts[None], axis=2)
    assert nearest.min(axis=1).max() < 3  # every marker within 3 px (a reduced px is 2)
    assert (nearest < 20).sum() == 10  # no second candidate on a marker (rim, quadrant)


def test_lens_leave_one_out_residual_matches_a_refit_without_the_marker() -> None:
    rng = np.random.default_rng(5)
    lens = Lens.nominal(3280, 2464, k1=-0.1, k2=0.02)
    pts = lens.distort(_projected_layout(3)) + rng.normal(0, 0.3, (10, 2))
    pts[6] += (3.0, -2.0)
    fit = fit_lens_residuals(layout_mm(), pts, 3280, 2464)
    for i in range(10):
        keep = np.arange(10) != i
        other = fit_lens_residuals(layout_mm()[keep], pts[keep], 3280, 2464)
        refit = other.lens.distort(project(other.homography, layout_mm()[i : i + 1]))[0]
        assert fit.loo_residual_px[i] == pytest.approx(np.linalg.norm(refit - pts[i]), rel=0.05)
    assert (fit.loo_residual_px >= fit.residual_px).all()
