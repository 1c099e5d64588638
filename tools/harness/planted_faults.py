"""Faults planted in a rendered scene that a fair photo does not have, so that the confidence's
calibration sees answers that go wrong and what they look like: a marker moved by 5-45 mm (the
real one painted over with the floor around it, its copy pasted there: a wrong marker that the
layout fit may take), a shadow too dark to tell the paper from the floor under it (beyond the
rule of harness/shadows.py), and faded paper.

`plant_fault(name, scene, seed)` gives a ConditionScene named after the fault, with the scene's
truth (the true marker pixels, not the moved one's).
"""

from __future__ import annotations

import math
import zlib

import cv2
import numpy as np

from agv.sim.remote_scene import FULL_WIDTH_PX, RemoteScene
from harness import photometric as ph
from harness.conditions import JPEG_QUALITY, ConditionScene, default_cell_map
from harness.shadows import Band, fill_geometry, gain_map

# how far a moved marker's copy lands from the real one (mm on the floor), per fault
MOVED_MM = {
    "moved_marker_near": (5.0, 12.0),
    "moved_marker_near_again": (5.0, 12.0),
    "moved_marker": (12.0, 25.0),
    "moved_marker_again": (12.0, 25.0),
    "moved_marker_far": (25.0, 45.0),
}
DARK_SHADOW = (0.65, 0.8)  # darkening of the shadow: the paper is lost in it
FADED = (0.35, 0.6)  # the paper's grey moves this share of the way to the floor's
FAULTS = (*MOVED_MM, "dark_shadow", "dark_shadow_again", "faded_paper")


def fault_rng(name: str, seed: int) -> np.random.Generator:
    """The seeded generator of one fault of one scene."""
    return np.random.default_rng([seed, zlib.crc32(f"fault:{name}".encode())])


def marker_radius_px(scene: RemoteScene, index: int) -> float:
    """Marker `index`'s radius in the scene's pixels (the mean over four directions)."""
    cmap = default_cell_map()
    r_mm = cmap.marker_diameter_mm / 2.0
    c = cmap.markers_mm()[index]
    rims = scene.camera.project(c + r_mm * np.array([[1, 0], [-1, 0], [0, 1], [0, -1.0]]))
    return float(np.mean(np.hypot(*(rims - scene.markers_px[index]).T)))


def _corner_of_an_area(scene: RemoteScene, rng: np.random.Generator) -> int:
    """A corner marker of a destination that holds a drop area."""
    k = sorted(scene.areas)[int(rng.integers(len(scene.areas)))]
    columns = len(scene.markers_px) // 2
    corners = (k - 1, k, columns + k, columns + k - 1)
    return int(corners[int(rng.integers(4))])


def moved_marker(
    scene: RemoteScene, rng: np.random.Generator, away_mm: tuple[float, float]
) -> tuple[np.ndarray, dict]:
    """A corner marker of an area's destination painted over with the floor's grey around it,
    and a copy of it pasted away_mm (drawn in that range) away in a seeded direction."""
    index = _corner_of_an_area(scene, rng)
    centre = scene.markers_px[index]
    r = marker_radius_px(scene, index)
    spacing_px = float(np.linalg.norm(scene.markers_px[1] - scene.markers_px[0]))
    away_px = float(rng.uniform(*away_mm)) * spacing_px / 280.0
    angle = float(rng.uniform(0.0, 2.0 * math.pi))
    target = centre + away_px * np.array([math.cos(angle), math.sin(angle)])
    half = int(math.ceil(1.3 * r))
    out = scene.image_bgr.copy()
    h, w = out.shape[:2]
    cu, cv = int(round(centre[0])), int(round(centre[1]))
    tu, tv = int(round(target[0])), int(round(target[1]))
    if min(cu, cv, tu, tv) - half < 0 or max(cu, tu) + half >= w or max(cv, tv) + half >= h:
        return out, {"moved_marker": None}  # too near the photo's edge: left as it was
    patch = scene.image_bgr[cv - half : cv + half + 1, cu - half : cu + half + 1].copy()
    yy, xx = np.mgrid[-half : half + 1, -half : half + 1]
    dist = np.hypot(xx, yy)
    ring = (dist > 1.15 * r) & (dist <= 1.3 * r)
    floor = np.median(patch[ring], axis=0)
    cover = np.clip((1.2 * r - dist) / 2.0, 0.0, 1.0)[..., None]
    painted = patch * (1.0 - cover) + floor * cover
    out[cv - half : cv + half + 1, cu - half : cu + half + 1] = np.clip(painted, 0, 255)
    paste = np.clip((1.2 * r - dist) / 2.0, 0.0, 1.0)[..., None]
    win = out[tv - half : tv + half + 1, tu - half : tu + half + 1].astype(np.float64)
    out[tv - half : tv + half + 1, tu - half : tu + half + 1] = np.clip(
        win * (1.0 - paste) + patch * paste, 0, 255
    )
    return out, {"moved_marker": index, "moved_px": round(away_px, 1)}


