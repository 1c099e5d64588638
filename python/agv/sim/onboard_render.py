"""Onboard fisheye camera rendering: per-pixel floor rays computed once, cv2.remap per frame.

Method: ray casting onto the floor plane; far rows sample a Gaussian pyramid
of the texture, as in mip-mapping (L. Williams, "Pyramidal Parametrics", SIGGRAPH 1983).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from agv.sim.cameras import FisheyeCamera
from agv.sim.config import OnboardEffects
from agv.sim.floor import FloorTexture
from agv.sim.harsh_effects import (
    add_glossy,
    apply_cast,
    arm_shadow,
    gaussian_patch,
    mirror_points,
    row_gains,
)
from agv.sim.kinematics import Pose
from agv.sim.lighting import CameraLight, Lighting
from agv.sim.robot_body import fill_polygons, onboard_polygons

LIGHT_STEP_MM = 16.0

FAR_AWAY_MM = 1.0e6
NOISE_BANK = 8
GLARE_SIGMA_PX = 9.0
MIP_LEVELS = 3
MIP_TEXELS = 2.5  # texels per pixel above which the next coarser level is used
GLOSS_GREY = 70.0  # texels darker than this are glossy (tape, marker black): alpha = gloss
TAPE_GLARE_SIGMA_PX = (9.0, 16.0)  # across and along the view: a lamp's streak on the tape


class OnboardRenderer:
    """Renders 300 x 300 frames of the floor texture seen by the robot's fisheye camera."""

    def __init__(
        self,
        camera: FisheyeCamera,
        texture: FloorTexture,
        effects: OnboardEffects,
        lights_mm: tuple[tuple[float, float, float], ...],
        seed: int,
        camera_light: CameraLight | None = None,
        pyramid: list[np.ndarray] | None = None,
    ) -> None:
        """Texture: BGRA, floor light already applied, alpha the gloss (see lit_floor);
        pyramid: its mip levels when already built (floor_pyramid), shared between cameras."""
        self.camera = camera
        self.texture = texture
        self.effects = effects
        self.lights_mm = lights_mm
        self.harsh = camera_light or CameraLight()
        pts, floor = camera.floor_points()
        pts[~floor] = FAR_AWAY_MM
        rows = np.flatnonzero(floor.any(axis=1))
        self.first_floor_row = int(rows[0]) if len(rows) else camera.height
        self.floor_pts = pts.astype(np.float32)
        self.is_floor = floor
        # Rows above the horizon are plain background; farther rows sample coarser mip levels
        # (less aliasing, fewer cache misses).
        self.bands = _mip_bands(self.floor_pts, self.first_floor_row, texture.px_per_mm)
        self.band_pts = [np.ascontiguousarray(self.floor_pts[r0:r1]) for _, r0, r1 in self.bands]
        self.pyramid = pyramid or floor_pyramid(texture.image_bgr)
        self.gain_f32 = self._vignette() * arm_shadow(camera, self.harsh.arm_shadow_gain)
        self.gain_u8 = cv2.merge([np.clip(self.gain_f32 * 128.0, 0, 255).astype(np.uint8)] * 3)
        rng = np.random.default_rng(seed)
        self.noise = [
            np.clip(
                128 + 16 * rng.standard_normal((camera.height, camera.width, 3)), 0, 255
            ).astype(np.uint8)
            for _ in range(NOISE_BANK)
        ]
        self.glare_patch = self._glare_patch()
        self.tape_glare_patch = gaussian_patch(TAPE_GLARE_SIGMA_PX, self.harsh.tape_glare)
        self.gloss: np.ndarray | None = None  # the last view's gloss (alpha), for tape glare
        self.frame_index = 0

    def render(
        self,
        pose: Pose,
        speed_mm_s: float = 0.0,
        yaw_rate_rad_s: float = 0.0,
        time_s: float = 0.0,
        others: Sequence[Pose] = (),
    ) -> np.ndarray:
        """Return a BGR frame (H x W x 3 uint8) at the pose and time, blurred by the motion;
        the other robots (their poses) stand on the floor."""
        fx = self.effects
        img = self._view(pose)
        if others:
            fill_polygons(img, onboard_polygons(self.camera, pose, others), self.gloss)
        if fx.motion_blur:
            self._blur(img, speed_mm_s, yaw_rate_rad_s)
        self._shade(img, time_s)
        self._glare(img, pose)
        self._tape_glare(img, pose)
        sigma = fx.noise_sigma if self.harsh.noise_sigma is None else self.harsh.noise_sigma
        if sigma > 0:
            beta = sigma / 16.0
            noise = self.noise[self.frame_index % NOISE_BANK]
            cv2.addWeighted(img, 1.0, noise, beta, -128.0 * beta, dst=img)
        self.frame_index += 1
        return img

    def texture_changed(self) -> None:
        """Rebuild the mip levels after the floor texture was drawn on."""
        self.pyramid = floor_pyramid(self.texture.image_bgr)

    def set_texture(self, texture: FloorTexture, pyramid: list[np.ndarray] | None = None) -> None:
        """Look at another floor texture of the same size (its mip levels when already built)."""
        self.texture = texture
        self.pyramid = pyramid or floor_pyramid(texture.image_bgr)

    def _affine(self, pose: Pose, scale: float) -> np.ndarray:
        """Return the 2 x 3 map robot-frame floor mm -> texture px (times scale)."""
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        ppm = self.texture.px_per_mm * scale
        return np.array(
            [
                [c * ppm, s * ppm, (pose.x_mm - self.texture.x0_mm) * ppm],
                [s * ppm, -c * ppm, (pose.y_mm - self.texture.y0_mm) * ppm],
            ]
        )

    def _view(self, pose: Pose) -> np.ndarray:
        """Return the plain remapped floor at a pose (dark beyond the board and the horizon)."""
        frame = np.empty((self.camera.height, self.camera.width, 3), dtype=np.uint8)
        frame[: self.first_floor_row] = self.effects.horizon_bgr
        border = (*self.effects.horizon_bgr, 0)
        gloss = None
        pyramid = self.pyramid  # one texture for the whole frame, when another is set meanwhile
        if self.harsh.tape_glare > 0 and self.harsh.lamps_mm:
            gloss = np.zeros((self.camera.height, self.camera.width), dtype=np.uint8)
        for (level, r0, r1), pts in zip(self.bands, self.band_pts, strict=True):
            maps = cv2.transform(pts, self._affine(pose, 0.5**level))
            map1, map2 = cv2.convertMaps(maps, None, cv2.CV_16SC2)  # type: ignore[call-overload]
            bgra = cv2.remap(
                pyramid[level],
                map1,
                map2,
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=border,
            )
            cv2.cvtColor(bgra, cv2.COLOR_BGRA2BGR, dst=frame[r0:r1])
            if gloss is not None:
                gloss[r0:r1] = bgra[..., 3]
        self.gloss = gloss
        return frame

    def _shade(self, img: np.ndarray, time_s: float) -> None:
        """Apply exposure, vignette and the arm's shadow, and the exposure step and the
        rolling shutter's flicker bands in force at time_s (in place); the floor's own light is
        in the texture."""
        harsh = self.harsh
        if harsh.flicker_depth <= 0 and not harsh.exposure_steps:
            cv2.multiply(img, self.gain_u8, dst=img, scale=1.0 / 128.0)
            return
        rows = row_gains(harsh, self.camera.height, time_s) * np.float32(128.0)
        g = np.clip(self.gain_f32 * rows[:, None], 0, 255).astype(np.uint8)
        cv2.multiply(img, cv2.merge([g, g, g]), dst=img, scale=1.0 / 128.0)

    def _tape_glare(self, img: np.ndarray, pose: Pose) -> None:
        """Add the lamps' reflections on the glossy tape (in place): bright only where the view
        shows gloss (the tape's and the markers' black) and a lamp's mirror image falls."""
        if self.gloss is None:
            return
        for u, v in mirror_points(self.camera, pose, self.harsh.lamps_mm, 5.0):
            add_glossy(img, self.gloss, self.tape_glare_patch, int(round(u)), int(round(v)))

    def _glare(self, img: np.ndarray, pose: Pose) -> None:
        """Add the specular reflections of the ceiling lights (in place)."""
        if self.effects.glare <= 0 or not self.lights_mm:
            return
        for u, v in mirror_points(self.camera, pose, self.lights_mm):
            self._add_patch(img, int(round(u)), int(round(v)))

    def _add_patch(self, img: np.ndarray, u: int, v: int) -> None:
        """Add the glare patch centred at (u, v), clipped to the image."""
        half = self.glare_patch.shape[0] // 2
        h, w = img.shape[:2]
        u0, v0, u1, v1 = (
            max(0, u - half),
            max(0, v - half),
            min(w, u + half + 1),
            min(h, v + half + 1),
        )
        if u0 >= u1 or v0 >= v1:
            return
        patch = self.glare_patch[v0 - v + half : v1 - v + half, u0 - u + half : u1 - u + half]
        img[v0:v1, u0:u1] = cv2.add(img[v0:v1, u0:u1], patch)

    def _blur(self, img: np.ndarray, speed_mm_s: float, yaw_rate_rad_s: float) -> None:
        """Smear the frame over the exposure: driving streaks vertically, turning horizontally."""
        near_px_per_mm = 1.0  # image scale of the floor just ahead of the robot
        exposure_s = self.harsh.exposure_time_s or self.effects.exposure_time_s
        ky = int(round(abs(speed_mm_s) * near_px_per_mm * exposure_s))
        kx = int(round(abs(yaw_rate_rad_s) * self.camera.focal_px * exposure_s))
        if kx > 1 or ky > 1:
            cv2.blur(img, (max(1, kx), max(1, ky)), dst=img)

    def _vignette(self) -> np.ndarray:
        """Return exposure x vignette per pixel (float32, H x W)."""
        h, w = self.camera.height, self.camera.width
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((u - (w - 1) / 2) ** 2 + (v - (h - 1) / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        return (self.effects.exposure * (1.0 - self.effects.vignette * r2)).astype(np.float32)

    def _glare_patch(self) -> np.ndarray:
        """Return a Gaussian glare spot (uint8, 3 channels)."""
        half = int(3 * GLARE_SIGMA_PX)
        a = np.arange(-half, half + 1, dtype=np.float32)
        g = np.exp(-(a[None, :] ** 2 + a[:, None] ** 2) / (2 * GLARE_SIGMA_PX**2))
        spot = np.clip(255.0 * self.effects.glare * g, 0, 255).astype(np.uint8)
        return cv2.merge([spot, spot, spot])


def lit_floor(texture: FloorTexture, light: Lighting, unevenness: float = 1.0) -> FloorTexture:
    """Return a BGRA copy of the texture with the floor's light multiplied in (the hard-edged
    casts at full resolution) and its gloss in alpha (255 on the tape's and markers' black).

    `unevenness` scales the smooth light's departure from flat (0: flat, 1: as the Lighting says).
    """
    h, w = texture.image_bgr.shape[:2]
    step = LIGHT_STEP_MM * texture.px_per_mm
    ws, hs = int(w / step) + 2, int(h / step) + 2
    v, u = np.mgrid[0:hs, 0:ws].astype(np.float64)
    pts = np.stack([texture.x0_mm + u * LIGHT_STEP_MM, texture.y0_mm + v * LIGHT_STEP_MM], axis=-1)
    relative = light.floor_gain(pts) / max(light.exposure, 1e-6)
    small = np.clip((1.0 + (relative - 1.0) * unevenness) * 128.0, 0, 255)
    grid = cv2.resize(
        small.astype(np.uint8), (int(ws * step), int(hs * step)), interpolation=cv2.INTER_LINEAR
    )
    gain = cv2.cvtColor(np.ascontiguousarray(grid[:h, :w]), cv2.COLOR_GRAY2BGRA)
    bgra = cv2.cvtColor(texture.image_bgr, cv2.COLOR_BGR2BGRA)
    grey = cv2.cvtColor(texture.image_bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
    bgra[..., 3] = np.clip((GLOSS_GREY - grey) * (255.0 / 40.0), 0, 255).astype(np.uint8)
    gain[..., 3] = 128
    cv2.multiply(bgra, gain, dst=bgra, scale=1.0 / 128.0)
    for cast in light.casts:
        apply_cast(bgra, cast, texture)
    return FloorTexture(bgra, texture.x0_mm, texture.y0_mm, texture.px_per_mm)


def floor_pyramid(image: np.ndarray) -> list[np.ndarray]:
    """Return the texture and its Gaussian pyramid levels (level k pixel i at level-0 2^k i)."""
    levels = [image]
    for _ in range(MIP_LEVELS - 1):
        levels.append(cv2.pyrDown(levels[-1]))
    return levels


def _mip_bands(pts: np.ndarray, first_row: int, px_per_mm: float) -> list[tuple[int, int, int]]:
    """Return (level, first row, end row) bands: a coarser level where a pixel spans more texels."""
    h, w = pts.shape[:2]
    c = w // 2
    levels = []
    for r in range(first_row, h):
        down = pts[min(r + 1, h - 1), c] - pts[max(r - 1, 0), c]
        side = pts[r, c + 1] - pts[r, c - 1]
        texels = 0.5 * max(float(np.hypot(*down)), float(np.hypot(*side))) * px_per_mm
        levels.append(0 if texels < MIP_TEXELS else (1 if texels < 2 * MIP_TEXELS else 2))
    bands: list[tuple[int, int, int]] = []
    for i, level in enumerate(levels):
        row = first_row + i
        if bands and bands[-1][0] == level:
            bands[-1] = (level, bands[-1][1], row + 1)
        else:
            bands.append((int(level), row, row + 1))
    return bands
