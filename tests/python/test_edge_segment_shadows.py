"""Drop areas segmented under shadows and uneven light, on rendered remote-camera photos: shadow
bands across an area, blobs half over one, shadows over empty destinations, an exposure ramp,
strong vignetting with light spots and glare, greyscale input, other top-view resolutions.
Every shadowed scene is checked to be fair first: the paper stays at least 25 grey levels darker
than the darkest shadowed floor around it, as a person would need to tell them apart."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from harness import conditions as cond
from harness import photometric as ph
from harness.condition_scores import deficit_mm, ridge_error_mm
from harness.shadows import Band, Blob, gain_map, paper_margin_grey
from shapely import affinity, wkt
from shapely.geometry import Point, Polygon, box

from agv.map import default_map_path, load_map
from agv.sim.cameras import PinholeCamera
from agv.sim.drop_areas import DropAreaTruth, square_of
from agv.sim.drop_truth import true_drop_point
from agv.sim.floor import draw_polygon
from agv.sim.lighting import Lighting
from agv.sim.remote_render import RemoteRenderer
from agv.sim.remote_scene import remote_camera, render_remote_scene, scene_texture
from edge.config import EdgeConfig
from edge.errors import AreaTooSmallError, NoDropAreaError
from edge.vision.layout import layout_mm
from edge.vision.lens import fit_lens
from edge.vision.markers import MarkerResult
from edge.vision.pipeline import DestinationResult, analyse_destination, choose

CFG = EdgeConfig()
SIZE = (1640, 1232)
FAIR_MARGIN_GREY = 25.0
MAX_DROP_ERROR_MM = 4.0
MIN_IOU = 0.97


@dataclass(frozen=True)
class Shot:
    """A rendered photo, its camera and the drop areas' truth."""

    image_bgr: np.ndarray
    camera: PinholeCamera
    areas: dict[int, DropAreaTruth]


def _truth(k: int, polygon: Polygon) -> DropAreaTruth:
    """The truth of an area drawn in destination k."""
    t = true_drop_point(polygon, square_of(k))
    return DropAreaTruth(k, "test", polygon, t.point_mm, t.radius_mm, t.ridge_length_mm)


@functools.lru_cache(maxsize=8)
def _render(
    seed: int, shapes: tuple[tuple[int, str], ...], lighting: Lighting, paper_grey: int | None
) -> Shot:
    """A photo of the cell with the given areas (WKT, cell frame), camera jittered by the seed;
    the paper is the renderer's own unless a grey level is given."""
    camera = remote_camera(np.random.default_rng(seed), width=SIZE[0], height=SIZE[1])
    polys = {k: shapely_from_wkt(wkt) for k, wkt in shapes}
    own = [SimpleNamespace(polygon_mm=p) for p in polys.values()] if paper_grey is None else []
    texture = scene_texture(load_map(default_map_path()), own, (), camera)
    if paper_grey is not None:
        for p in polys.values():
            draw_polygon(texture, p, (paper_grey, paper_grey, paper_grey))
    image = RemoteRenderer(camera, texture, lighting).render(seed)
    return Shot(image, camera, {k: _truth(k, p) for k, p in polys.items()})


def shapely_from_wkt(text: str) -> Polygon:
    """A polygon from its WKT (the render cache keys on text)."""
    geom = wkt.loads(text)
    assert isinstance(geom, Polygon)
    return geom


def render(
    seed: int,
    areas: dict[int, Polygon],
    lighting: Lighting | None = None,
    paper_grey: int | None = None,
) -> Shot:
    """The cached rendering of a scene."""
    shapes = tuple(sorted((k, p.wkt) for k, p in areas.items()))
    return _render(seed, shapes, lighting or Lighting(), paper_grey)


