"""Drop point: the middle of the near-optimal inscribed-circle centres."""

from __future__ import annotations

import numpy as np
import polylabel as python_polylabel
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.affinity import rotate, translate
from shapely.geometry import Point, Polygon, box

from edge.vision.droppoint import drop_point, inscribed_radius


def test_rectangle_gives_its_middle_not_shapelys_arbitrary_point() -> None:
    rect = box(0, 0, 10, 4)
    arbitrary = shapely.get_point(shapely.maximum_inscribed_circle(rect), 0)
    assert (round(arbitrary.x, 6), round(arbitrary.y, 6)) == (2.0, 2.0)
    d = drop_point(rect)
    assert (d.x_mm, d.y_mm) == pytest.approx((5.0, 2.0), abs=1e-6)
    assert d.radius_mm == pytest.approx(2.0, abs=1e-3)
    assert d.ridge_length_mm == pytest.approx(7.0, abs=1e-3)  # 10 - 2 * (2 - 0.5)


def test_square_has_a_unique_centre_and_short_ridge() -> None:
    d = drop_point(box(0, 0, 280, 280))
    assert (d.x_mm, d.y_mm) == pytest.approx((140, 140), abs=1e-6)
    assert d.radius_mm == pytest.approx(140, abs=1e-2)
    assert d.ridge_length_mm == pytest.approx(1.0, abs=0.05)


def test_tolerance_widens_the_ridge() -> None:
    rect = box(0, 0, 100, 40)
    assert drop_point(rect, tolerance_mm=5).ridge_length_mm == pytest.approx(70, abs=1e-3)


def test_hole_moves_the_point_off_a_centroid_outside_the_set() -> None:
    ring = box(0, 0, 100, 100).difference(Point(50, 50).buffer(30))
    d = drop_point(ring)
    clearance = ring.boundary.distance(Point(d.x_mm, d.y_mm))
    assert ring.contains(Point(d.x_mm, d.y_mm))
    assert clearance >= d.radius_mm - 0.5 - 1e-6


def test_empty_area_is_an_error_naming_the_area() -> None:
    with pytest.raises(ValueError, match="empty"):
        drop_point(Polygon())


# derandomized: the same 40 shapes every run. Angles are whole milliradians and distinct, so no two
# vertices share a ray: equal angles make a zero-width slit, whose clearance GEOS sees or not
# depending on the rotation (not a property of the drop point)
@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    st.lists(
        st.tuples(st.floats(20, 120), st.integers(0, 6283).map(lambda a: a / 1000.0)),
        min_size=5,
        max_size=9,
        unique_by=lambda p: p[1],
    ),
    st.floats(-500, 500),
    st.floats(0, 360),
)
def test_point_is_near_optimal_and_moves_with_the_shape(radial, shift, angle) -> None:
    radial.sort(key=lambda p: p[1])
    pts = [(r * np.cos(a), r * np.sin(a)) for r, a in radial]
    poly = Polygon(pts).buffer(0)
    if poly.is_empty or poly.area < 100 or poly.geom_type != "Polygon":
        return
    d = drop_point(poly)
    # the buffer's arcs are chords (16 per quarter): up to r (1 - cos(pi / 64)) short of exact
    chord_mm = d.radius_mm * 0.0013 + 1e-3
    assert poly.boundary.distance(Point(d.x_mm, d.y_mm)) >= d.radius_mm - 0.5 - chord_mm
    near = poly.buffer(-(d.radius_mm - 0.5), quad_segs=16)
    if near.geom_type != "Polygon" or not near.contains(near.centroid):
        return  # split or bent ridge: the nearest point may flip under rounding (see the bench)
    # invariance: rotating and translating the area moves the point the same way
    moved = translate(rotate(poly, angle, origin=(0, 0)), shift, -shift)
    d2 = drop_point(moved)
    expected = translate(rotate(Point(d.x_mm, d.y_mm), angle, origin=(0, 0)), shift, -shift)
    assert d2.radius_mm == pytest.approx(d.radius_mm, abs=0.01)
    assert Point(d2.x_mm, d2.y_mm).distance(expected) < 0.3


@pytest.mark.parametrize("seed", range(6))
def test_radius_agrees_with_python_polylabel(seed: int) -> None:
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 9))
    radii = rng.uniform(40, 120, 9)
    poly = Polygon(np.c_[radii * np.cos(angles), radii * np.sin(angles)]).buffer(0)
    ring = [list(map(float, p)) for p in poly.exterior.coords]
    centre = python_polylabel.polylabel([ring], precision=0.01)
    theirs = poly.boundary.distance(Point(centre))
    assert inscribed_radius(poly) == pytest.approx(theirs, abs=0.05)
