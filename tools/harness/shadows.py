"""Soft shadows over a rendered scene (bands and blobs with a penumbra, placed across the markers
and the drop areas' outlines) and the rule that keeps them fair: a person still tells the paper
from the floor when the paper stays clearly darker than the darkest shadowed floor around it
(PAPER_MARGIN_MIN_GREY grey levels); `shadowed` draws again until the rule holds.

The masks are the truth polygons projected through the scene's camera; the floor around an area
is a ring 8-40 mm outside it, minus whatever is as dark as paper in the unshadowed image (tape,
marker quadrants, other areas).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from agv.sim.cameras import PinholeCamera
from agv.sim.drop_areas import DropAreaTruth
from agv.sim.remote_scene import FULL_WIDTH_PX, RemoteScene
from harness.condition_errors import ConditionError, ShadowContrastError
from harness.photometric import shade

GAIN_MAP_STEP_PX = 4  # shadows are smooth: their gain is computed on a 4x coarser grid
RING_MM = (8.0, 40.0)  # the floor "around" an area: this far outside its outline
PAPER_INSET_MM = 3.0  # the paper's blended edge is left out of its grey level
FLOOR_RATIO = 2.5  # unshadowed pixels this many times the paper's median grey are floor
SMOOTH_MM = 2.0  # grey levels are compared after a box blur of about this size (sensor noise)
PAPER_MARGIN_MIN_GREY = 25.0  # a person tells paper from shadowed floor at this margin or more
SHADOW_DARKENING = (0.40, 0.50)
SHADOW_ATTEMPTS = 25


@dataclass(frozen=True)
class Band:
    """A straight shadow band: a point on its centre line (px), direction, width, penumbra."""

    point_px: tuple[float, float]
    angle_rad: float
    width_px: float
    penumbra_px: float
    darkening: float  # 0.4: the shadow keeps 60 % of the light


@dataclass(frozen=True)
class Blob:
    """An irregular elliptical shadow: centre (px), semi-axes, angle, lobes, penumbra."""

    centre_px: tuple[float, float]
    radii_px: tuple[float, float]
    angle_rad: float
    lobes: tuple[tuple[float, float], ...]  # (amplitude, phase) of harmonics 2, 3, ...
    penumbra_px: float
    darkening: float


def _smoothstep(t: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, a smooth S between (a penumbra's profile)."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _grid(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Full-resolution pixel coordinates (x, y) of the coarse gain-map samples."""
    s = GAIN_MAP_STEP_PX
    xs = (np.arange(-(-width // s)) + 0.5) * s - 0.5
    ys = (np.arange(-(-height // s)) + 0.5) * s - 0.5
    return np.meshgrid(xs.astype(np.float32), ys.astype(np.float32))


def _band_darkness(x: np.ndarray, y: np.ndarray, band: Band) -> np.ndarray:
    """The band's darkening at each sample (its full value inside, 0 outside the penumbra)."""
    px, py = band.point_px
    d = np.abs(-(x - px) * np.sin(band.angle_rad) + (y - py) * np.cos(band.angle_rad))
    t = (band.width_px / 2.0 + band.penumbra_px / 2.0 - d) / band.penumbra_px
    return band.darkening * _smoothstep(t)


def _blob_darkness(x: np.ndarray, y: np.ndarray, blob: Blob) -> np.ndarray:
    """The blob's darkening at each sample."""
    c, s = np.cos(blob.angle_rad), np.sin(blob.angle_rad)
    u = (x - blob.centre_px[0]) * c + (y - blob.centre_px[1]) * s
    v = -(x - blob.centre_px[0]) * s + (y - blob.centre_px[1]) * c
    a, b = blob.radii_px
    theta = np.arctan2(v / b, u / a)
    edge = np.ones_like(theta)
    for k, (amp, phase) in enumerate(blob.lobes, start=2):
        edge += amp * np.cos(k * theta + phase)
    r = np.hypot(u / a, v / b) / edge
    t = (1.0 - r) * min(a, b) / blob.penumbra_px + 0.5
    return blob.darkening * _smoothstep(t)


def gain_map(width: int, height: int, shadows: Iterable[Band | Blob]) -> np.ndarray:
    """The light kept at each coarse sample (1 lit, 1 - darkening in a shadow's core).

    Overlapping shadows of one light do not add: the darkest one counts.
    """
    x, y = _grid(width, height)
    dark = np.zeros_like(x)
    for sh in shadows:
        d = _band_darkness(x, y, sh) if isinstance(sh, Band) else _blob_darkness(x, y, sh)
        np.maximum(dark, d, out=dark)
    return 1.0 - dark


def fill_geometry(
    mask: np.ndarray, geometry: BaseGeometry, camera: PinholeCamera, value: int = 255
) -> None:
    """Fill a cell-frame (multi)polygon, holes kept, into a mask through the camera."""
    polys = geometry.geoms if isinstance(geometry, MultiPolygon) else [geometry]
    dense = [shapely.segmentize(p, 2.0) for p in polys if isinstance(p, Polygon) and p.area > 0]
    for poly in dense:
        rings = [(poly.exterior, value)] + [(r, 0) for r in poly.interiors]
        for ring, v in rings:
            px = camera.project(np.asarray(ring.coords)[:, :2])
            cv2.fillPoly(mask, [np.round(px * 16).astype(np.int32)], int(v), cv2.LINE_8, 4)


def _mask(camera: PinholeCamera, geometry: BaseGeometry) -> np.ndarray:
    """A boolean image mask of a cell-frame geometry."""
    mask = np.zeros((camera.height, camera.width), np.uint8)
    fill_geometry(mask, geometry, camera)
    return mask > 0


def smoothed_grey(image_bgr: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """The luma image after a box blur of about SMOOTH_MM (float32)."""
    grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
    px_per_mm = camera.camera_matrix[0, 0] / abs(camera.centre_mm[2])
    k = max(3, int(round(SMOOTH_MM * px_per_mm)) | 1)
    return cv2.blur(grey, (k, k))


def paper_margin_grey(
    shadowed_bgr: np.ndarray,
    unshadowed_bgr: np.ndarray,
    camera: PinholeCamera,
    area: DropAreaTruth,
) -> float:
    """Darkest floor around the area (5th percentile) minus the brightest paper (95th), in grey
    levels of the shadowed image; ValueError if the image shows too little of either."""
    paper = _mask(camera, area.polygon_mm.buffer(-PAPER_INSET_MM))
    ring = _mask(camera, area.polygon_mm.buffer(RING_MM[1])) & ~_mask(
        camera, area.polygon_mm.buffer(RING_MM[0])
    )
    base = cv2.cvtColor(unshadowed_bgr, cv2.COLOR_BGR2GRAY)
    if paper.sum() < 50:
        raise ValueError(f"destination {area.destination}: only {paper.sum()} paper pixels")
    floor = ring & (base > FLOOR_RATIO * float(np.median(base[paper])))
    if floor.sum() < 50:
        raise ValueError(f"destination {area.destination}: only {floor.sum()} floor pixels")
    grey = smoothed_grey(shadowed_bgr, camera)
    return float(np.percentile(grey[floor], 5) - np.percentile(grey[paper], 95))


def shadowed(scene: RemoteScene, rng: np.random.Generator, kind: str) -> tuple[np.ndarray, dict]:
    """Shadows of 40-50 % across a marker and a drop area's outline (kind "bands" or "blobs"),
    drawn again until every area's paper stays PAPER_MARGIN_MIN_GREY darker than the darkest
    shadowed floor around it; ShadowContrastError if no draw does."""
    if kind not in ("bands", "blobs"):
        raise ConditionError(f"unknown shadow kind {kind!r} (bands, blobs)")
    best = -math.inf
    for attempt in range(SHADOW_ATTEMPTS):
        shadows = _bands(scene, rng) if kind == "bands" else _blobs(scene, rng)
        gain = gain_map(scene.camera.width, scene.camera.height, shadows)
        image = shade(scene.image_bgr, gain)
        margins = {
            k: paper_margin_grey(image, scene.image_bgr, scene.camera, a)
            for k, a in scene.areas.items()
        }
        worst = min(margins.values())
        if worst >= PAPER_MARGIN_MIN_GREY:
            details = {"shadows": len(shadows), "attempt": attempt, "paper_margin_grey": worst}
            return image, details | {"darkening": [round(sh.darkening, 3) for sh in shadows]}
        best = max(best, worst)
    raise ShadowContrastError(
        f"seed {scene.seed}: shadow {kind} left the paper at best {best:.1f} grey levels darker "
        f"than the floor around it in {SHADOW_ATTEMPTS} draws (needs {PAPER_MARGIN_MIN_GREY})"
    )


def _outline_point(scene: RemoteScene, rng: np.random.Generator) -> np.ndarray:
    """A random point (px) on a random drop area's outline."""
    area = scene.areas[sorted(scene.areas)[int(rng.integers(len(scene.areas)))]]
    poly = area.polygon_mm
    geom = poly if isinstance(poly, Polygon) else max(poly.geoms, key=lambda g: g.area)
    ring = geom.exterior
    p = ring.interpolate(float(rng.uniform(0.0, ring.length)))
    return scene.camera.project(np.array([[p.x, p.y]]))[0]


def _bands(scene: RemoteScene, rng: np.random.Generator) -> list[Band | Blob]:
    """Two bands: one through a drop area's outline and a marker, one through another marker."""
    s = scene.camera.width / FULL_WIDTH_PX
    a = _outline_point(scene, rng)
    m = scene.markers_px[int(rng.integers(10))]
    first = float(math.atan2(m[1] - a[1], m[0] - a[0]))
    m2 = scene.markers_px[int(rng.integers(10))]
    points = [(a, first), (m2, float(rng.uniform(0.0, math.pi)))]
    return [
        Band(
            (float(p[0]), float(p[1])),
            angle,
            float(rng.uniform(120.0, 260.0)) * s,
            float(rng.uniform(15.0, 45.0)) * s,
            float(rng.uniform(*SHADOW_DARKENING)),
        )
        for p, angle in points
    ]


def _lobes(rng: np.random.Generator) -> tuple[tuple[float, float], ...]:
    """Amplitude and phase of the 2nd and 3rd harmonics of a blob's outline."""
    return tuple((float(rng.uniform(0.0, 0.12)), float(rng.uniform(0, 2 * math.pi))) for _ in "ab")


def _blobs(scene: RemoteScene, rng: np.random.Generator) -> list[Band | Blob]:
    """Three blobs: one on a drop area's outline, one whose edge crosses a marker, one anywhere
    on the cell."""
    s = scene.camera.width / FULL_WIDTH_PX
    h, w = scene.camera.height, scene.camera.width
    radii = [float(rng.uniform(150.0, 280.0)) * s for _ in range(3)]
    radii_px = [(r, r * float(rng.uniform(0.6, 1.0))) for r in radii]
    m = scene.markers_px[int(rng.integers(10))]
    toward = float(rng.uniform(0.0, 2.0 * math.pi))
    off = radii_px[1][1] * float(rng.uniform(0.4, 1.0))  # the marker inside or on the edge
    centres = [
        _outline_point(scene, rng),
        m + off * np.array([math.cos(toward), math.sin(toward)]),
        rng.uniform((0.15 * w, 0.3 * h), (0.85 * w, 0.8 * h)),
    ]
    return [
        Blob(
            (float(c[0]), float(c[1])),
            r,
            float(rng.uniform(0.0, math.pi)),
            _lobes(rng),
            float(rng.uniform(20.0, 60.0)) * s,
            float(rng.uniform(*SHADOW_DARKENING)),
        )
        for c, r in zip(centres, radii_px, strict=True)
    ]