def pentagon(k: int, dx: float = 0.0, dy: float = 0.0) -> Polygon:
    """An irregular area in destination k with a unique best centre."""
    x0 = 280.0 * (k - 1) + dx
    return Polygon(
        [
            (x0 + 60, 50 + dy),
            (x0 + 220, 70 + dy),
            (x0 + 235, 200 + dy),
            (x0 + 150, 230 + dy),
            (x0 + 50, 190 + dy),
        ]
    )


def band(
    camera: PinholeCamera,
    through_mm,
    angle_rad: float,
    width_mm: float,
    penumbra_mm: float,
    darkening: float,
) -> Band:
    """A shadow band given in the cell frame, placed in the photo's pixels."""
    p = np.asarray(through_mm, float)
    a, b = camera.project(
        np.array([p, p + 100.0 * np.array([math.cos(angle_rad), math.sin(angle_rad)])])
    )
    px_per_mm = float(np.hypot(*(b - a))) / 100.0
    angle_px = math.atan2(b[1] - a[1], b[0] - a[0])
    return Band(
        (float(a[0]), float(a[1])),
        angle_px,
        width_mm * px_per_mm,
        penumbra_mm * px_per_mm,
        darkening,
    )


def blob(
    camera: PinholeCamera, centre_mm, radius_mm: float, penumbra_mm: float, darkening: float
) -> Blob:
    """An elliptical shadow with a lobed outline, given in the cell frame."""
    c = np.asarray(centre_mm, float)
    a, b = camera.project(np.array([c, c + [radius_mm, 0.0]]))
    r_px = float(np.hypot(*(b - a)))
    px_per_mm = r_px / radius_mm
    return Blob(
        (float(a[0]), float(a[1])),
        (r_px, 0.8 * r_px),
        0.4,
        ((0.08, 1.0), (0.05, 2.0)),
        penumbra_mm * px_per_mm,
        darkening,
    )


def margins_grey(image: np.ndarray, shot: Shot) -> list[float]:
    """How much darker than the darkest shadowed floor around it each paper stays."""
    return [paper_margin_grey(image, shot.image_bgr, shot.camera, a) for a in shot.areas.values()]


def shaded(shot: Shot, shadows: list[Band | Blob]) -> np.ndarray:
    """The photo under the shadows; asserts that a person could still tell each paper apart."""
    h, w = shot.image_bgr.shape[:2]
    image = ph.shade(shot.image_bgr, gain_map(w, h, shadows))
    margins = margins_grey(image, shot)
    assert min(margins, default=np.inf) >= FAIR_MARGIN_GREY, f"unfair scene: margins {margins}"
    return image


def as_sent(image_bgr: np.ndarray) -> np.ndarray:
    """The photo as the server decodes it (JPEG quality 90)."""
    decoded = cv2.imdecode(np.frombuffer(ph.jpeg_bytes(image_bgr, 90), np.uint8), cv2.IMREAD_COLOR)
    assert decoded is not None
    return np.asarray(decoded)


def markers_of(image_bgr: np.ndarray, camera: PinholeCamera) -> MarkerResult:
    """The true marker pixels with the pipeline's own lens and homography fit."""
    px = camera.project(load_map(default_map_path()).markers_mm())
    h, w = image_bgr.shape[:2]
    lens, homography, residual = fit_lens(layout_mm(), px, w, h)
    return MarkerResult(px, np.ones(10, bool), np.zeros(10, bool), residual, homography, 10, lens)


def analyse(
    image_bgr: np.ndarray, shot: Shot, cfg: EdgeConfig = CFG
) -> dict[int, DestinationResult]:
    """Every destination's answer (those that hold an area)."""
    image = as_sent(image_bgr)
    markers = markers_of(image, shot.camera)
    found = {k: analyse_destination(image, markers, k, cfg) for k in range(1, 5)}
    return {k: r for k, r in found.items() if r is not None}


def drop_error_mm(res: DestinationResult, area: DropAreaTruth) -> float:
    """Distance to the true drop point, under the benchmark's clearance rule for ridges."""
    x, y = res.drop.x_mm, res.drop.y_mm
    raw = float(np.hypot(x - area.drop_point_mm[0], y - area.drop_point_mm[1]))
    return ridge_error_mm(area, x, y, raw, deficit_mm(area, x, y))


