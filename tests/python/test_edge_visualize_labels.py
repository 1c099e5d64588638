"""The drawing's labels sit clear of the shapes and of each other on a dark box that every label
colour reads on; a failed request's drawing shows the markers, the squares and the candidates'
outlines found before the failure, and its error."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from edge_fixtures import default_area, render_scene, shared_model
from test_edge_visualize import CFG, SCALE, _hit_rate, _result

from edge import create_app
from edge.vision.visualize import (
    CYAN,
    GREEN,
    KEEP_CLEAR_PX,
    LABEL_BACKGROUND,
    MESSAGE_BACKGROUND,
    ORANGE,
    OUTLINE,
    WHITE,
    Label,
    _draw_candidate,
    draw_found,
    draw_markers,
    outline_px,
    place_labels,
)
from edge.web.failed_drawing import found_before_failure


def _luminance(bgr: tuple[int, int, int]) -> float:
    """WCAG 2 relative luminance of an sRGB colour given as BGR."""
    lin = [(c / 255) / 12.92 if c <= 10 else ((c / 255 + 0.055) / 1.055) ** 2.4 for c in bgr]
    return 0.0722 * lin[0] + 0.7152 * lin[1] + 0.2126 * lin[2]


def _contrast(a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
    hi, lo = sorted((_luminance(a), _luminance(b)), reverse=True)
    return (hi + 0.05) / (lo + 0.05)


def _shapes_only() -> tuple[np.ndarray, np.ndarray, list[Label]]:
    """The scaled photo, the mask of the pixels the shapes cover, and the labels' anchors."""
    full, result = _result()
    small = cv2.resize(full, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_AREA)
    drawn = small.copy()
    labels = draw_markers(drawn, result.markers.markers_px, result.markers.recovered, SCALE)
    labels += [_draw_candidate(drawn, c, CFG, SCALE, c is result.chosen) for c in result.candidates]
    return small, np.any(drawn != small, axis=2), labels


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def test_labels_cover_no_shape_no_anchor_and_no_other_label() -> None:
    small, shapes, labels = _shapes_only()
    _, result = _result()
    img = small.copy()
    boxes = draw_found(img, result.markers, result.candidates, result.chosen, CFG, SCALE)
    assert len(boxes) == len(labels) == 10 + len(result.candidates)
    h, w = shapes.shape
    for i, box in enumerate(boxes):
        x0, y0, x1, y1 = box
        assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
        assert not shapes[y0:y1, x0:x1].any(), (labels[i].text, box)
        ax, ay = labels[i].anchor
        nearest = np.hypot(np.clip(ax, x0, x1) - ax, np.clip(ay, y0, y1) - ay)
        assert nearest >= KEEP_CLEAR_PX - 1, labels[i].text  # the marker itself stays visible
        assert not any(_overlap(box, other) for other in boxes[i + 1 :]), labels[i].text
        assert tuple(int(v) for v in img[y0 + 1, x0 + 1]) == LABEL_BACKGROUND  # opaque box


def test_crowded_labels_still_do_not_overlap_each_other() -> None:
    """Twelve labels on one spot of a blank image spread out around it."""
    img = np.zeros((300, 400, 3), np.uint8)
    labels = [Label(f"D{k} (420, 140) mm", (200.0, 150.0), GREEN) for k in range(12)]
    boxes = place_labels(img, labels, np.zeros(img.shape[:2], np.uint8))
    for i, box in enumerate(boxes):
        assert not any(_overlap(box, other) for other in boxes[i + 1 :])


@pytest.mark.parametrize("colour", [GREEN, ORANGE, CYAN])
def test_every_label_colour_reads_on_the_label_box(colour: tuple[int, int, int]) -> None:
    assert _contrast(colour, LABEL_BACKGROUND) >= 4.5
    assert _contrast(WHITE, MESSAGE_BACKGROUND) >= 4.5


def test_a_long_error_is_wrapped_on_its_own_box_not_cut() -> None:
    img = np.full((400, 600, 3), (0, 140, 255), np.uint8)  # an orange floor
    message = "low_confidence: " + "every destination whose area fits the object " * 3
    (box,) = draw_found(img, None, [], None, CFG, 1.0, message)
    assert box[3] > 40  # more than one line
    region = img[box[1] : box[3], box[0] : box[2]]
    assert (np.abs(region.astype(int) - MESSAGE_BACKGROUND).max(axis=2) < 8).mean() > 0.6


def test_a_failed_requests_drawing_shows_the_markers_and_candidate_outlines() -> None:
    """An area too small for the object (object_radius_mm 500): the drawing of the 422 has the
    candidates' outlines and the markers, not the photo and its error alone."""
    scene = render_scene(5, areas={1: default_area(1), 3: default_area(3)})
    app = create_app({"model": shared_model(), "object_radius_mm": 500.0})
    client = app.test_client()
    response = client.post("/v1/delivery", data=scene.jpeg, content_type="image/jpeg")
    assert response.get_json()["error"]["code"] == "area_too_small"
    rid = response.headers["X-Request-ID"]
    png = client.get(f"/v1/requests/{rid}/visualization")
    assert png.status_code == 200
    drawn = cv2.imdecode(np.frombuffer(png.get_data(), np.uint8), cv2.IMREAD_COLOR)
    record = app.extensions["edge"].log.get(rid)
    small = record.image_small_bgr()
    assert drawn is not None and small is not None
    assert drawn.shape == small.shape  # the photo alone, no top view: nothing was chosen
    svc = app.extensions["edge"]
    markers, candidates = found_before_failure(small, svc, record.summary["query"])
    assert markers is not None and [c.destination for c in candidates] == [1, 3]
    for cand in candidates:
        assert _hit_rate(drawn, outline_px(cand, svc.cfg, 1.0), OUTLINE) > 0.8
    truth = scene.markers_px * record.scale
    green = np.abs(drawn.astype(int) - GREEN).max(axis=2) < 40
    for u, v in truth:  # a green ring around every marker
        patch = green[int(v) - 10 : int(v) + 11, int(u) - 10 : int(u) + 11]
        assert patch.sum() > 20
    top_left = drawn[2:10, 2:200]
    assert (np.abs(top_left.astype(int) - MESSAGE_BACKGROUND).max(axis=2) < 40).mean() > 0.5
