"""The visualization shows what the server took for the paper: each candidate's segmented outline
drawn on the photo where the top-view polygon maps back through the view's homography and lens,
and on the chosen destination's top view beside it."""

from __future__ import annotations

import functools

import cv2
import numpy as np
from edge_fixtures import default_area, render_scene
from shapely.geometry import LineString, Polygon, box

from edge.config import EdgeConfig
from edge.vision.layout import layout_mm
from edge.vision.lens import Lens
from edge.vision.markers import MarkerResult
from edge.vision.pipeline import DeliveryResult, analyse_destination
from edge.vision.visualize import OUTLINE, outline_px, outline_rings_mm, render

CFG = EdgeConfig()
SCALE = 0.6


def _homography(scene) -> np.ndarray:
    """Cell mm -> image px of a fixture scene (its camera has no lens distortion)."""
    h, _ = cv2.findHomography(layout_mm(), scene.markers_px)
    return np.asarray(h)


@functools.lru_cache(maxsize=1)
def _result() -> tuple[np.ndarray, DeliveryResult]:
    """A scene with areas in destinations 1 and 3, analysed with its true markers."""
    scene = render_scene(5, areas={1: default_area(1), 3: default_area(3)})
    n = len(scene.markers_px)
    h, w = scene.image_bgr.shape[:2]
    markers = MarkerResult(
        scene.markers_px,
        np.ones(n, bool),
        np.zeros(n, bool),
        0.2,
        _homography(scene),
        n,
        Lens.nominal(w, h),
    )
    found = [analyse_destination(scene.image_bgr, markers, k, CFG) for k in range(1, 5)]
    cands = [c for c in found if c is not None]
    assert [c.destination for c in cands] == [1, 3]
    return scene.image_bgr, DeliveryResult(cands[0], cands, markers, (w, h))


def _hit_rate(img: np.ndarray, rings: list[np.ndarray], colour: tuple[int, int, int]) -> float:
    """Fraction of points along the rings (every ~2 px) with a pixel of the colour within 1 px."""
    near = (np.abs(img.astype(int) - np.array(colour)).max(axis=2) < 40).astype(np.uint8)
    near = cv2.dilate(near, np.ones((3, 3), np.uint8))
    hits, total = 0, 0
    for ring in rings:
        for a, b in zip(ring[:-1], ring[1:], strict=True):
            steps = max(1, int(np.hypot(*(b - a)) / 2))
            for t in np.arange(steps) / steps:
                u, v = np.round(a + t * (b - a)).astype(int)
                if 0 <= v < img.shape[0] and 0 <= u < img.shape[1]:
                    hits += int(near[v, u])
                    total += 1
    assert total > 100
    return hits / total


def test_each_candidates_outline_is_drawn_on_the_photo() -> None:
    full, result = _result()
    small = cv2.resize(full, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_AREA)
    drawn = render(small, SCALE, result, CFG, full)
    photo = drawn[:, : small.shape[1]]
    before = _hit_rate(
        small, [r for c in result.candidates for r in outline_px(c, CFG, SCALE)], OUTLINE
    )
    assert before < 0.05  # the photo itself has no such colour
    for cand in result.candidates:
        rings = outline_px(cand, CFG, SCALE)
        assert _hit_rate(photo, rings, OUTLINE) > 0.85  # the circle covers it where it touches
        shifted = [r + 12.0 for r in rings]  # 7 mm off: a wrongly mapped outline fails
        assert _hit_rate(photo, shifted, OUTLINE) < 0.2


def test_the_chosen_outline_is_drawn_on_its_top_view() -> None:
    full, result = _result()
    small = cv2.resize(full, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_AREA)
    drawn = render(small, SCALE, result, CFG, full)
    panel = drawn[:, small.shape[1] :]
    side = CFG.marker_spacing_mm + 2 * CFG.topview_margin_mm
    px_per_mm = panel.shape[0] / side
    rings = [
        (r + CFG.topview_margin_mm) * px_per_mm
        for r in outline_rings_mm(result.chosen.segmentation.polygon_mm)
    ]
    assert _hit_rate(panel, rings, OUTLINE) > 0.9


def test_outline_rings_are_dense_enough_to_follow_the_lens() -> None:
    full, result = _result()
    for ring in outline_rings_mm(result.chosen.segmentation.polygon_mm):
        assert np.hypot(*np.diff(ring, axis=0).T).max() <= 4.0 + 1e-9


def test_outline_rings_skip_what_a_clip_leaves_beside_the_polygons() -> None:
    touching = box(0, 0, 100, 50).union(LineString([(100, 0), (150, 0)]))  # polygon + a line
    rings = outline_rings_mm(touching)
    assert len(rings) == 1 and np.allclose(rings[0].min(axis=0), (0, 0))
    assert outline_rings_mm(Polygon()) == []
