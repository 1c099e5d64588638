"""Markers under real light and real cameras: on a rendered scene under each condition class
(colour casts, neutral white balance, greyscale, under- and overexposure, shadows over the
markers, glare, a half-covered marker, the camera on the other side) all ten markers are
found within 1.5 px; a wrong cross-hair off the grid is rejected by the layout's residual gate
instead of bending the fit."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest
from edge_fixtures import shared_model
from harness import conditions as cond

from agv.sim.remote_scene import RemoteScene, render_remote_scene
from edge.config import EdgeConfig
from edge.vision.layout import layout_mm
from edge.vision.layout_gate import gate_fit
from edge.vision.markers import MarkerResult, detect_markers

CFG = EdgeConfig()
SEED = 2024
WIDTH_PX, HEIGHT_PX = 1640, 1232  # half the camera's width: markers about 17 px in radius
MAX_ERROR_PX = 1.5


@functools.lru_cache(maxsize=4)
def _scene(seed: int = SEED) -> RemoteScene:
    """The simulator's scene at half width, rendered once."""
    return render_remote_scene(seed, width=WIDTH_PX, height=HEIGHT_PX)


def _detect(image: np.ndarray) -> MarkerResult:
    return detect_markers(image, shared_model(), CFG)


def _errors_px(result: MarkerResult, truth_px: np.ndarray) -> np.ndarray:
    """Each true marker's distance to the nearest marker found (the photo's order may differ)."""
    found = result.markers_px[result.found]
    return np.linalg.norm(truth_px[:, None] - found[None], axis=2).min(axis=1)


