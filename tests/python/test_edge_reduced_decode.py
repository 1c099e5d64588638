"""Decoding at a reduced scale (libjpeg's DCT scaling) and the coordinates between the reduced
and the full image: pixel centres line up, the lens and the markers carry over, and the drop
point from a half-size decode of a 3280 x 2464 photo stays where the full decode puts it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from edge_fixtures import shared_model

from agv.sim.remote_scene import RemoteScene, render_remote_scene
from edge.config import EdgeConfig
from edge.errors import ImageDecodeError
from edge.serve.acquire import decode_photo, decode_reduced, reduction_for
from edge.serve.service import EdgeService, Outcome
from edge.vision.lens import Lens
from edge.vision.reduced import lens_at_scale, markers_at_scale, to_scale

CFG = EdgeConfig()
Answers = list[tuple[RemoteScene, Outcome, Outcome]]


def _blob_jpeg(w: int, h: int, centre: tuple[float, float], sigma_px: float = 9.0) -> bytes:
    """A JPEG of one dark Gaussian blob at a sub-pixel centre on a light floor."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    blob = np.exp(-((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) / (2 * sigma_px**2))
    grey = (220 - 180 * blob).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", cv2.merge([grey] * 3), [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    return buf.tobytes()


def _dark_centroid(image_bgr: np.ndarray) -> np.ndarray:
    """Centroid of the darkness (255 - grey) of an image."""
    weight = 255.0 - cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY).astype(np.float64)
    weight = np.clip(weight - 40.0, 0, None)  # the floor's level and JPEG noise out
    yy, xx = np.mgrid[0 : weight.shape[0], 0 : weight.shape[1]]
    return np.array([(weight * xx).sum(), (weight * yy).sum()]) / weight.sum()


@pytest.mark.parametrize("reduction", [2, 4, 8])
def test_reduced_decode_keeps_pixel_centres_aligned(reduction: int) -> None:
    centre = (203.3, 150.7)
    data = _blob_jpeg(401, 303, centre)  # odd sizes: libjpeg rounds the reduced size up
    photo = decode_reduced(data, CFG, reduction)
    assert photo.bgr.shape[:2] == (-(-303 // reduction), -(-401 // reduction))
    assert photo.scale == 1 / reduction and photo.full_size == (401, 303)
    found = _dark_centroid(photo.bgr)
    expected = to_scale(np.array([centre]), photo.scale)[0]
    assert np.hypot(*(found - expected)) < 0.05 * reduction  # not half a reduced pixel off


def test_png_is_area_reduced_like_a_jpeg() -> None:
    grey = np.full((61, 81), 200, np.uint8)
    grey[20:40, 30:50] = 40
    ok, png = cv2.imencode(".png", cv2.merge([grey] * 3))
    assert ok
    photo = decode_reduced(png.tobytes(), CFG, 2)
    assert photo.bgr.shape[:2] == (31, 41) and photo.full_size == (81, 61)
    assert photo.bgr[15, 20, 0] == 40 and photo.bgr[2, 2, 0] == 200
    with pytest.raises(ValueError, match="reduction must be one of"):
        decode_reduced(png.tobytes(), CFG, 3)
    with pytest.raises(ImageDecodeError):
        decode_reduced(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, CFG, 2)


def test_reduction_keeps_the_longer_side_above_the_minimum() -> None:
    assert reduction_for(3280, 2464, 1600) == 2
    assert reduction_for(2464, 3280, 1600) == 2  # a portrait camera: its longer side
    assert reduction_for(6560, 4928, 1600) == 4
    assert reduction_for(1640, 1232, 1600) == 1
    assert reduction_for(820, 616, 1600) == 1
    assert reduction_for(3280, 2464, 0) == 1  # 0: always full size
    data = _blob_jpeg(400, 300, (200.0, 150.0))
    assert decode_photo(data, CFG.replace(decode_min_side_px=200)).scale == 0.5
    assert decode_photo(data, CFG).scale == 1.0


def test_lens_and_markers_carry_over_between_scales() -> None:
    lens = Lens.nominal(1640, 1232, k1=-0.08, k2=0.01)
    pts = np.array([[10.0, 20.0], [800.3, 600.1], [1600.0, 1200.0]])
    full = lens_at_scale(lens, 2.0)
    assert np.allclose(full.camera_matrix, Lens.nominal(3280, 2464).camera_matrix)
    assert np.allclose(full.distort(to_scale(pts, 2.0)), to_scale(lens.distort(pts), 2.0))
    assert np.allclose(full.undistort(to_scale(pts, 2.0)), to_scale(lens.undistort(pts), 2.0))


@pytest.fixture(scope="module")
def photo_answers() -> Answers:
    """(scene, answer at the half-size decode, answer at the full decode) for rendered
    3280 x 2464 photos with round areas (their drop point is unique)."""
    out = []
    half = EdgeService(CFG.replace(warm_markers=False), shared_model())
    full = EdgeService(CFG.replace(warm_markers=False, decode_min_side_px=0), shared_model())
    for seed in (1200, 1201):
        scene = render_remote_scene(seed, destinations_with_area=[2, 3], area_kinds=["blob"])
        data = scene.jpeg
        out.append((scene, half.run(lambda: data), full.run(lambda: data)))  # noqa: B023
    return out


@pytest.mark.slow  # two 3280 x 2464 renders and four requests: about 3 s idle, 15 s loaded
def test_half_size_decode_reports_full_resolution_markers(
    photo_answers: Answers,
) -> None:
    for scene, half, full in photo_answers:
        assert half.image_scale == 0.5 and full.image_scale == 1.0
        assert half.result.image_size == full.result.image_size == (3280, 2464)
        err = np.linalg.norm(half.result.markers.markers_px - scene.markers_px, axis=1)
        assert err.max() < 0.3, err
        assert abs(half.result.markers.residual_px - full.result.markers.residual_px) < 0.2
        back = markers_at_scale(markers_at_scale(half.result.markers, 0.5), 2.0)
        assert np.allclose(back.markers_px, half.result.markers.markers_px)
        assert np.allclose(back.homography, half.result.markers.homography)


@pytest.mark.slow
def test_half_size_decode_keeps_the_drop_point(
    photo_answers: Answers,
) -> None:
    for scene, half, full in photo_answers:
        got = {c.destination: c.drop for c in half.result.candidates}
        ref = {c.destination: c.drop for c in full.result.candidates}
        assert set(got) == set(ref) == set(scene.areas)
        for k, area in scene.areas.items():
            tx, ty = area.drop_point_mm
            assert np.hypot(got[k].x_mm - tx, got[k].y_mm - ty) < 1.0
            assert np.hypot(got[k].x_mm - ref[k].x_mm, got[k].y_mm - ref[k].y_mm) < 0.6
            assert abs(got[k].radius_mm - area.radius_mm) < 1.0
