"""Synthetic 300x300 onboard-camera frames with known truth, for the line pipeline's tests.

A light textured floor (wood-like grain, vignetting, noise), a dark tape path of a given offset and
angle, branches, junctions, corners and path ends, a dark horizon at the top as the tilted
160-degree camera sees it, and optionally a saturated glare spot (a ceiling light's reflection).
A harsh light condition (Light) may be laid over the scene: hard-edged shadows, spotlights, an
exposure step seen by the rolling shutter, dim light with noise, mains flicker banding, motion blur,
lamps mirrored by glossy tape, a floor lit unevenly; their sizes follow the simulator's conditions.
Seeded: the same spec always gives the same frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import cv2
import numpy as np

from agv._core import LineParams

_PIPELINE = LineParams()  # the pipeline's default frame and ROI; the truth is at the ROI's middle
FRAME_SIZE_PX = _PIPELINE.image_width_px  # square frames
ROI_Y_PX = _PIPELINE.roi_y_px
ROI_HEIGHT_PX = _PIPELINE.roi_height_px
ROI_MID_Y_PX = ROI_Y_PX + (ROI_HEIGHT_PX - 1) / 2.0
AXIS_X_PX = (FRAME_SIZE_PX - 1) / 2.0  # the image's vertical axis (pixel centres at integers)


class Light(StrEnum):
    """A harsh light condition laid over the frame (nominal: none)."""

    nominal = "nominal"
    hard_shadow = "hard_shadow"  # a shelf's or a person's hard-edged shadow (gain 0.3-0.45)
    light_spots = "light_spots"  # hard-edged spotlights (gain 1.6-1.9) and a soft hot spot
    exposure_step = "exposure_step"  # the exposure has halved or nearly doubled (saturating)
    dim_noise = "dim_noise"  # about 40 % of the light, sensor noise 6-8 grey levels
    flicker = "flicker"  # 100/120 Hz mains flicker, depth 0.3-0.4, banded by the rolling shutter
    motion_blur = "motion_blur"  # a long exposure at cruise: streaks along the path, 8-14 px
    tape_glare = "tape_glare"  # ceiling lamps mirrored by the glossy tape: bright streaks on it
    uneven_floor = "uneven_floor"  # a strong brightness gradient across the view and wide pools


class FrameKind(StrEnum):
    """What the frame shows; values equal the pipeline's JunctionType names where they exist."""

    straight = "straight"
    left_branch = "left_branch"
    right_branch = "right_branch"
    t_junction = "t_junction"
    cross = "cross"
    corner_left = "corner_left"
    corner_right = "corner_right"
    terminal = "terminal"  # the path ends before the ROI
    end_ahead = "end_ahead"  # the path ends inside the ROI


@dataclass(frozen=True)
class FrameSpec:
    """Everything that decides a frame; lengths in image pixels, angle from the vertical."""

    kind: FrameKind = FrameKind.straight
    offset_px: float = 0.0  # path centre at the ROI's middle row, right of the axis
    angle_rad: float = 0.0  # straight paths only; positive leans the far end to the right
    width_px: float = 24.0
    junction_y_px: float = 215.0  # centre row of the branch
    end_y_px: float = 290.0  # where the path ends (terminal, end_ahead)
    brightness: float = 1.0  # gain of the whole scene
    noise_std: float = 4.0  # per-pixel noise in grey levels
    glare_radius_px: float = 0.0  # a saturated specular spot of this radius (0: none)
    glare_x_px: float = AXIS_X_PX + 60.0  # its centre
    glare_y_px: float = ROI_MID_Y_PX
    light: Light = Light.nominal  # a harsh light condition, seeded by seed
    seed: int = 0


@dataclass(frozen=True)
class SyntheticFrame:
    """A BGR uint8 frame and its truth."""

    image: np.ndarray
    spec: FrameSpec
    centre_x_px: float  # true path centre at the ROI's middle row (NaN when no path there)


