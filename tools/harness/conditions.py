"""Named, seeded conditions of a rendered remote-camera scene: what real cameras and rooms do to
the photo (colour casts, white balance, greyscale, exposure, shadows, glare, blur, noise, JPEG,
resolution, a camera mounted on the other side, a covered marker), with the truth that goes with
each (marker pixels, drop areas in the cell frame).

`make_condition(name, seed)` renders the simulator's scene for the seed (or takes it) and applies
the condition to the rendered image; where the geometry changes (another width, the camera on the
other side) the scene is rendered through that camera instead. Sizes in pixels (blur, shadows,
glare) are given at the full 3280 px width and scale with the image.
"""

from __future__ import annotations

import functools
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np
from shapely import affinity
from shapely.geometry import Polygon, box

from agv.map import CellMap, default_map_path, load_map
from agv.sim.cameras import PinholeCamera, rotation_z
from agv.sim.drop_areas import DropAreaTruth
from agv.sim.remote_render import RemoteRenderer
from agv.sim.remote_scene import (
    FULL_HEIGHT_PX,
    FULL_WIDTH_PX,
    RemoteScene,
    render_remote_scene,
    scene_texture,
)
from harness import photometric as ph
from harness.condition_errors import ConditionError, ShadowContrastError
from harness.shadows import PAPER_MARGIN_MIN_GREY, fill_geometry, shadowed

JPEG_QUALITY = 90  # as the renderer encodes


@dataclass(frozen=True)
class ConditionScene:
    """One photo under one condition and its truth."""

    condition: str
    seed: int
    image_bgr: np.ndarray  # what the camera saw, before the JPEG
    jpeg: bytes  # what is sent
    markers_px: np.ndarray  # 10 x 2, M0..M9 of the cell frame, in this image's pixels
    areas: dict[int, DropAreaTruth]  # destination -> area, in the cell frame
    camera: PinholeCamera
    details: dict[str, object] = field(default_factory=dict)  # the drawn parameters


ImageFn = Callable[[RemoteScene, np.random.Generator], tuple[np.ndarray, dict[str, object]]]


__all__ = [
    "CONDITIONS",
    "PAPER_MARGIN_MIN_GREY",
    "ConditionError",
    "ConditionScene",
    "ShadowContrastError",
    "condition_rng",
    "make_condition",
    "parse_conditions",
]


def _scale(scene: RemoteScene) -> float:
    """Image width over the full 3280 px width (pixel sizes scale with it)."""
    return scene.camera.width / FULL_WIDTH_PX


