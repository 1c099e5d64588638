"""Rendered images agree with the simulator's truth to a small fraction of a pixel.

Measured straight on the images (cv2.cornerSubPix for the marker saddles, dark-weighted centroids
and covered areas for discs and drop areas), independent of the edge server's code.
"""

import math

import cv2
import numpy as np
import pytest
from shapely.geometry import Point

from agv.map import default_map_path, load_map
from agv.sim.cameras import FisheyeCamera
from agv.sim.config import OnboardEffects
from agv.sim.drop_areas import lay_drop_area
from agv.sim.floor import AREA_BGR, FloorTexture, cell_floor, draw_polygon, map_bounds_mm
from agv.sim.kinematics import Pose
from agv.sim.lighting import Lighting
from agv.sim.onboard_render import OnboardRenderer, lit_floor
from agv.sim.remote_render import RemoteRenderer
from agv.sim.remote_scene import REMOTE_REGION_MM, remote_camera, render_remote_scene

PLAIN = Lighting(vignette=0.0, noise_sigma=0.0)
GREY = 200
TOL_PX = 0.15


def saddle_offsets_px(image_bgr, truth_px, half_win=7):
    """Return cornerSubPix saddle centres minus the truth (N x 2), started from the truth."""
    grey = cv2.cvtColor(np.ascontiguousarray(image_bgr[..., :3]), cv2.COLOR_BGR2GRAY)
    pts = np.asarray(truth_px, np.float32).reshape(-1, 1, 2).copy()
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    cv2.cornerSubPix(grey, pts, (half_win, half_win), (-1, -1), crit)
    return pts.reshape(-1, 2) - np.asarray(truth_px)


def dark_centroid_px(channel, near_px, half=20):
    """Return the darkness-weighted centroid of a window of one channel around near_px."""
    u, v = (int(round(c)) for c in near_px)
    win = GREY - channel[v - half : v + half + 1, u - half : u + half + 1].astype(np.float64)
    vv, uu = np.mgrid[-half : half + 1, -half : half + 1]
    return np.array([u + (win * uu).sum() / win.sum(), v + (win * vv).sum() / win.sum()])


def grey_texture(bounds_mm, px_per_mm, channels=3):
    x0, y0, x1, y1 = bounds_mm
    w, h = int((x1 - x0) * px_per_mm) + 1, int((y1 - y0) * px_per_mm) + 1
    return FloorTexture(np.full((h, w, channels), GREY, np.uint8), x0, y0, px_per_mm)


@pytest.mark.parametrize(
    ("seed", "width"), [(0, 1640), (1, 1640), (2, 1640), (3, 3280)], ids=["s0", "s1", "s2", "full"]
)
def test_remote_marker_saddles_sit_on_the_true_marker_pixels(seed, width):
    scene = render_remote_scene(
        seed,
        lighting=PLAIN,
        destinations_with_area=(),
        width=width,
        height=width * 2464 // 3280,
    )
    d = saddle_offsets_px(scene.image_bgr, scene.markers_px)
    assert np.abs(d[:, 0]).max() < TOL_PX, d
    assert np.abs(d[:, 1]).max() < TOL_PX, d
    assert np.abs(d.mean(axis=0)).max() < 0.05, d.mean(axis=0)


@pytest.mark.parametrize("px_per_mm", [2.0, 2.5])
def test_texture_marker_saddles_sit_on_the_marker_centres(px_per_mm):
    cmap = load_map(default_map_path())
    tex = cell_floor(cmap, REMOTE_REGION_MM, px_per_mm, seed=3)
    d = saddle_offsets_px(tex.image_bgr, tex.to_px(cmap.markers_mm()))
    assert np.abs(d).max() < 0.05, d


def test_disc_centroid_and_area_match_the_truth_in_texture_and_remote_image():
    centres = np.array([[100.3, -200.7], [560.0, 110.0], [900.45, 300.2], [1100.1, 600.8]])
    radius_mm = 4.0
    tex = grey_texture(REMOTE_REGION_MM, 2.5)
    for c in centres:
        draw_polygon(tex, Point(c).buffer(radius_mm, quad_segs=64), (0, 0, 0))
    want_tex = tex.to_px(centres)
    disc_px = math.pi * (radius_mm * tex.px_per_mm) ** 2
    for want in want_tex:
        got = dark_centroid_px(tex.image_bgr[..., 0], want)
        assert np.abs(got - want).max() < 0.03, (got, want)
        u, v = np.round(want).astype(int)
        dark = (GREY - tex.image_bgr[v - 20 : v + 21, u - 20 : u + 21, 0].astype(float)) / GREY
        assert dark.sum() == pytest.approx(disc_px, rel=0.01)
    camera = remote_camera(np.random.default_rng(5), width=1640, height=1232)
    image = RemoteRenderer(camera, tex, PLAIN).render()
    for want in camera.project(centres):
        got = dark_centroid_px(image[..., 0], want, half=12)
        assert np.abs(got - want).max() < 0.05, (got, want)


@pytest.mark.parametrize("kind", ["blob", "concave", "rotated_square", "holed"])
def test_drop_area_covers_its_true_area_and_centroid(kind):
    truth = lay_drop_area(2, np.random.default_rng(11), kind=kind)
    poly = truth.polygon_mm
    x0, y0, x1, y1 = poly.bounds
    tex = grey_texture((x0 - 10, y0 - 10, x1 + 10, y1 + 10), 2.5)
    draw_polygon(tex, poly, AREA_BGR)
    level = (GREY - tex.image_bgr[..., 1].astype(np.float64)) / (GREY - AREA_BGR[1])
    area_px = poly.area * tex.px_per_mm**2
    assert level.sum() == pytest.approx(area_px, rel=2e-3)
    vv, uu = np.mgrid[0 : level.shape[0], 0 : level.shape[1]]
    got = np.array([(level * uu).sum(), (level * vv).sum()]) / level.sum()
    want = tex.to_px(np.array(poly.centroid.coords))[0]
    assert np.abs(got - want).max() < 0.05, (got, want)


def test_onboard_frame_marker_saddle_sits_on_the_projected_pixel():
    cmap = load_map(default_map_path())
    base = cell_floor(cmap, map_bounds_mm(cmap), 2.0, seed=1)
    tex = lit_floor(base, Lighting(), unevenness=0.0)
    cam = FisheyeCamera()
    effects = OnboardEffects(vignette=0.0, glare=0.0, noise_sigma=0.0, motion_blur=False)
    renderer = OnboardRenderer(cam, tex, effects, (), seed=0)
    ahead = np.array([[190.0, 0.0], [230.0, 25.0]])
    for marker in cmap.markers_mm()[[0, 4, 9]]:
        for x, y in ahead:
            # Robot frame (x ahead, y left) -> cell frame, heading 0: cell = (px + x, py - y).
            pose = Pose(float(marker[0] - x), float(marker[1] + y), 0.0)
            image = renderer.render(pose)
            want = cam.project(np.array([[x, y]]))
            d = saddle_offsets_px(image, want, half_win=4)
            assert np.abs(d).max() < TOL_PX, (marker, x, y, d)
