"""Destination stage: top view, lighting correction, Otsu, the largest dark area clipped to the
square (holes kept), and the drop point in the cell frame against the rendered truth."""

from __future__ import annotations

import numpy as np
import pytest
from edge_fixtures import default_area, render_scene
from shapely.geometry import Point, Polygon, box

from edge.config import EdgeConfig
from edge.errors import AreaTooSmallError, NoDropAreaError, UnknownDestinationError
from edge.vision.droppoint import drop_point
from edge.vision.lens import Lens
from edge.vision.markers import MarkerResult
from edge.vision.pipeline import analyse_destination, choose, destinations_to_check
from edge.vision.rectify import corner_indices, topview, topview_for, topview_px_to_mm
from edge.vision.segment import flatten_lighting, segment_area

CFG = EdgeConfig()


def _true_markers(scene) -> MarkerResult:
    n = len(scene.markers_px)
    lens = Lens.nominal(scene.image_bgr.shape[1], scene.image_bgr.shape[0])
    return MarkerResult(
        scene.markers_px, np.ones(n, bool), np.zeros(n, bool), 0.2, np.eye(3), n, lens
    )


def _truth(poly: Polygon, k: int):
    return drop_point(poly.intersection(box(280 * (k - 1), 0, 280 * k, 280)))


def test_corner_indices_follow_the_cell_frame() -> None:
    assert corner_indices(1) == (0, 1, 6, 5)
    assert corner_indices(4) == (3, 4, 9, 8)


def test_topview_maps_marker_corners_to_the_square() -> None:
    scene = render_scene(0)
    view = topview_for(scene.markers_px, _true_markers(scene).lens, 2, CFG)
    s, m = CFG.topview_px_per_mm, CFG.topview_margin_mm
    corner_px = view.to_image(np.array([[m * s - 0.5, m * s - 0.5]]))
    assert np.allclose(corner_px[0], scene.markers_px[1], atol=1e-4)
    assert np.allclose(topview_px_to_mm(np.array([[m * s - 0.5] * 2]), 2, CFG), [[280, 0]])


def test_flatten_lighting_removes_a_gradient() -> None:
    yy, xx = np.mgrid[0:200, 0:200]
    gray = (100 + 0.5 * xx + 0.2 * yy).astype(np.float32)
    gray[60:120, 60:120] *= 0.2
    flat = flatten_lighting(gray)
    floor = np.ones_like(gray, bool)
    floor[55:125, 55:125] = False
    assert np.abs(flat[floor] - 1).max() < 0.05
    assert flat[80:100, 80:100].mean() == pytest.approx(0.2, abs=0.05)


@pytest.mark.parametrize("seed", range(3))
def test_drop_point_of_a_rendered_area_is_within_a_millimetre(seed: int) -> None:
    scene = render_scene(seed)
    res = analyse_destination(scene.image_bgr, _true_markers(scene), 2, CFG)
    assert res is not None
    truth = _truth(scene.areas[2], 2)
    assert np.hypot(res.drop.x_mm - truth.x_mm, res.drop.y_mm - truth.y_mm) < 1.0
    assert res.drop.radius_mm == pytest.approx(truth.radius_mm, abs=1.0)
    assert res.segmentation.area_mm2 == pytest.approx(scene.areas[2].area, rel=0.03)
    assert 0.5 < res.confidence <= 1.0


def test_empty_destinations_hold_no_area() -> None:
    scene = render_scene(0)
    for k in (1, 3, 4):
        assert analyse_destination(scene.image_bgr, _true_markers(scene), k, CFG) is None


def test_holes_are_kept_and_move_the_drop_point() -> None:
    ring = box(300, 20, 540, 260).difference(Point(420, 140).buffer(60))
    scene = render_scene(2, areas={2: ring})
    view = topview_for(scene.markers_px, _true_markers(scene).lens, 2, CFG)
    seg = segment_area(topview(scene.image_bgr, view), CFG)
    assert seg is not None
    assert len(seg.polygon_mm.interiors) == 1
    res = analyse_destination(scene.image_bgr, _true_markers(scene), 2, CFG)
    assert res is not None
    assert not Point(res.drop.x_mm, res.drop.y_mm).within(Point(420, 140).buffer(60))
    assert res.drop.radius_mm == pytest.approx(_truth(ring, 2).radius_mm, abs=1.0)


def test_area_reaching_past_the_square_is_clipped() -> None:
    wide = Polygon([(600, 40), (900, 40), (900, 240), (600, 240)])  # spills into destination 4
    scene = render_scene(4, areas={3: wide})
    res = analyse_destination(scene.image_bgr, _true_markers(scene), 3, CFG)
    assert res is not None
    assert res.drop.x_mm <= 840
    truth = _truth(wide, 3)
    assert np.hypot(res.drop.x_mm - truth.x_mm, res.drop.y_mm - truth.y_mm) < 1.5


def test_choice_rules() -> None:
    scene = render_scene(5, areas={1: default_area(1), 3: default_area(3)})
    found = [analyse_destination(scene.image_bgr, _true_markers(scene), k, CFG) for k in (1, 3)]
    cands = [c for c in found if c is not None]
    assert [c.destination for c in cands] == [1, 3]
    assert choose(cands, CFG).destination == 1
    assert choose(cands[1:], CFG).destination == 3
    with pytest.raises(NoDropAreaError, match=r"destinations checked \[2, 4\]"):
        choose([], CFG, checked=(2, 4))
    big_object = CFG.replace(object_radius_mm=500.0)
    small = analyse_destination(scene.image_bgr, _true_markers(scene), 1, big_object)
    assert small is not None and not small.fits_object
    with pytest.raises(AreaTooSmallError, match="below the object's radius 500.0 mm"):
        choose([small], big_object)
    assert destinations_to_check(CFG, None, [1, 3]) == [2, 4]
    assert destinations_to_check(CFG, 2, []) == [2]
    with pytest.raises(UnknownDestinationError, match="destination 0"):
        destinations_to_check(CFG, 0, [])