def _cast(gains_bgr: tuple[float, float, float]) -> ImageFn:
    """Per-channel gains, each varied by up to 5 % per seed."""

    def apply(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
        g = tuple(float(v * rng.uniform(0.95, 1.05)) for v in gains_bgr)
        return ph.channel_gains(scene.image_bgr, g), {"gains_bgr": g}  # type: ignore[arg-type]

    return apply


def _fixed(fn: Callable[[np.ndarray], np.ndarray], **details: object) -> ImageFn:
    """A transform with no random part."""
    return lambda scene, rng: (fn(scene.image_bgr), dict(details))


def _over_exposed(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """+1.5 EV and up to 0.75 EV more toward the top edge: the top marker row washes out."""
    h = scene.camera.height
    ev = 1.5 + 0.75 * np.clip(1.0 - np.arange(h, dtype=np.float32) / (0.6 * h), 0.0, 1.0)
    out = ph.exposure_map(scene.image_bgr, np.repeat(ev[:, None], 8, axis=1))
    return out, {"ev_bottom": 1.5, "ev_top": 2.25}


def _exposure_ramp(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """-1.5 EV on one side of the image to +1 EV on the other, in a seeded direction."""
    angle = float(rng.uniform(0.0, 2.0 * math.pi))
    h, w = scene.camera.height, scene.camera.width
    y, x = np.mgrid[0:h:8, 0:w:8].astype(np.float32)
    t = (x - w / 2) * math.cos(angle) + (y - h / 2) * math.sin(angle)
    t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
    return ph.exposure_map(scene.image_bgr, -1.5 + 2.5 * t), {"angle_rad": angle}


def _motion_blur(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """An 11 px camera shake in a seeded direction."""
    angle = float(rng.uniform(0.0, math.pi))
    length = max(1.0, 11.0 * _scale(scene))
    return ph.motion_blur(scene.image_bgr, length, angle), {"length_px": length, "angle_rad": angle}


def _defocus(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """A lens out of focus: a disc of 5 px radius."""
    radius = max(0.5, 5.0 * _scale(scene))
    return ph.defocus(scene.image_bgr, radius), {"radius_px": radius}


def _high_iso(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """High-ISO sensor noise: read noise 6 levels, shot noise 0.6 x value (11 levels on wood)."""
    return ph.sensor_noise(scene.image_bgr, rng, 6.0, 0.6), {"read_sigma": 6.0, "shot_gain": 0.6}


def _glare(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Two or three specular spots that saturate at their centres: one with a marker in its flank
    (1-1.6 sigma beyond the marker's rim), the rest on the floor. None buries a marker in its
    saturated core or lights the paper (a person would read the marker, or move the lamp)."""
    s = _scale(scene)
    h, w = scene.camera.height, scene.camera.width
    rim_px = _marker_radius_px(scene)
    paper = np.zeros((h, w), np.uint8)
    for a in scene.areas.values():
        fill_geometry(paper, a.polygon_mm.buffer(10.0), scene.camera)
    dist = cv2.distanceTransform(255 - paper, cv2.DIST_L2, 3)
    spots: list[tuple[float, float, float]] = []
    for i in range(int(rng.integers(2, 4))):
        for _ in range(200):
            sigma = float(rng.uniform(40.0, 90.0)) * s
            if i == 0:
                m = scene.markers_px[int(rng.integers(10))]
                toward = float(rng.uniform(0.0, 2.0 * math.pi))
                reach = rim_px + sigma * float(rng.uniform(1.0, 1.6))
                c = m + reach * np.array([math.cos(toward), math.sin(toward)])
            else:
                c = rng.uniform((0.1 * w, 0.1 * h), (0.9 * w, 0.9 * h))
            u, v = int(np.clip(c[0], 0, w - 1)), int(np.clip(c[1], 0, h - 1))
            near = float(np.min(np.hypot(*(scene.markers_px - c).T)))
            if dist[v, u] > 4.0 * sigma and near >= rim_px + 0.99 * sigma:
                spots.append((float(c[0]), float(c[1]), sigma))
                break
    out = scene.image_bgr.copy()
    for cx, cy, sigma in spots:  # each spot's light is negligible beyond 4 sigma
        x0, y0 = max(0, int(cx - 4 * sigma)), max(0, int(cy - 4 * sigma))
        x1, y1 = min(w, int(cx + 4 * sigma) + 1), min(h, int(cy + 4 * sigma) + 1)
        y, x = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        light = 1.2 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2.0 * sigma * sigma))
        out[y0:y1, x0:x1] = ph.add_light(out[y0:y1, x0:x1], light)
    return out, {"spots_px": spots}


def _marker_radius_px(scene: RemoteScene) -> float:
    """The markers' radius in pixels (the largest over the ten, from the camera)."""
    cmap = default_cell_map()
    r_mm = cmap.marker_diameter_mm / 2.0
    centres = cmap.markers_mm()
    rims = scene.camera.project(centres + (r_mm, 0.0))
    return float(np.max(np.hypot(*(rims - scene.markers_px).T)))


IMAGE_CONDITIONS: dict[str, ImageFn] = {
    "cast_warm": _cast((0.62, 0.92, 1.30)),
    "cast_cool": _cast((1.35, 1.00, 0.70)),
    "neutral_white_balance": _fixed(ph.grey_world),
    "greyscale": _fixed(ph.greyscale),
    "desaturated_50": _fixed(lambda im: ph.desaturate(im, 0.5), amount=0.5),
    "under_gamma_1_9": _fixed(lambda im: ph.gamma_gain(im, 1.9, 0.75), gamma=1.9, gain=0.75),
    "under_2ev": _fixed(lambda im: ph.exposure_ev(im, -2.0), ev=-2.0),
    "over_1_5ev": _over_exposed,
    "exposure_ramp": _exposure_ramp,
    "glare": _glare,
    "motion_blur_11px": _motion_blur,
    "defocus": _defocus,
    "noise_high_iso": _high_iso,
}
WIDTHS_PX = {"width_820": 820, "width_1640": 1640, "width_3280": 3280}
CONDITIONS: tuple[str, ...] = (
    "nominal",
    "cast_warm",
    "cast_cool",
    "neutral_white_balance",
    "greyscale",
    "desaturated_50",
    "under_gamma_1_9",
    "under_2ev",
    "over_1_5ev",
    "exposure_ramp",
    "shadow_bands",
    "shadow_blobs",
    "glare",
    "motion_blur_11px",
    "defocus",
    "noise_high_iso",
    "jpeg_q25",
    *WIDTHS_PX,
    "rotated_180",
    "occluded_marker",
)


def parse_conditions(spec: str) -> list[str]:
    """Condition names from "all" or a comma-separated list; ConditionError for an unknown one."""
    if spec.strip() in ("", "all"):
        return list(CONDITIONS)
    names = [n.strip() for n in spec.split(",") if n.strip()]
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown:
        raise ConditionError(f"unknown condition(s) {unknown} (known: {', '.join(CONDITIONS)})")
    return names


def condition_rng(name: str, seed: int) -> np.random.Generator:
    """The seeded generator of one condition of one scene (independent of the other names)."""
    return np.random.default_rng([seed, zlib.crc32(name.encode())])


def make_condition(name: str, seed: int, base: RemoteScene | None = None) -> ConditionScene:
    """The scene of `seed` under the named condition; base: that scene already rendered (at any
    width: the conditions keep its width, except the width_* ones)."""
    if name not in CONDITIONS:
        raise ConditionError(f"unknown condition {name!r} (known: {', '.join(CONDITIONS)})")
    rng = condition_rng(name, seed)
    if base is not None and base.seed != seed:
        raise ConditionError(f"base scene has seed {base.seed}, not {seed}")
    if name in WIDTHS_PX:
        w = WIDTHS_PX[name]
        if base is None or base.camera.width != w:
            h = round(FULL_HEIGHT_PX * w / FULL_WIDTH_PX)
            base = render_remote_scene(seed, width=w, height=h)
        return _from_scene(name, base, base.image_bgr, {"width_px": w}, base.jpeg)
    scene = base if base is not None else render_remote_scene(seed)
    if name == "nominal":
        return _from_scene(name, scene, scene.image_bgr, {}, scene.jpeg)
    if name == "jpeg_q25":
        return _from_scene(name, scene, scene.image_bgr, {"quality": 25}, quality=25)
    if name == "rotated_180":
        return rotated_180(scene)
    if name == "occluded_marker":
        image, details = cover_marker(scene, rng)
    elif name.startswith("shadow_"):
        image, details = shadowed(scene, rng, name.removeprefix("shadow_"))
    else:
        image, details = IMAGE_CONDITIONS[name](scene, rng)
    return _from_scene(name, scene, image, details)


def _from_scene(
    name: str,
    scene: RemoteScene,
    image: np.ndarray,
    details: dict[str, object],
    jpeg: bytes | None = None,
    quality: int = JPEG_QUALITY,
) -> ConditionScene:
    """Package an image with the scene's truth (JPEG-encoded unless given)."""
    grey = name == "greyscale"
    data = jpeg if jpeg is not None else ph.jpeg_bytes(image, quality, grey=grey)
    markers = scene.markers_px.copy()
    return ConditionScene(
        name, scene.seed, image, data, markers, scene.areas, scene.camera, details
    )


@functools.lru_cache(maxsize=1)
def default_cell_map() -> CellMap:
    """The shipped map the scenes are rendered from (loaded once)."""
    return load_map(default_map_path())


def turned_camera(camera: PinholeCamera, centre_mm: tuple[float, float]) -> PinholeCamera:
    """The camera moved to the other side of the cell and turned 180 degrees about the vertical
    through centre_mm: it sees the cell as the original sees it turned half a turn."""
    turn = rotation_z(math.pi)
    c = camera.centre_mm
    moved = np.array([2.0 * centre_mm[0] - c[0], 2.0 * centre_mm[1] - c[1], c[2]])
    return PinholeCamera(
        camera.width,
        camera.height,
        camera.camera_matrix,
        camera.dist_coeffs,
        camera.rotation @ turn,
        moved,
    )


def rotated_180(scene: RemoteScene) -> ConditionScene:
    """The scene photographed from the other side (the tape at the bottom of the photo); the
    truth stays in the cell frame, fixed by where the tape reaches."""
    cmap = default_cell_map()
    centre = cmap.markers_mm().mean(axis=0)
    camera = turned_camera(scene.camera, (float(centre[0]), float(centre[1])))
    texture = scene_texture(cmap, scene.areas.values(), (), camera)
    image = RemoteRenderer(camera, texture, scene.lighting).render(scene.seed)
    return ConditionScene(
        "rotated_180",
        scene.seed,
        image,
        ph.jpeg_bytes(image, JPEG_QUALITY),
        camera.project(cmap.markers_mm()),
        scene.areas,
        camera,
        {"camera_centre_mm": [round(float(v), 1) for v in camera.centre_mm]},
    )


def cover_marker(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """A finger laid over one marker from outside the grid, covering about half of it: its end
    stops 0.1 marker radius short of the centre, so the centre itself stays just visible."""
    cmap = default_cell_map()
    index = int(rng.integers(10))
    m = cmap.markers_mm()[index]
    r_mm = cmap.marker_diameter_mm / 2.0
    outward = np.array([0.0, -1.0 if m[1] < cmap.markers_mm()[:, 1].mean() else 1.0])
    angle = float(rng.uniform(-math.radians(35.0), math.radians(35.0)))
    c, s = math.cos(angle), math.sin(angle)
    u = np.array([c * outward[0] - s * outward[1], s * outward[0] + c * outward[1]])
    finger = _finger_mm(m, u, r_mm)
    mask = np.zeros(scene.image_bgr.shape[:2], np.uint8)
    fill_geometry(mask, finger, scene.camera)
    blur = max(1, int(round(3 * _scale(scene))) | 1)
    alpha = cv2.GaussianBlur(mask, (2 * blur + 1, 2 * blur + 1), 0).astype(np.float32) / 255.0
    skin = np.array([105.0, 135.0, 185.0], np.float32) * float(rng.uniform(0.8, 1.1))
    rows, cols = np.nonzero(alpha)
    win = np.s_[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1]
    out = scene.image_bgr.copy()
    part = out[win].astype(np.float32)
    part += alpha[win][..., None] * (skin - part)
    out[win] = np.clip(part + 0.5, 0, 255).astype(np.uint8)
    return out, {"occluded_marker": index}


def _finger_mm(centre_mm: np.ndarray, outward: np.ndarray, r_mm: float) -> Polygon:
    """A rounded bar 2.6 marker radii wide, from 0.1 radius outside the centre to 6 radii out."""
    width, length = 2.6 * r_mm, 6.0 * r_mm
    bar = box(0.1 * r_mm, -width / 2, length, width / 2)
    bar = bar.buffer(-0.3 * r_mm).buffer(0.3 * r_mm)
    bar = affinity.rotate(bar, math.atan2(outward[1], outward[0]), origin=(0, 0), use_radians=True)
    return affinity.translate(bar, float(centre_mm[0]), float(centre_mm[1]))