def _under(name: str) -> tuple[MarkerResult, cond.ConditionScene]:
    """The markers found in the scene's JPEG under the named condition."""
    scene = cond.make_condition(name, SEED, _scene())
    image = cv2.imdecode(np.frombuffer(scene.jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    return _detect(image), scene


@pytest.mark.parametrize(
    "name",
    [
        "greyscale",
        "neutral_white_balance",
        "cast_warm",
        "cast_cool",
        "desaturated_50",
        "under_2ev",
        "under_gamma_1_9",
        "over_1_5ev",
        "exposure_ramp",
        "shadow_bands",
        "shadow_blobs",
        "glare",
        "occluded_marker",
        "rotated_180",
    ],
)
def test_all_ten_markers_are_found_under_the_condition(name: str) -> None:
    result, scene = _under(name)
    assert result.found.sum() == 10
    errors = _errors_px(result, scene.markers_px)
    assert errors.max() < MAX_ERROR_PX, f"{name}: errors {np.round(errors, 2)} px"


def test_the_colour_of_the_light_changes_nothing() -> None:
    """The same photo in colour, in grey and under a cast gives the same markers."""
    colour = _detect(_scene().image_bgr).markers_px
    grey = _detect(cv2.cvtColor(_scene().image_bgr, cv2.COLOR_BGR2GRAY)).markers_px
    cast = (_scene().image_bgr * np.array([0.5, 1.0, 1.8])).clip(0, 255).astype(np.uint8)
    assert np.abs(grey - colour).max() < 0.05
    assert np.abs(_detect(cast).markers_px - colour).max() < 0.3


def _planted_fake(image: np.ndarray, truth_px: np.ndarray, index: int, offset_px) -> np.ndarray:
    """The marker `index` painted over with the floor beside it, and a cross-hair drawn off the
    grid by offset_px, where the coarse layout match still takes it for that marker."""
    out = image.copy()
    r = 15.0 / 280.0 * float(np.linalg.norm(truth_px[1] - truth_px[0]))
    u, v = truth_px[index]
    beside = out[int(v - r) : int(v + r), int(u + 1.6 * r) : int(u + 2.2 * r)]
    floor = tuple(int(c) for c in beside.reshape(-1, 3).mean(axis=0))
    cv2.circle(out, (int(round(u)), int(round(v))), int(1.3 * r), floor, -1, cv2.LINE_AA)
    cu, cv_ = u + offset_px[0], v + offset_px[1]
    centre, axes = (int(round(cu * 16)), int(round(cv_ * 16))), (int(r * 16),) * 2
    for q, grey in enumerate((235, 15, 235, 15)):
        cv2.ellipse(out, centre, axes, 0, 90 * q, 90 * (q + 1), (grey,) * 3, -1, cv2.LINE_AA, 4)
    return out


@pytest.mark.parametrize("index", [2, 6])
def test_a_wrong_cross_hair_off_the_grid_is_rejected_not_fitted(index: int) -> None:
    scene = _scene()
    truth = scene.markers_px
    result = _detect(_planted_fake(scene.image_bgr, truth, index, (13.0, 9.0)))
    assert not result.found[index]  # the fake is refused...
    assert result.recovered[index]
    # ...and the fit is not bent toward it: the marker is placed where the layout says
    assert np.linalg.norm(result.markers_px[index] - truth[index]) < MAX_ERROR_PX
    others = np.arange(10) != index
    errors = np.linalg.norm(result.markers_px[others] - truth[others], axis=1)
    assert result.found[others].all() and errors.max() < MAX_ERROR_PX


def test_the_gate_drops_only_the_wrong_marker() -> None:
    truth = _scene().markers_px
    pts = truth.copy()
    pts[3] += (9.0, -6.0)  # 11 px off: within the coarse match, far outside the gate
    spacing = float(np.linalg.norm(truth[1] - truth[0]))
    fit = gate_fit(layout_mm(), pts, np.ones(10, bool), (WIDTH_PX, HEIGHT_PX), spacing)
    assert list(np.nonzero(~fit.kept)[0]) == [3]
    assert np.linalg.norm(fit.predicted_px(layout_mm())[3] - truth[3]) < 0.5
    assert fit.residual_px < 0.5


@pytest.mark.parametrize(
    ("index", "offset_px"), [(0, (-15.0, -15.0)), (4, (-19.0, 14.0)), (9, (-15.0, -15.0))]
)
def test_a_wrong_marker_at_the_end_of_a_row_does_not_drag_the_robust_fit(
    index: int, offset_px: tuple[float, float]
) -> None:
    """A false cross-hair (a paper's corner against a marker's quadrant) taken for a corner
    marker: the robust fit alone settles on the other three columns; the gate keeps the clean
    fit that keeps the most markers, so the wrong one is dropped and its place stays right."""
    truth = _scene().markers_px
    pts = truth.copy()
    pts[index] += offset_px
    spacing = float(np.linalg.norm(truth[1] - truth[0]))
    fit = gate_fit(layout_mm(), pts, np.ones(10, bool), (WIDTH_PX, HEIGHT_PX), spacing)
    assert not fit.kept[index] and fit.kept.sum() >= 8
    assert np.linalg.norm(fit.predicted_px(layout_mm())[index] - truth[index]) < 0.5


@pytest.mark.parametrize("seed", [1007, 1011, 1019])
def test_a_covered_marker_whose_ring_is_mostly_hidden_is_found(seed: int) -> None:
    """The finger hides most of the saddle's ring (its score is near 0, or its symmetric centre
    is pulled off centre by more than the gate): with nine clear markers the layout is sure,
    and the quadrants meeting where it says, with the U-Net seeing a marker there, find it."""
    scene = cond.make_condition("occluded_marker", seed, _scene(seed))
    image = cv2.imdecode(np.frombuffer(scene.jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    result = _detect(image)
    covered = int(scene.details["occluded_marker"])
    assert result.found.all(), f"covered marker {covered}; found {result.found.astype(int)}"
    errors = np.linalg.norm(result.markers_px - scene.markers_px, axis=1)
    assert errors.max() < MAX_ERROR_PX, f"errors {np.round(errors, 2)} px"
