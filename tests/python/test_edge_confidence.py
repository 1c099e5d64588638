"""The calibrated confidence: calibrated on held-out scenes, the same at any resolution, and
below min_confidence a 422 low_confidence that names the threshold and the reasons."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from edge_fixtures import render_scene, shared_model
from flask.testing import FlaskClient
from harness.stage_faults import Bend, bent
from shapely.geometry import Point, Polygon

import edge.vision.pipeline as pipeline
from edge import create_app
from edge.config import EdgeConfig
from edge.errors import LowConfidenceError
from edge.vision.confidence import (
    MODEL_PATH,
    ConfidenceModel,
    confidence,
    load_confidence_model,
)
from edge.vision.confidence_features import ConfidenceFeatures, outline_support
from edge.vision.droppoint import drop_point
from edge.vision.pipeline import compute_delivery

CALIBRATION_PATH = MODEL_PATH.with_name("confidence_calibration.json")
THRESHOLD = EdgeConfig().min_confidence
TYPICAL = ConfidenceFeatures(
    fit_residual_mm=0.0,
    drop_shift_mm=0.0,
    recovered_corners=0,
    contrast=0.8,
    outline_support=1.0,
    contact_support=1.0,
    clearance_margin_mm=30.0,
    ridge_length_mm=3.0,
)


def test_held_out_answers_are_calibrated_within_0_15_per_bin() -> None:
    """The shipped model on the held-out answers that tools/calibrate_confidence.py kept: in
    every bin of at least 10 answers the mean confidence is the observed within-4-mm rate
    within 0.15, and the model tells apart: the wrong answers score lower than the right."""
    data = json.loads(CALIBRATION_PATH.read_text())
    rows = data["held_out"]
    model = load_confidence_model()
    pred = np.array([model.predict(ConfidenceFeatures(**r["features"])) for r in rows])
    within = np.array([r["within"] for r in rows], float)
    assert len(rows) >= 60 and 0 < within.sum() < len(rows)
    checked = 0
    for entry in data["reliability_held_out"]:  # the bins of the tool's table
        lo, hi = entry["bin"]
        inside = (pred >= lo) & ((pred < hi) if hi < 1.0 else (pred <= hi))
        if inside.sum() >= 10:
            checked += 1
            gap = abs(pred[inside].mean() - within[inside].mean())
            assert gap <= 0.15, (lo, hi, int(inside.sum()), pred[inside].mean(), gap)
    assert checked >= 1
    assert pred[within == 0].mean() < pred[within == 1].mean() - 0.3


def test_the_model_is_the_fitted_one_and_reads_its_terms() -> None:
    data = json.loads(MODEL_PATH.read_text())
    assert data["fitted_by"] == "tools/calibrate_confidence.py"
    model = ConfidenceModel.from_json(data)
    assert {t.feature for t in model.terms} == set(ConfidenceFeatures.__dataclass_fields__)
    assert confidence(TYPICAL) > 0.9
    bad = dict(data, terms=[*data["terms"], {"feature": "hue", "weight": 1.0, "typical": 0}])
    with pytest.raises(ValueError, match="unknown feature 'hue'"):
        ConfidenceModel.from_json(bad)


@pytest.mark.parametrize(
    ("change", "named", "lower_by"),
    [
        ({"fit_residual_mm": 2.0, "drop_shift_mm": 3.0}, "drop_shift_mm", 0.1),
        ({"outline_support": 0.5}, "outline_support", 0.2),
        ({"contact_support": 0.1, "outline_support": 0.7}, "contact_support", 0.3),
        ({"ridge_length_mm": 200.0, "contrast": 0.65}, "ridge_length_mm", 0.02),
        ({"recovered_corners": 3}, "recovered_corners", 0.0),
    ],
)
def test_a_bad_feature_lowers_the_confidence_and_is_named_first(
    change: dict[str, float], named: str, lower_by: float
) -> None:
    model = load_confidence_model()
    worse = ConfidenceFeatures(**{**TYPICAL.as_dict(), **change})  # type: ignore[arg-type]
    assert model.predict(worse) < model.predict(TYPICAL) - lower_by
    assert model.reasons(worse)[0].feature == named
    assert model.reasons(worse)[0].effect < 0


def test_outline_support_tells_a_paper_edge_from_a_soft_shadow_edge() -> None:
    """A top view (2 px/mm) with dark paper on lit floor: its outline is supported all round;
    an outline that runs straight through the floor half of the way is not."""
    cfg = EdgeConfig()
    n = round((cfg.marker_spacing_mm + 2 * cfg.topview_margin_mm) * cfg.topview_px_per_mm)
    yy, xx = (np.mgrid[0:n, 0:n] + 0.5) / cfg.topview_px_per_mm - cfg.topview_margin_mm
    paper = Point(140.0, 140.0).buffer(60.0)
    inside = np.hypot(xx - 140.0, yy - 140.0) < 60.0
    gray = np.where(inside, 30.0, 160.0).astype(np.float32)
    assert outline_support(gray, paper, 0.8, cfg) == pytest.approx(1.0, abs=0.02)
    swollen = paper.union(Polygon([(140, 80), (240, 80), (240, 200), (140, 200)]))
    assert outline_support(gray, swollen, 0.8, cfg) < 0.75


@pytest.mark.slow
def test_the_same_scene_at_820_and_3280_px_has_the_same_confidence() -> None:
    """Before: 0.70 at 3280 px and 0.98 at 640 px for the same answer (a residual in px)."""
    cfg = EdgeConfig()
    got = {}
    for width in (820, 3280):
        scene = render_scene(5, size=(width, round(width * 2464 / 3280)))
        got[width] = compute_delivery(scene.image_bgr, shared_model(), cfg).chosen
    assert got[820].destination == got[3280].destination == 2
    assert abs(got[820].confidence - got[3280].confidence) <= 0.1
    assert got[820].confidence >= cfg.min_confidence


def moved_marker_scene(offset_mm: tuple[float, float]) -> Any:
    """The synthetic scene with corner marker M7 of destination 2 drawn offset_mm away from
    where it is (a wrong marker: the layout fit sees it there)."""
    import cv2
    from edge_fixtures import _draw_marker

    scene = render_scene(5, missing=(7,))
    image = scene.image_bgr.copy()
    m0, m1 = scene.markers_px[0], scene.markers_px[1]
    px_per_mm = float(np.linalg.norm(m1 - m0)) / 280.0
    wrong = scene.markers_px[7] + np.array(offset_mm) * px_per_mm
    _draw_marker(image, wrong, 15.0 * px_per_mm)
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 92])
    assert ok
    return scene, buf.tobytes()


def client_for(**cfg: Any) -> FlaskClient:
    return create_app({"TESTING": True, "model": shared_model(), **cfg}).test_client()


def post(client: FlaskClient, jpeg: bytes, query: str = "") -> Any:
    return client.post(f"/v1/delivery{query}", data=jpeg, content_type="image/jpeg")


def test_a_wrong_marker_is_never_a_silent_wrong_answer() -> None:
    """A marker drawn 25 mm from its place: the server either refuses (422 low_confidence,
    naming the fit as the reason) or its answer is within 4 mm of the truth."""
    scene, jpeg = moved_marker_scene((25.0, 0.0))
    response = post(client_for(), jpeg, "?destination=2")
    body = response.get_json()
    truth = scene.areas[2]
    if response.status_code == 200:
        true = drop_point(truth)
        error_mm = math.hypot(
            body["drop_point_mm"]["x"] - true.x_mm, body["drop_point_mm"]["y"] - true.y_mm
        )
        assert error_mm <= 4.0 and body["confidence"] >= THRESHOLD
        return
    assert response.status_code == 422, body
    error = body["error"]
    assert error["code"] == "low_confidence"
    assert error["threshold"] == THRESHOLD and error["confidence"] < THRESHOLD
    assert error["destination"] == 2
    assert error["reasons"][0]["feature"] in ("drop_shift_mm", "fit_residual_mm")
    assert error["reasons"][0]["effect"] < 0
    assert f"below min_confidence {THRESHOLD:.2f}" in error["message"]


def test_a_wrong_marker_that_bends_the_fit_is_refused_with_the_reason(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A wrong marker that got past the residual gate (planted after the marker stage: corner M2
    of destination 2 moved 25 mm and the layout refitted to it): the answer would be more than
    4 mm off, and the server says 422 low_confidence, naming the fit."""
    scene = render_scene(5)
    orient = pipeline.orient_markers
    how = Bend(destination=2, corner=1, away_mm=25.0, angle_rad=0.0)
    monkeypatch.setattr(
        pipeline,
        "orient_markers",
        lambda gray, found, cfg: bent(orient(gray, found, cfg), gray.shape[:2], how, cfg),
    )
    answered = post(client_for(min_confidence=0.0), scene.jpeg, "?destination=2").get_json()
    true = drop_point(scene.areas[2])
    off_mm = math.hypot(
        answered["drop_point_mm"]["x"] - true.x_mm, answered["drop_point_mm"]["y"] - true.y_mm
    )
    assert off_mm > 4.0  # the planted fault makes a bad answer
    response = post(client_for(), scene.jpeg, "?destination=2")
    assert response.status_code == 422
    error = response.get_json()["error"]
    assert error["code"] == "low_confidence" and error["threshold"] == THRESHOLD
    assert error["confidence"] == answered["confidence"] < THRESHOLD
    assert error["reasons"][0]["feature"] in ("drop_shift_mm", "fit_residual_mm")