def render(spec: FrameSpec) -> SyntheticFrame:
    """The frame for a spec, with its true path centre."""
    rng = np.random.default_rng(spec.seed)
    size = FRAME_SIZE_PX
    floor = _floor(rng, size)
    alpha = _path_alpha(spec, size)
    tape = 38.0 + rng.uniform(-6.0, 6.0)
    grey = floor * (1.0 - alpha) + tape * alpha
    grey = _add_horizon(grey, rng)
    light_rng = np.random.default_rng([spec.seed, 1 + list(Light).index(spec.light)])
    grey = grey + _tape_glare(spec, light_rng, alpha)
    grey = grey * _light_gain(spec, light_rng, size)
    grey = grey * _vignette(size) * spec.brightness + 255.0 * _glare_alpha(spec, size)
    if spec.light is Light.motion_blur:  # streaks along the image's vertical (the path)
        grey = cv2.blur(grey, (1, int(light_rng.integers(8, 15))), borderType=cv2.BORDER_REFLECT)
    tint = np.array([0.86, 0.96, 1.04])  # wood: less blue, more red
    bgr = grey[:, :, None] * tint[None, None, :]
    noise_std = float(light_rng.uniform(6.0, 8.0)) if spec.light is Light.dim_noise else 0.0
    bgr = bgr + rng.normal(0.0, max(spec.noise_std, noise_std), bgr.shape)
    image = np.clip(np.rint(bgr), 0, 255).astype(np.uint8)
    return SyntheticFrame(image=image, spec=spec, centre_x_px=_truth(spec))


def random_spec(rng: np.random.Generator, kind: FrameKind) -> FrameSpec:
    """A random spec of one kind within the range the tests promise to handle."""
    base = FrameSpec(
        kind=kind,
        width_px=float(rng.uniform(18.0, 30.0)),
        brightness=float(rng.uniform(0.6, 1.3)),
        noise_std=float(rng.uniform(2.0, 8.0)),
        seed=int(rng.integers(0, 2**31 - 1)),
    )
    if kind is FrameKind.straight:
        return replace(
            base,
            offset_px=float(rng.uniform(-50.0, 50.0)),
            angle_rad=math.radians(float(rng.uniform(-20.0, 20.0))),
        )
    if kind is FrameKind.terminal:
        return replace(
            base,
            offset_px=float(rng.uniform(-40.0, 40.0)),
            end_y_px=float(rng.uniform(285.0, 320.0)),
        )
    if kind is FrameKind.end_ahead:
        return replace(
            base,
            offset_px=float(rng.uniform(-40.0, 40.0)),
            end_y_px=float(rng.uniform(200.0, 240.0)),
        )
    return replace(
        base,
        offset_px=float(rng.uniform(-30.0, 30.0)),
        junction_y_px=float(rng.uniform(205.0, 235.0)),
    )


def with_glare(rng: np.random.Generator, spec: FrameSpec) -> FrameSpec:
    """The scene dimmed to the onboard camera's level, with a large glare spot on the floor beside
    the path: on the side without a branch, else toward the wider part of the ROI."""
    side = 1.0 if spec.offset_px < 0 else -1.0
    if spec.kind in (FrameKind.left_branch, FrameKind.corner_left):
        side = 1.0
    elif spec.kind in (FrameKind.right_branch, FrameKind.corner_right):
        side = -1.0
    return replace(
        spec,
        brightness=float(rng.uniform(0.6, 0.8)),
        glare_radius_px=float(rng.uniform(25.0, 40.0)),
        glare_x_px=AXIS_X_PX + spec.offset_px + side * float(rng.uniform(65.0, 80.0)),
        glare_y_px=float(rng.uniform(240.0, 260.0)),
    )


def frame_set(
    count: int, seed: int, kinds: tuple[FrameKind, ...] = tuple(FrameKind)
) -> list[SyntheticFrame]:
    """count frames cycling through kinds, reproducible from seed."""
    rng = np.random.default_rng(seed)
    return [render(random_spec(rng, kinds[i % len(kinds)])) for i in range(count)]


def _truth(spec: FrameSpec) -> float:
    """Path centre at the ROI's middle row, NaN when the ROI holds no path."""
    if spec.kind is FrameKind.terminal:
        return math.nan
    return AXIS_X_PX + spec.offset_px  # the offset is defined at that row, whatever the angle