def iou(res: DestinationResult, area: DropAreaTruth) -> float:
    """Intersection over union of the segmented outline and the true area in its square."""
    truth = area.polygon_mm.intersection(square_of(area.destination))
    seg = affinity.translate(res.segmentation.polygon_mm, 280.0 * (res.destination - 1), 0.0)
    return float(truth.intersection(seg).area / truth.union(seg).area)


def assert_found_exactly(found: dict[int, DestinationResult], shot: Shot) -> None:
    """Each area found within the drop tolerance and with a close outline, nothing else."""
    assert sorted(found) == sorted(shot.areas)
    for k, area in shot.areas.items():
        assert drop_error_mm(found[k], area) <= MAX_DROP_ERROR_MM, k
        assert iou(found[k], area) >= MIN_IOU, k


@pytest.mark.parametrize(
    ("seed", "through", "angle_deg", "width_mm"),
    [(1, (420, 140), 20.0, 90.0), (2, (340, 60), -35.0, 70.0), (3, (480, 200), 80.0, 110.0)],
)
def test_a_shadow_band_across_an_area(seed, through, angle_deg, width_mm) -> None:
    shot = render(seed, {2: pentagon(2)})
    shadow = band(shot.camera, through, math.radians(angle_deg), width_mm, 12.0, 0.48)
    found = analyse(shaded(shot, [shadow]), shot)
    assert_found_exactly(found, shot)


@pytest.mark.parametrize("seed", [2, 4, 8])
def test_a_lighter_paper_at_the_limit_a_person_needs(seed: int) -> None:
    """Grey paper whose lit part is only 25 grey levels darker than the shadowed floor beside
    it. For seed 2 one global level cannot split it (it cuts the paper where the shadow crosses
    it, so the lit part goes to the floor); the flood from the darkest core can."""
    shot = render(seed, {2: pentagon(2), 3: pentagon(3, 5, -10)}, paper_grey=54)
    shadows = [
        band(shot.camera, (420 + 40 * seed, 140), math.radians(20 + 30 * seed), 90.0, 12.0, 0.45),
        blob(shot.camera, (700, 60 + 20 * seed), 90.0, 15.0, 0.45),
    ]
    image = shaded(shot, shadows)
    assert min(margins_grey(image, shot)) < FAIR_MARGIN_GREY + 1.5  # at the limit
    assert_found_exactly(analyse(image, shot), shot)


@pytest.mark.parametrize(("seed", "corner"), [(4, 0), (5, 2), (6, 3)])
def test_a_shadow_blob_half_over_an_area(seed: int, corner: int) -> None:
    area = pentagon(3)
    shot = render(seed, {3: area})
    centre = np.asarray(area.exterior.coords)[corner]  # the blob's centre on the outline
    shadow = blob(shot.camera, centre, 90.0, 18.0, 0.47)
    found = analyse(shaded(shot, [shadow]), shot)
    assert_found_exactly(found, shot)


def test_shadows_across_empty_destinations_are_no_drop_area() -> None:
    shot = render(7, {4: pentagon(4)})
    shadows = [
        band(shot.camera, (140, 140), math.radians(25.0), 100.0, 10.0, 0.5),  # across 1
        blob(shot.camera, (560, 140), 110.0, 15.0, 0.5),  # over the 2-3 border
        band(shot.camera, (900, 250), math.radians(-5.0), 80.0, 8.0, 0.45),  # on 4's paper
    ]
    found = analyse(shaded(shot, shadows), shot)
    assert sorted(found) == [4]
    assert drop_error_mm(found[4], shot.areas[4]) <= MAX_DROP_ERROR_MM
    empty = render(8, {})
    nothing = analyse(shaded(empty, [band(empty.camera, (560, 140), 0.3, 120.0, 10.0, 0.5)]), empty)
    assert nothing == {}
    with pytest.raises(NoDropAreaError):
        choose(list(nothing.values()), CFG, checked=(1, 2, 3, 4))