def test_low_confidence_body_names_threshold_reasons_and_candidates() -> None:
    """A threshold above what any answer reaches: 422 low_confidence with its numbers."""
    jpeg = render_scene(5).jpeg
    response = post(client_for(min_confidence=0.99999), jpeg)
    assert response.status_code == 422
    error = response.get_json()["error"]
    assert error["code"] == "low_confidence" and error["threshold"] == 0.99999
    assert error["candidates"] == [{"destination": 2, "confidence": error["confidence"]}]
    assert THRESHOLD < error["confidence"] < 0.99999
    assert {"feature", "value", "typical", "effect"} <= set(error["reasons"][0])
    assert (
        "of destination 2 (the best of 1 that fit the object) is below min_confidence"
        in (error["message"])
    )


def test_a_200_carries_each_candidates_confidence_and_the_chosen_is_confident() -> None:
    areas = {
        1: Polygon([(60, 60), (220, 60), (220, 220), (60, 220)]),
        3: Polygon([(620, 60), (780, 60), (780, 220), (620, 220)]),
    }
    jpeg = render_scene(6, areas=areas).jpeg
    body = post(client_for(), jpeg).get_json()
    assert [c["destination"] for c in body["candidates"]] == [1, 3]
    assert all(THRESHOLD <= c["confidence"] <= 1.0 for c in body["candidates"])
    assert body["destination"] == 1 and body["confidence"] == body["candidates"][0]["confidence"]


def test_choose_skips_a_destination_below_the_threshold_for_a_confident_one() -> None:
    from edge.vision.pipeline import choose

    class Cand:
        def __init__(self, k: int, conf: float) -> None:
            self.destination, self.confidence, self.fits_object = k, conf, True
            self.features = TYPICAL

    cfg = EdgeConfig()
    picked = choose([Cand(1, 0.3), Cand(2, 0.8)], cfg, [1, 2])  # type: ignore[list-item]
    assert picked.destination == 2
    with pytest.raises(LowConfidenceError) as error:
        choose([Cand(1, 0.3), Cand(2, 0.45)], cfg, [1, 2])  # type: ignore[list-item]
    assert error.value.details["destination"] == 2 and error.value.details["confidence"] == 0.45
    assert error.value.details["threshold"] == THRESHOLD == 0.7