def _segments(spec: FrameSpec, size: int) -> list[tuple[float, float, float, float]]:
    """The path as capsules (x0, y0, x1, y1), pixel coordinates."""
    cx = AXIS_X_PX + spec.offset_px
    far, near, out = -40.0, size + 40.0, 60.0
    k, yj = spec.kind, spec.junction_y_px
    if k is FrameKind.straight:
        t = math.tan(spec.angle_rad)
        return [(cx - (near - ROI_MID_Y_PX) * t, near, cx + (ROI_MID_Y_PX - far) * t, far)]
    if k in (FrameKind.terminal, FrameKind.end_ahead):
        return [(cx, near, cx, spec.end_y_px)]
    stem_top = far if k in (FrameKind.left_branch, FrameKind.right_branch, FrameKind.cross) else yj
    segs = [(cx, near, cx, stem_top)]
    if k in (FrameKind.left_branch, FrameKind.corner_left, FrameKind.t_junction, FrameKind.cross):
        segs.append((cx, yj, -out, yj))
    if k in (FrameKind.right_branch, FrameKind.corner_right, FrameKind.t_junction, FrameKind.cross):
        segs.append((cx, yj, size + out, yj))
    return segs


def _path_alpha(spec: FrameSpec, size: int) -> np.ndarray:
    """Anti-aliased coverage of the tape in [0, 1] per pixel."""
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float64)
    dist = np.full((size, size), np.inf)
    for x0, y0, x1, y1 in _segments(spec, size):
        dx, dy = x1 - x0, y1 - y0
        t = np.clip(((xs - x0) * dx + (ys - y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        dist = np.minimum(dist, np.hypot(xs - (x0 + t * dx), ys - (y0 + t * dy)))
    return np.clip(spec.width_px / 2.0 + 0.5 - dist, 0.0, 1.0)


def _floor(rng: np.random.Generator, size: int) -> np.ndarray:
    """Light wood-like floor: a base level, smooth blotches and a fine grain."""
    base = rng.uniform(165.0, 205.0)
    coarse = rng.normal(0.0, 1.0, (8, 8)).astype(np.float32)
    blotches = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC) * 7.0
    ys, xs = np.mgrid[0:size, 0:size]
    phase = rng.uniform(0.0, 2.0 * math.pi)
    grain = 4.0 * np.sin(2.0 * math.pi * ys / rng.uniform(9.0, 15.0) + 0.03 * xs + phase)
    return base + blotches.astype(np.float64) + grain


def _add_horizon(grey: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The dark band above the horizon, curved as a fisheye lens bends it."""
    size = grey.shape[0]
    xs = np.arange(size) - AXIS_X_PX
    horizon = rng.uniform(40.0, 60.0) + 25.0 * (xs / AXIS_X_PX) ** 2
    ys = np.arange(size)[:, None]
    sky = np.clip((horizon[None, :] - ys) / 6.0 + 0.5, 0.0, 1.0)  # 6 px soft edge
    return grey * (1.0 - sky) + rng.uniform(20.0, 45.0) * sky


def _glare_alpha(spec: FrameSpec, size: int) -> np.ndarray:
    """The glare spot's light in [0, 1] per pixel: a disc that saturates, with a 4 px soft rim."""
    if spec.glare_radius_px <= 0.0:
        return np.zeros((size, size))
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float64)
    dist = np.hypot(xs - spec.glare_x_px, ys - spec.glare_y_px)
    return np.clip((spec.glare_radius_px + 2.0 - dist) / 4.0, 0.0, 1.0)


def _light_gain(spec: FrameSpec, rng: np.random.Generator, size: int) -> np.ndarray:
    """The light condition's gain per pixel (1 where it adds nothing)."""
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float64)
    gain = np.ones((size, size))
    light = spec.light
    if light is Light.hard_shadow:  # a shelf's bar or a person's body across the path
        angle = rng.uniform(np.radians(35.0), np.radians(145.0))  # to the path (vertical)
        cx = AXIS_X_PX + spec.offset_px + rng.uniform(-40.0, 40.0)
        cy = ROI_MID_Y_PX + rng.uniform(-40.0, 40.0)
        u = (xs - cx) * np.cos(angle) + (ys - cy) * np.sin(angle)  # across the shadow
        v = -(xs - cx) * np.sin(angle) + (ys - cy) * np.cos(angle)  # along it
        if rng.random() < 0.5:
            inside = np.abs(u) < rng.uniform(60.0, 110.0)  # a shelf: a long hard bar
        else:
            inside = (u / rng.uniform(100.0, 150.0)) ** 2 + (v / rng.uniform(180.0, 260.0)) ** 2 < 1
        gain = np.where(inside, rng.uniform(0.3, 0.45), 1.0)
    elif light is Light.light_spots:
        for _ in range(int(rng.integers(1, 3))):
            cx, cy, r = rng.uniform(40.0, 260.0), rng.uniform(170.0, 280.0), rng.uniform(20, 45)
            disc = np.hypot(xs - cx, ys - cy) < r
            gain = np.where(disc, gain * rng.uniform(1.6, 1.9), gain)
        cx, cy = rng.uniform(60.0, 240.0), rng.uniform(180.0, 270.0)
        gain = gain * (1.0 + 0.6 * np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / (2 * 40.0**2)))
    elif light is Light.exposure_step:  # the exposure has just jumped: about half or double
        gain = gain * (rng.uniform(1.6, 1.9) if rng.random() < 0.5 else rng.uniform(0.4, 0.55))
    elif light is Light.dim_noise:
        gain = gain * rng.uniform(0.4, 0.45)
    elif light is Light.flicker:  # rows read over 20 ms: 100 or 120 Hz is 2 to 2.4 periods
        periods = 2.0 if rng.random() < 0.5 else 2.4
        depth = rng.uniform(0.3, 0.4)
        gain = 1.0 - depth * 0.5 * (
            1.0 + np.sin(2 * np.pi * periods * ys / size + rng.uniform(0, 7))
        )
    elif light is Light.uneven_floor:
        angle = rng.uniform(0.0, 2.0 * np.pi)
        ramp = ((xs - AXIS_X_PX) * np.cos(angle) + (ys - AXIS_X_PX) * np.sin(angle)) / size
        gain = 0.9 + rng.uniform(0.5, 0.7) * ramp
        for _ in range(2):
            cx, cy, r = rng.uniform(0.0, 300.0), rng.uniform(150.0, 300.0), rng.uniform(50, 90)
            pool = np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / (2 * r**2))
            gain = gain * (1.0 + (rng.choice([0.5, 1.5]) - 1.0) * pool)
    return gain


