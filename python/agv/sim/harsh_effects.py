"""The onboard camera's harsh-room effects, drawn into a frame or the lit floor texture.

Models: a lamp on AC mains swings at twice the mains frequency and a rolling shutter exposes row
after row, so the swing shows as horizontal bands (as analysed for CMOS sensors, e.g. Baker et al.,
"Removing Rolling Shutter Wobble", CVPR 2010, for the row timing); a glossy surface mirrors a
lamp where the reflected ray reaches the lens (the law of reflection on the floor plane).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from agv.sim.cameras import FisheyeCamera
from agv.sim.floor import FloorTexture
from agv.sim.kinematics import Pose
from agv.sim.lighting import ARM_SHADOW_MM, CameraLight, Cast

Lamps = tuple[tuple[float, float, float], ...]


def row_gains(light: CameraLight, height_px: int, time_s: float) -> np.ndarray:
    """Return each row's gain (float32, height) of the exposure step and the flicker at time_s."""
    gain = np.full(height_px, light.exposure_at(time_s), dtype=np.float64)
    if light.flicker_depth > 0:
        rows_s = time_s + np.arange(height_px, dtype=np.float64) * light.row_time_s
        gain *= 1.0 + light.flicker_depth * np.cos(2.0 * math.pi * light.flicker_hz * rows_s)
    return gain.astype(np.float32)


def arm_shadow(camera: FisheyeCamera, gain: float) -> np.ndarray:
    """Return the gain of the arm's shadow per pixel (float32, H x W; all 1 without it): the
    robot-frame outline densified, so that its sides bend with the fisheye as they should."""
    h, w = camera.height, camera.width
    out = np.ones((h, w), dtype=np.float32)
    if gain >= 1.0:
        return out
    ring = np.array((*ARM_SHADOW_MM, ARM_SHADOW_MM[0]), dtype=np.float64)
    steps = np.linspace(0.0, 1.0, 24, endpoint=False)[:, None]
    dense = np.vstack([a + (b - a) * steps for a, b in zip(ring[:-1], ring[1:], strict=True)])
    px = camera.project(dense)
    mask = np.zeros((h, w), dtype=np.float32)
    cv2.fillPoly(mask, [np.round(px * 16).astype(np.int32)], 1.0, cv2.LINE_AA, shift=4)
    return out - (1.0 - gain) * mask


def apply_cast(bgra: np.ndarray, cast: Cast, texture: FloorTexture) -> None:
    """Multiply a hard-edged cast into the colour channels of its bounding box (in place)."""
    pts = texture.to_px(np.array(cast.outline_mm, dtype=np.float64))
    blur_px = max(cast.penumbra_mm * texture.px_per_mm, 0.5)
    pad = int(3 * blur_px) + 2
    h, w = bgra.shape[:2]
    x0, y0 = max(0, int(pts[:, 0].min()) - pad), max(0, int(pts[:, 1].min()) - pad)
    x1, y1 = min(w, int(pts[:, 0].max()) + pad + 1), min(h, int(pts[:, 1].max()) + pad + 1)
    if x0 >= x1 or y0 >= y1:
        return
    mask = np.zeros((y1 - y0, x1 - x0), dtype=np.float32)
    local = np.round((pts - (x0, y0)) * 16).astype(np.int32)
    cv2.fillPoly(mask, [local], 1.0, cv2.LINE_AA, shift=4)
    cv2.GaussianBlur(mask, (0, 0), blur_px, dst=mask)
    gain = 1.0 + (cast.gain - 1.0) * mask
    region = bgra[y0:y1, x0:x1, :3].astype(np.float32) * gain[..., None]
    bgra[y0:y1, x0:x1, :3] = np.clip(region, 0, 255).astype(np.uint8)


def gaussian_patch(sigma_px: tuple[float, float], peak: float) -> np.ndarray:
    """Return an elliptic Gaussian spot (float32; sigma across, along) peaking at 255 x peak."""
    su, sv = sigma_px
    hu, hv = int(3 * su), int(3 * sv)
    u = np.arange(-hu, hu + 1, dtype=np.float32)
    v = np.arange(-hv, hv + 1, dtype=np.float32)
    g = np.exp(-(u[None, :] ** 2) / (2 * su * su) - (v[:, None] ** 2) / (2 * sv * sv))
    return (255.0 * max(peak, 0.0) * g).astype(np.float32)


def mirror_points(
    camera: FisheyeCamera, pose: Pose, lamps_mm: Lamps, margin_mm: float = 0.0
) -> np.ndarray:
    """Return the pixels (N x 2) where the floor mirrors the lamps into the lens (those at
    least margin_mm ahead of it only)."""
    cam_h = camera.mount_mm[2]
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    cx = pose.x_mm + camera.mount_mm[0] * c
    cy = pose.y_mm + camera.mount_mm[0] * s
    lamps = np.array(lamps_mm, dtype=np.float64).reshape(-1, 3)
    t = cam_h / (cam_h + lamps[:, 2])
    px = cx + (lamps[:, 0] - cx) * t - pose.x_mm
    py = cy + (lamps[:, 1] - cy) * t - pose.y_mm
    robot = np.stack([px * c + py * s, px * s - py * c], axis=1)  # cell -> robot frame
    ahead = robot[:, 0] > camera.mount_mm[0] + margin_mm
    if not ahead.any():
        return np.zeros((0, 2))
    return camera.project(robot[ahead])


def add_glossy(img: np.ndarray, gloss: np.ndarray, patch: np.ndarray, u: int, v: int) -> None:
    """Add the patch centred at (u, v), weighted by the gloss (0..255) under it (in place)."""
    half_v, half_u = patch.shape[0] // 2, patch.shape[1] // 2
    h, w = img.shape[:2]
    u0, v0 = max(0, u - half_u), max(0, v - half_v)
    u1, v1 = min(w, u + half_u + 1), min(h, v + half_v + 1)
    if u0 >= u1 or v0 >= v1:
        return
    part = patch[v0 - v + half_v : v1 - v + half_v, u0 - u + half_u : u1 - u + half_u]
    shine = (part * (gloss[v0:v1, u0:u1] * np.float32(1.0 / 255.0))).astype(np.uint8)
    img[v0:v1, u0:u1] = cv2.add(img[v0:v1, u0:u1], cv2.merge([shine, shine, shine]))
