"""Destination stage: top view, the boundary-contrast level and the light estimates behind the
segmentation, the largest dark area clipped to the square (holes kept), and the drop point in the
cell frame against the rendered truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from edge_fixtures import default_area, render_scene
from shapely.geometry import Point, Polygon, box

from edge.config import EdgeConfig
from edge.errors import AreaTooSmallError, NoDropAreaError, UnknownDestinationError
from edge.vision.boundary_contrast import boundary_contrast
from edge.vision.droppoint import drop_point
from edge.vision.layout import layout_mm
from edge.vision.lens import Lens
from edge.vision.markers import MarkerResult
from edge.vision.pipeline import analyse_destination, choose, destinations_to_check
from edge.vision.rectify import corner_indices, topview, topview_for, topview_px_to_mm
from edge.vision.regions import FLOOR, PAPER, flood_labels
from edge.vision.segment import segment_area
from edge.vision.shading import masked_smooth

CFG = EdgeConfig()


def _homography(scene) -> np.ndarray:
    """Cell mm -> image px of a fixture scene (its camera has no lens distortion)."""
    h, _ = cv2.findHomography(layout_mm(), scene.markers_px)
    return np.asarray(h)


def _true_markers(scene) -> MarkerResult:
    n = len(scene.markers_px)
    lens = Lens.nominal(scene.image_bgr.shape[1], scene.image_bgr.shape[0])
    return MarkerResult(
        scene.markers_px, np.ones(n, bool), np.zeros(n, bool), 0.2, _homography(scene), n, lens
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


def test_boundary_contrast_peaks_inside_a_sharp_edge_and_not_on_a_soft_one() -> None:
    x = np.arange(64, dtype=np.float64)
    sharp = np.tile(np.where(x < 32, np.log(30.0), np.log(160.0)), (16, 1))
    soft = np.tile(np.log(80.0 + 80.0 * np.clip((x - 20) / 24, 0, 1)), (16, 1))  # a penumbra
    valid = np.ones_like(sharp, bool)
    levels = np.linspace(np.log(20.0), np.log(170.0), 96)
    c_sharp, n_sharp = boundary_contrast(sharp, valid, levels)
    c_soft, _ = boundary_contrast(soft, valid, levels)
    best = levels[int(np.argmax(c_sharp))]
    assert best == pytest.approx((np.log(30.0) + np.log(160.0)) / 2, abs=0.03)
    assert c_sharp.max() == pytest.approx((np.log(160.0) - np.log(30.0)) / 2, abs=0.03)
    assert n_sharp.max() == 16  # one pair per row is cut
    assert c_soft.max() < 0.02
    with pytest.raises(ValueError, match="levels must rise"):
        boundary_contrast(sharp, valid, levels[::-1])


def test_masked_smooth_fills_a_large_hole_with_the_light_around_it() -> None:
    yy, xx = np.mgrid[0:160, 0:160].astype(np.float32)
    light = 100 + 0.4 * xx + 0.2 * yy
    known = np.ones_like(light, bool)
    known[30:130, 40:140] = False  # a big dark area, 100 px across
    image = np.where(known, light, 25.0)
    floor, paper = masked_smooth(image, [known, ~known], (3.0, 12.0, 48.0))
    assert floor is not None and paper is not None
    assert np.abs(floor[known] - light[known]).max() < 1.0
    inside = ~known
    assert np.abs(floor[inside] - light[inside]).max() < 0.12 * light[inside].min()
    assert np.abs(paper - 25.0).max() < 1e-3  # the other mask: its own level, everywhere
    assert masked_smooth(light, [np.zeros_like(known)], (3.0,)) == [None]
    with pytest.raises(ValueError, match="needs scales and 1-2 masks"):
        masked_smooth(light, [known], ())


def test_flood_joins_lit_paper_to_paper_and_shadowed_floor_to_floor() -> None:
    rows = np.arange(80, dtype=np.float64)[:, None]
    gain = 0.52 + 0.48 * np.clip((rows - 30) / 10, 0, 1)  # shadowed above, a soft edge, lit
    reflectance = np.where(np.arange(120) < 60, 55.0 / 0.52 / 2, 160.0)[None, :]  # paper | floor
    grey = np.log(np.repeat(gain, 120, 1) * reflectance)
    labels = flood_labels(grey, grey < np.log(35.0), grey > np.log(140.0))  # seeds: cores only
    assert (labels[5:75, 5:55] == PAPER).all()  # the shadowed and the lit paper
    assert (labels[5:75, 65:115] == FLOOR).all()  # the lit and the shadowed floor
    with pytest.raises(ValueError, match="differ from"):
        flood_labels(grey, grey[:10] < 0, grey > 0)


def _square_paper_view(x0_mm: float, y0_mm: float, side_mm: float) -> np.ndarray:
    """A top view of a square paper (30) on floor (160), each pixel the covered share."""
    n = round((CFG.marker_spacing_mm + 2 * CFG.topview_margin_mm) * CFG.topview_px_per_mm)
    edges = np.arange(n + 1) / CFG.topview_px_per_mm - CFG.topview_margin_mm  # pixel borders

    def cover(lo: float, hi: float) -> np.ndarray:
        return np.clip(np.minimum(edges[1:], hi) - np.maximum(edges[:-1], lo), 0, None) * 2.0

    share = np.outer(cover(y0_mm, y0_mm + side_mm), cover(x0_mm, x0_mm + side_mm))
    return (160.0 - 130.0 * share).astype(np.float32)


@pytest.mark.parametrize("shift_mm", [0.0, 0.1, 0.23])
def test_the_outline_lies_on_the_paper_edge_to_a_tenth_of_a_pixel(shift_mm: float) -> None:
    x0, y0 = 90.0 + shift_mm, 70.3 - shift_mm
    seg = segment_area(_square_paper_view(x0, y0, 100.0), CFG)
    assert seg is not None
    assert np.allclose(seg.polygon_mm.bounds, (x0, y0, x0 + 100.0, y0 + 100.0), atol=0.05)
    # the corners come out cut by a fraction of a pixel: a partly covered pixel's grey is not
    # the paper's, so the crossing next to a corner falls short
    assert seg.area_mm2 == pytest.approx(100.0 * 100.0, rel=3e-3)


def test_an_empty_uniform_or_non_square_view() -> None:
    assert segment_area(np.full((640, 640), 150.0, np.float32), CFG) is None
    with pytest.raises(ValueError, match="square grey image"):
        segment_area(np.zeros((640, 600), np.float32), CFG)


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