def dark_shadow(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """A band of DARK_SHADOW across a drop area's outline: the floor in it is as dark as
    paper, so no one can tell where the paper ends under it."""
    s = scene.camera.width / FULL_WIDTH_PX
    area = scene.areas[sorted(scene.areas)[int(rng.integers(len(scene.areas)))]]
    ring = area.polygon_mm.exterior if hasattr(area.polygon_mm, "exterior") else None
    if ring is None:
        ring = max(area.polygon_mm.geoms, key=lambda g: g.area).exterior
    p = ring.interpolate(float(rng.uniform(0.0, ring.length)))
    point = scene.camera.project(np.array([[p.x, p.y]]))[0]
    band = Band(
        (float(point[0]), float(point[1])),
        float(rng.uniform(0.0, math.pi)),
        float(rng.uniform(150.0, 300.0)) * s,
        float(rng.uniform(15.0, 45.0)) * s,
        float(rng.uniform(*DARK_SHADOW)),
    )
    gain = gain_map(scene.camera.width, scene.camera.height, [band])
    return ph.shade(scene.image_bgr, gain), {"darkening": round(band.darkening, 3)}


def faded_paper(scene: RemoteScene, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Every drop area's paper moved FADED of the way to the floor's grey around it."""
    paper = np.zeros(scene.image_bgr.shape[:2], np.uint8)
    ring = np.zeros_like(paper)
    for a in scene.areas.values():
        fill_geometry(paper, a.polygon_mm, scene.camera)
        fill_geometry(ring, a.polygon_mm.buffer(30.0).difference(a.polygon_mm.buffer(8.0)),
                      scene.camera)  # fmt: skip
    image = scene.image_bgr.astype(np.float32)
    floor = np.median(image[ring > 0], axis=0)
    share = float(rng.uniform(*FADED))
    alpha = cv2.GaussianBlur(paper.astype(np.float32) / 255.0, (5, 5), 0)[..., None] * share
    out = np.clip(image + alpha * (floor - image) + 0.5, 0, 255).astype(np.uint8)
    return out, {"faded": round(share, 3)}


def plant_fault(name: str, scene: RemoteScene) -> ConditionScene:
    """The scene with the named fault planted (seeded by the scene's seed), JPEG-encoded."""
    if name not in FAULTS:
        raise ValueError(f"unknown fault {name!r} (known: {', '.join(FAULTS)})")
    rng = fault_rng(name, scene.seed)
    if name in MOVED_MM:
        image, details = moved_marker(scene, rng, MOVED_MM[name])
    elif name.startswith("dark_shadow"):
        image, details = dark_shadow(scene, rng)
    else:
        image, details = faded_paper(scene, rng)
    return ConditionScene(
        name,
        scene.seed,
        image,
        ph.jpeg_bytes(image, JPEG_QUALITY),
        scene.markers_px.copy(),
        scene.areas,
        scene.camera,
        details,
    )