def _tape_glare(spec: FrameSpec, rng: np.random.Generator, alpha: np.ndarray) -> np.ndarray:
    """Lamps mirrored by the glossy tape: bright streaks along it, on the tape only."""
    if spec.light is not Light.tape_glare:
        return np.zeros_like(alpha)
    size = alpha.shape[0]
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float64)
    glare = np.zeros_like(alpha)
    for _ in range(int(rng.integers(1, 3))):
        cy = rng.uniform(ROI_Y_PX, ROI_Y_PX + ROI_HEIGHT_PX)
        cx = AXIS_X_PX + spec.offset_px + rng.uniform(-4.0, 4.0)
        rx, ry = rng.uniform(3.0, 6.0), rng.uniform(8.0, 16.0)
        glare += np.exp(-(((xs - cx) / rx) ** 2 + ((ys - cy) / ry) ** 2))
    return rng.uniform(0.7, 0.9) * 255.0 * np.clip(glare, 0.0, 1.0) * alpha


def _vignette(size: int) -> np.ndarray:
    """Fisheye light fall-off toward the corners."""
    ys, xs = np.mgrid[0:size, 0:size]
    r2 = ((xs - AXIS_X_PX) ** 2 + (ys - AXIS_X_PX) ** 2) / (AXIS_X_PX**2)
    return 1.0 - 0.18 * r2
