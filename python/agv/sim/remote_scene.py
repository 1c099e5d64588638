"""Rendered remote-camera scenes with exact ground truth (markers in pixels, drop areas in mm)."""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from agv.map import CellMap, default_map_path, load_map
from agv.sim.cameras import PinholeCamera, RemoteCameraSpec
from agv.sim.drop_areas import DropAreaTruth, lay_drop_area
from agv.sim.floor import AREA_BGR, FloorTexture, cell_floor, draw_object, draw_polygon
from agv.sim.lighting import Lighting, random_lighting
from agv.sim.remote_render import RemoteRenderer, encode_jpeg

REMOTE_REGION_MM = (-260.0, -540.0, 1380.0, 780.0)
REMOTE_PX_PER_MM = 2.5
FULL_WIDTH_PX = 3280
FULL_HEIGHT_PX = 2464


@dataclass(frozen=True)
class RemoteScene:
    """One remote-camera frame with its truth."""

    seed: int
    image_bgr: np.ndarray
    jpeg: bytes
    markers_px: np.ndarray  # 10 x 2, M0..M9, distorted image pixels
    areas: dict[int, DropAreaTruth]
    camera: PinholeCamera
    lighting: Lighting


def render_remote_scene(
    seed: int,
    *,
    destinations_with_area: Sequence[int] | None = None,
    area_kinds: Sequence[str] | None = None,
    objects_mm: Sequence[tuple[float, float]] = (),
    lighting: Lighting | None = None,
    vary_lighting: bool = True,
    camera_jitter: bool = True,
    distortion: bool = True,
    cell_map: CellMap | None = None,
    width: int = FULL_WIDTH_PX,
    height: int = FULL_HEIGHT_PX,
    jpeg_quality: int = 90,
) -> RemoteScene:
    """Render a seeded scene; destinations_with_area None: a random non-empty subset, (): none."""
    if width < 64 or height < 48:
        raise ValueError(f"image size {width} x {height} is too small (>= 64 x 48)")
    rng = np.random.default_rng(seed)
    cmap = cell_map or _default_map()
    dests = _pick_destinations(rng, destinations_with_area)
    areas = {}
    for i, k in enumerate(dests):
        kind = area_kinds[i % len(area_kinds)] if area_kinds else None
        areas[k] = lay_drop_area(k, rng, kind=kind, spacing_mm=cmap.marker_spacing_mm)
    light = lighting or (random_lighting(rng) if vary_lighting else Lighting())
    camera = remote_camera(rng, camera_jitter, distortion, width, height)
    texture = scene_texture(cmap, areas.values(), objects_mm, camera)
    image = RemoteRenderer(camera, texture, light).render(seed)
    return RemoteScene(
        seed,
        image,
        encode_jpeg(image, jpeg_quality),
        camera.project(cmap.markers_mm()),
        areas,
        camera,
        light,
    )


def remote_camera(
    rng: np.random.Generator | None,
    jitter: bool = True,
    distortion: bool = True,
    width: int = FULL_WIDTH_PX,
    height: int = FULL_HEIGHT_PX,
    spec: RemoteCameraSpec | None = None,
) -> PinholeCamera:
    """Return the remote camera at the requested size, with seeded pose jitter and distortion."""
    base = spec or RemoteCameraSpec()
    changes: dict[str, object] = {
        "width": width,
        "height": height,
        "focal_px": base.focal_px * width / base.width,
    }
    if jitter and rng is not None:
        cx, cy, cz = base.centre_mm
        dx, dy, dz = rng.uniform(-40.0, 40.0, 3)
        changes["centre_mm"] = (cx + dx, cy + dy, cz + dz)
        roll, pitch, yaw = rng.uniform(-math.radians(3.0), math.radians(3.0), 3)
        changes.update(
            roll_rad=base.roll_rad + roll,
            pitch_rad=base.pitch_rad + pitch,
            yaw_rad=base.yaw_rad + yaw,
        )
    if not distortion:
        changes["dist_coeffs"] = (0.0, 0.0, 0.0, 0.0, 0.0)
    elif rng is not None:
        k1 = rng.uniform(-0.15, 0.02)
        changes["dist_coeffs"] = (
            k1,
            rng.uniform(-0.02, 0.06),
            rng.uniform(-1e-3, 1e-3),
            rng.uniform(-1e-3, 1e-3),
            0.0,
        )
    return replace(base, **changes).camera()  # type: ignore[arg-type]


def scene_texture(
    cell_map: CellMap,
    areas: object,
    objects_mm: Sequence[tuple[float, float]],
    camera: PinholeCamera,
) -> FloorTexture:
    """Return a copy of the cached base floor with the drop areas and objects drawn on it."""
    px_per_mm = remote_px_per_mm(camera)
    base = _base_texture(cell_map.path, px_per_mm)
    texture = copy.copy(base)
    texture.image_bgr = base.image_bgr.copy()
    for area in areas:  # type: ignore[attr-defined]
        draw_polygon(texture, area.polygon_mm, AREA_BGR)
    for x, y in objects_mm:
        draw_object(texture, x, y)
    return texture


def remote_px_per_mm(camera: PinholeCamera) -> float:
    """Return the texture resolution for a camera: a little finer than its own, at most 2.5."""
    image_px_per_mm = camera.camera_matrix[0, 0] / abs(camera.centre_mm[2])
    return float(min(REMOTE_PX_PER_MM, max(0.5, round(1.25 * image_px_per_mm, 1))))


@functools.lru_cache(maxsize=4)
def _base_texture(map_path: str, px_per_mm: float) -> FloorTexture:
    """Return the wood, tape and markers of the remote region (cached; never drawn on)."""
    return cell_floor(load_map(map_path), REMOTE_REGION_MM, px_per_mm, seed=7)


@functools.lru_cache(maxsize=1)
def _default_map() -> CellMap:
    """Return the shipped default map (loaded once)."""
    return load_map(default_map_path())


def _pick_destinations(rng: np.random.Generator, wanted: Sequence[int] | None) -> list[int]:
    """Return the destinations to lay areas in: the given ones, or a random non-empty subset."""
    if wanted is None:
        count = int(rng.integers(1, 5))
        return sorted(int(k) for k in rng.choice([1, 2, 3, 4], size=count, replace=False))
    bad = [k for k in wanted if k not in (1, 2, 3, 4)]
    if bad:
        raise ValueError(f"destinations_with_area holds {bad}: destinations are 1..4")
    return sorted(set(int(k) for k in wanted))


__all__ = ["RemoteScene", "remote_camera", "render_remote_scene", "scene_texture"]
