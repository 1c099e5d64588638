"""Which marker row the tape paths reach, read from the photo: a camera turned half a turn gives
the same destinations and drop points in the cell frame, a photo that does not show the tape is
refused (422 orientation_unknown) instead of guessed, and paths_side fixes the side for a camera
whose mounting is known."""

from __future__ import annotations

import dataclasses

import cv2
import jsonschema
import numpy as np
import pytest
from edge_fixtures import SyntheticScene, default_area, render_scene, shared_model
from harness.conditions import rotated_180
from shapely import affinity

from agv.sim.remote_scene import render_remote_scene
from edge import create_app
from edge.config import EdgeConfig, load_config
from edge.errors import OrientationUnknownError
from edge.vision.homography import project
from edge.vision.markers import MarkerResult, detect_markers
from edge.vision.orientation import count_tape
from edge.vision.pipeline import DeliveryResult, compute_delivery
from edge.web.openapi import openapi_document

CFG = EdgeConfig()
# a round-ish area in destination 1 and a turned one in destination 3: numbering mistakes show
AREAS = {1: default_area(1), 3: affinity.rotate(default_area(3), 40)}


@pytest.fixture(scope="module")
def scene() -> SyntheticScene:
    return render_scene(5, areas=AREAS)


@pytest.fixture(scope="module")
def bare() -> SyntheticScene:
    """The same scene with the tape left out."""
    return render_scene(5, areas=AREAS, tape=())


@pytest.fixture(scope="module")
def upright(scene: SyntheticScene) -> DeliveryResult:
    return compute_delivery(scene.image_bgr, shared_model(), CFG)


@pytest.fixture(scope="module")
def markers(scene: SyntheticScene) -> MarkerResult:
    return detect_markers(scene.image_bgr, shared_model(), CFG)


@pytest.fixture(scope="module")
def turned_markers(scene: SyntheticScene) -> MarkerResult:
    """The markers of the turned photo, in the photo's order (M0 at its top left)."""
    return detect_markers(turned(scene.image_bgr), shared_model(), CFG)


def turned(image: np.ndarray) -> np.ndarray:
    """The photo of a camera turned half a turn about its axis."""
    return np.ascontiguousarray(image[::-1, ::-1])


