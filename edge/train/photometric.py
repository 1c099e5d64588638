"""Photometric augmentation of a training image over the range real cameras and rooms give
(domain randomisation, as in Tobin et al. 2017): uneven light, shadow bands and blobs, glare,
white balance and colour casts, exposure with clipping, gamma, blur, sensor noise, JPEG."""

from __future__ import annotations

import cv2
import numpy as np

GAIN_RANGE = (0.5, 2.0)  # per channel: white balance and colour casts
EV_RANGE = (-2.0, 1.5)  # exposure in stops, clipped at full scale
GAMMA_RANGE = (0.5, 2.2)
SHADOW_DARKENING = (0.2, 0.55)


def photometric(img_rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The RGB uint8 image (S, S, 3) under random light and camera settings (RGB uint8)."""
    f = img_rgb.astype(np.float32) * np.float32(1.0 / 255.0)
    f = f * _light_field(img_rgb.shape[0], rng)[..., None]
    f = f * rng.uniform(*GAIN_RANGE, 3).astype(np.float32)
    f = f * np.float32(2.0 ** rng.uniform(*EV_RANGE))
    if rng.random() < 0.3:
        f = f + _glare(img_rgb.shape[0], rng)[..., None]
    gamma = np.exp(rng.uniform(np.log(GAMMA_RANGE[0]), np.log(GAMMA_RANGE[1])))
    f = np.clip(f, 0, 1) ** np.float32(gamma)
    if rng.random() < 0.3:
        f = cv2.GaussianBlur(f, (0, 0), rng.uniform(0.5, 1.5))
    f = f + rng.normal(0, rng.uniform(0.0, 0.05), f.shape).astype(np.float32)
    out = (np.clip(f, 0, 1) * 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(25, 96))])
    decoded = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if ok else None
    return out if decoded is None else np.asarray(decoded)


def _light_field(size: int, rng: np.random.Generator) -> np.ndarray:
    """Gain (S, S): a linear gradient times 0-2 soft shadows (bands or blobs)."""
    g = np.linspace(-1, 1, size, dtype=np.float32)
    gx, gy = rng.uniform(-0.4, 0.4, 2)
    light = 1 + gx * g[None, :] + gy * g[:, None]
    for _ in range(int(rng.integers(0, 3))):
        shadow = _band(size, rng) if rng.random() < 0.5 else _blob(size, rng)
        shadow = cv2.GaussianBlur(shadow, (0, 0), rng.uniform(0.5, 6))
        light = light * (1 - rng.uniform(*SHADOW_DARKENING) * shadow)
    return light.astype(np.float32)


def _band(size: int, rng: np.random.Generator) -> np.ndarray:
    """A straight band of 10-200 px at a random angle (1 inside)."""
    p = rng.uniform(0, size, 2)
    angle = rng.uniform(0, np.pi)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    d = (xx - p[0]) * np.cos(angle) + (yy - p[1]) * np.sin(angle)
    return ((d > 0) & (d < rng.uniform(10, 200))).astype(np.float32)


def _blob(size: int, rng: np.random.Generator) -> np.ndarray:
    """An irregular polygon of 10-90 px radius (1 inside)."""
    out = np.zeros((size, size), np.float32)
    c = rng.uniform(0, size, 2)
    k = int(rng.integers(4, 9))
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    r = rng.uniform(10, 90, k)
    pts = c + np.stack([np.cos(a), np.sin(a)], 1) * r[:, None]
    cv2.fillPoly(out, [pts.astype(np.int32)], 1.0)
    return out


def _glare(size: int, rng: np.random.Generator) -> np.ndarray:
    """An additive bright spot (S, S), Gaussian, 8-60 px sigma."""
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    c = rng.uniform(0, size, 2)
    r = rng.uniform(8, 60)
    spot = np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / (2 * r * r))
    return (rng.uniform(0.2, 0.7) * spot).astype(np.float32)