def test_small_areas_under_a_shadow_keep_their_answers() -> None:
    small = Point(420, 140).buffer(16.0)  # 800 mm^2, radius 16 mm: under the object's 20 mm
    tiny = box(820, 120, 838, 145)  # 450 mm^2: below min_area_mm2
    shot = render(9, {2: small, 3: tiny})
    shadow = band(shot.camera, (600, 130), math.radians(10.0), 120.0, 12.0, 0.45)
    found = analyse(shaded(shot, [shadow]), shot)
    assert sorted(found) == [2]
    assert found[2].drop.radius_mm == pytest.approx(16.0, abs=1.0)
    with pytest.raises(AreaTooSmallError):
        choose(list(found.values()), CFG)


def test_an_exposure_ramp_across_the_photo() -> None:
    shot = render(10, {1: pentagon(1), 4: pentagon(4, 10, -20)})
    h, w = shot.image_bgr.shape[:2]
    ramp = np.tile(np.linspace(-1.5, 1.0, w // 8, dtype=np.float32), (h // 8, 1))
    assert_found_exactly(analyse(ph.exposure_map(shot.image_bgr, ramp), shot), shot)


def test_strong_vignetting_light_spots_and_glare() -> None:
    lighting = Lighting(
        exposure=0.85,
        gradient_per_m=(0.4, -0.3),
        spots=((300.0, 60.0, 150.0, 0.6), (800.0, 220.0, 200.0, 1.3)),
        vignette=0.45,
    )
    shot = render(11, {2: pentagon(2), 3: pentagon(3, -10, 10)}, lighting)
    h, w = shot.image_bgr.shape[:2]
    glare = np.zeros((h, w), np.float32)
    for x_mm, y_mm in ((140.0, 140.0), (980.0, 40.0)):  # on the floor, away from the paper
        u, v = shot.camera.project(np.array([[x_mm, y_mm]]))[0]
        yy, xx = np.mgrid[0:h, 0:w]
        glare += 1.2 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 40.0**2)).astype(np.float32)
    assert_found_exactly(analyse(ph.add_light(shot.image_bgr, glare), shot), shot)


def test_greyscale_and_colour_casts_give_the_same_outline() -> None:
    shot = render(12, {2: pentagon(2)})
    shadow = band(shot.camera, (420, 140), 0.5, 90.0, 12.0, 0.45)
    image = shaded(shot, [shadow])
    colour = analyse(image, shot)[2].segmentation.polygon_mm
    for variant in (ph.greyscale(image), ph.channel_gains(image, (0.62, 0.92, 1.3))):
        found = analyse(variant, shot)
        assert_found_exactly(found, shot)
        other = found[2].segmentation.polygon_mm
        assert colour.intersection(other).area / colour.union(other).area > 0.99


@pytest.mark.parametrize("px_per_mm", [1.0, 3.0])
def test_any_top_view_resolution(px_per_mm: float) -> None:
    shot = render(13, {2: pentagon(2)})
    shadow = band(shot.camera, (420, 140), -0.4, 90.0, 12.0, 0.47)
    found = analyse(shaded(shot, [shadow]), shot, CFG.replace(topview_px_per_mm=px_per_mm))
    assert_found_exactly(found, shot)


@pytest.mark.parametrize("name", ["shadow_bands", "shadow_blobs"])
def test_the_benchmarks_shadow_conditions(name: str) -> None:
    for seed in (3, 5):
        base = render_remote_scene(seed, width=SIZE[0], height=SIZE[1])
        scene = cond.make_condition(name, seed, base)
        shot = Shot(scene.image_bgr, scene.camera, scene.areas)
        assert_found_exactly(analyse(scene.image_bgr, shot), shot)