def decoded(jpeg: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    return image


def drops(result: DeliveryResult) -> dict[int, np.ndarray]:
    return {c.destination: np.array([c.drop.x_mm, c.drop.y_mm]) for c in result.candidates}


def assert_same_answer(a: DeliveryResult, b: DeliveryResult, tol_mm: float) -> None:
    assert a.chosen.destination == b.chosen.destination
    da, db = drops(a), drops(b)
    assert sorted(da) == sorted(db) == sorted(AREAS)
    for k in da:
        assert np.hypot(*(da[k] - db[k])) <= tol_mm, (k, da[k], db[k])


def test_the_paths_reach_the_top_row_of_an_upright_photo(scene, markers, turned_markers) -> None:
    count = count_tape(scene.image_bgr, markers, CFG)
    assert (count.top, count.bottom, count.side()) == (4, 0, "top")
    back = count_tape(turned(scene.image_bgr), turned_markers, CFG)
    assert (back.top, back.bottom, back.side()) == (0, 4, "bottom")


def test_a_photo_turned_half_a_turn_gives_the_same_answer(scene, upright) -> None:
    image = turned(scene.image_bgr)
    result = compute_delivery(image, shared_model(), CFG)
    assert_same_answer(upright, result, tol_mm=1.0)
    assert result.chosen.destination == 1
    # markers_px stay in the cell's numbering: M0 is where the turned photo shows M0
    h, w = image.shape[:2]
    expected = np.array([w - 1, h - 1]) - upright.markers.markers_px
    assert np.abs(result.markers.markers_px - expected).max() < 0.5
    # and the homography is the cell frame's: it projects each marker onto its pixel
    layout = np.array([[280.0 * (i % 5), 280.0 * (i // 5)] for i in range(10)])
    projected = result.markers.lens.distort(project(result.markers.homography, layout))
    assert np.abs(projected - result.markers.markers_px).max() < 1.0
    assert result.timings_ms["orientation_ms"] < 100


@pytest.mark.slow
def test_the_simulated_camera_on_the_other_side_gives_the_same_answer() -> None:
    base = render_remote_scene(4, width=1640, height=1232, destinations_with_area=[1, 3])
    other = rotated_180(base)
    a = compute_delivery(decoded(base.jpeg), shared_model(), CFG)
    b = compute_delivery(decoded(other.jpeg), shared_model(), CFG)
    assert_same_answer(a, b, tol_mm=1.0)
    assert np.abs(b.markers.markers_px - other.markers_px).max() < 1.0  # the truth's numbering
    for k, p in drops(b).items():
        assert np.hypot(*(p - base.areas[k].drop_point_mm)) < 1.0


def test_a_photo_without_tape_is_refused_not_guessed(bare) -> None:
    with pytest.raises(OrientationUnknownError) as info:
        compute_delivery(bare.image_bgr, shared_model(), CFG)
    message = str(info.value)
    assert "0 of 4 gaps outside the photo's top marker row and 0 of 4" in message
    assert "paths_side (EDGE_PATHS_SIDE)" in message
    assert (info.value.status, info.value.code) == (422, "orientation_unknown")


def test_tape_on_both_sides_is_refused() -> None:
    both = render_scene(5, areas=AREAS, tape=("near", "far"))
    with pytest.raises(OrientationUnknownError, match="4 of 4 gaps outside the photo's top"):
        compute_delivery(both.image_bgr, shared_model(), CFG)


def test_the_refusal_over_http_is_a_documented_422(bare) -> None:
    app = create_app({"TESTING": True, "model": shared_model()})
    r = app.test_client().post("/v1/delivery", data=bare.jpeg, content_type="image/jpeg")
    assert r.status_code == 422
    body = r.get_json()
    doc = openapi_document()
    jsonschema.validate(body, {"$ref": "#/components/schemas/Error", **doc})
    assert body["error"]["code"] == "orientation_unknown"
    assert "orientation_unknown" in doc["info"]["description"]


def test_a_fixed_side_serves_a_photo_without_tape(bare, upright) -> None:
    top = compute_delivery(bare.image_bgr, shared_model(), CFG.replace(paths_side="top"))
    assert_same_answer(upright, top, tol_mm=0.05)
    bottom = CFG.replace(paths_side="bottom")
    back = compute_delivery(turned(bare.image_bgr), shared_model(), bottom)
    assert_same_answer(upright, back, tol_mm=1.0)


def test_a_fixed_side_overrides_the_tape(scene, upright) -> None:
    # told the wrong side, the server believes it: every answer mirrored through the cell's centre
    wrong = compute_delivery(scene.image_bgr, shared_model(), CFG.replace(paths_side="bottom"))
    mirrored = {5 - k: np.array([1120.0, 280.0]) - p for k, p in drops(upright).items()}
    assert sorted(drops(wrong)) == sorted(mirrored) == [2, 4]
    for k, p in drops(wrong).items():
        assert np.hypot(*(p - mirrored[k])) < 1.0


def test_paths_side_comes_from_the_environment_and_is_checked() -> None:
    assert EdgeConfig().paths_side == "auto"
    assert load_config(environ={"EDGE_PATHS_SIDE": "bottom"}).paths_side == "bottom"
    with pytest.raises(ValueError, match="paths_side='left': must be one of auto, top, bottom"):
        load_config(environ={"EDGE_PATHS_SIDE": "left"})


def shadowed(image: np.ndarray) -> np.ndarray:
    """Half the photo under a 50 % shadow whose soft edge crosses the bands beside the rows."""
    w = image.shape[1]
    ramp = np.clip((np.arange(w) - 0.45 * w) / 40.0, 0.0, 1.0)
    gain = 0.5 + 0.5 * ramp
    return np.clip(image * gain[None, :, None], 0, 255).astype(np.uint8)


def gamma(image: np.ndarray, g: float, gain: float) -> np.ndarray:
    return np.clip(255.0 * gain * (image / 255.0) ** g, 0, 255).astype(np.uint8)


@pytest.mark.parametrize(
    "change",
    [
        lambda im: cv2.cvtColor(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR),
        lambda im: np.clip(im * np.array([1.8, 1.0, 0.5]), 0, 255).astype(np.uint8),  # cool cast
        lambda im: np.clip(im * np.array([0.5, 1.0, 1.8]), 0, 255).astype(np.uint8),  # warm cast
        shadowed,
        lambda im: gamma(im, 1.9, 0.75),  # underexposed
        lambda im: gamma(im, 0.6, 2.0),  # overexposed: the floor clips at 255
    ],
    ids=["greyscale", "cool", "warm", "shadow", "under", "over"],
)
def test_the_tape_is_read_under_casts_exposure_and_shadows(
    scene, markers, turned_markers, change
) -> None:
    image = change(scene.image_bgr)
    count = count_tape(image, markers, CFG)  # the markers of the clean photo: same geometry
    assert (count.top, count.bottom) == (4, 0)
    flipped = count_tape(turned(image), turned_markers, CFG)
    assert (flipped.top, flipped.bottom) == (0, 4)


def test_bands_outside_the_photo_count_as_no_tape(scene, markers) -> None:
    v_far = int(np.nanmax(markers.markers_px[5:, 1])) + 12  # just below the far row's markers
    cropped = np.ascontiguousarray(scene.image_bgr[:v_far])
    count = count_tape(cropped, markers, CFG)
    assert (count.top, count.bottom, count.side()) == (4, 0, "top")
    v_near = int(np.nanmin(markers.markers_px[:5, 1])) - 12  # the paths cut off too
    count = count_tape(np.ascontiguousarray(cropped[v_near:]), shifted(markers, v_near), CFG)
    assert (count.top, count.bottom, count.side()) == (0, 0, None)


def shifted(markers: MarkerResult, dv_px: int) -> MarkerResult:
    """The markers of the photo cropped by dv_px rows at the top."""
    move = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -dv_px], [0.0, 0.0, 1.0]])
    lens = type(markers.lens)(move @ markers.lens.camera_matrix, markers.lens.k1, markers.lens.k2)
    return dataclasses.replace(
        markers,
        markers_px=markers.markers_px - [0.0, dv_px],
        homography=move @ markers.homography,
        lens=lens,
    )
