"""Pixel transforms of a BGR photo: colour casts, white balance, exposure, shading, glare, blur,
sensor noise. Exposure and glare act in linear light through the sRGB transfer function
(IEC 61966-2-1); white balance is grey-world (Buchsbaum 1980); the rest act on the stored values.

Every function takes a uint8 BGR image (H x W x 3) and returns a new one; the input is not changed.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

LINEAR_STEPS = 16384  # linear -> sRGB table size (about 0.1 grey level apart at the dark end)


@functools.lru_cache(maxsize=1)
def _srgb_to_linear_table() -> np.ndarray:
    """256 linear values (float32, 0..1) of the sRGB codes."""
    c = np.arange(256, dtype=np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return lin.astype(np.float32)


@functools.lru_cache(maxsize=1)
def _linear_to_srgb_table() -> np.ndarray:
    """LINEAR_STEPS sRGB codes (uint8) of linear values 0..1."""
    lin = np.linspace(0.0, 1.0, LINEAR_STEPS)
    c = np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1.0 / 2.4) - 0.055)
    return np.clip(np.round(c * 255.0), 0, 255).astype(np.uint8)


def to_linear(image_bgr: np.ndarray) -> np.ndarray:
    """Linear light (float32, 0..1) of an sRGB-coded uint8 image."""
    return _srgb_to_linear_table()[image_bgr]


def to_srgb(linear: np.ndarray) -> np.ndarray:
    """The uint8 sRGB image of linear light, clipped at 0 and 1 (a sensor saturates)."""
    idx = np.clip(linear * (LINEAR_STEPS - 1) + 0.5, 0, LINEAR_STEPS - 1).astype(np.uint16)
    return _linear_to_srgb_table()[idx]


def _apply_lut(image_bgr: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """The image through a 256-entry table, one table for all channels or one per channel."""
    table = np.asarray(lut, dtype=np.uint8).reshape(256, 1, -1)
    if table.shape[2] == 1:
        table = np.repeat(table, 3, axis=2)
    return cv2.LUT(image_bgr, table)


def channel_gains(image_bgr: np.ndarray, gains_bgr: tuple[float, float, float]) -> np.ndarray:
    """Each channel multiplied by its gain, clipped at 255 (a colour cast)."""
    codes = np.arange(256, dtype=np.float64)[:, None] * np.asarray(gains_bgr, dtype=np.float64)
    return _apply_lut(image_bgr, np.clip(np.round(codes), 0, 255))


def grey_world(image_bgr: np.ndarray) -> np.ndarray:
    """White balance by the grey-world rule: each channel scaled so its mean is the grey mean."""
    means = np.array(cv2.mean(image_bgr)[:3])
    target = float(means.mean())
    gains = tuple(float(target / max(m, 1e-6)) for m in means)
    return channel_gains(image_bgr, gains)  # type: ignore[arg-type]


def greyscale(image_bgr: np.ndarray) -> np.ndarray:
    """The luma image (ITU-R BT.601 weights, as cv2) in three equal channels."""
    grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)


def desaturate(image_bgr: np.ndarray, amount: float) -> np.ndarray:
    """Blend toward the luma image: amount 0 keeps the colour, 1 gives greyscale."""
    if not 0.0 <= amount <= 1.0:
        raise ValueError(f"desaturation amount {amount} is outside [0, 1]")
    return cv2.addWeighted(image_bgr, 1.0 - amount, greyscale(image_bgr), amount, 0.0)


def gamma_gain(image_bgr: np.ndarray, gamma: float, gain: float) -> np.ndarray:
    """out = 255 gain (in / 255) ** gamma: gamma > 1 darkens the mid-tones."""
    if gamma <= 0.0:
        raise ValueError(f"gamma {gamma} must be positive")
    codes = 255.0 * gain * (np.arange(256, dtype=np.float64) / 255.0) ** gamma
    return _apply_lut(image_bgr, np.clip(np.round(codes), 0, 255))


def exposure_ev(image_bgr: np.ndarray, ev: float) -> np.ndarray:
    """The photo taken ev stops brighter (negative: darker): linear light x 2**ev, clipped."""
    lin = _srgb_to_linear_table().astype(np.float64) * 2.0**ev
    return _apply_lut(image_bgr, to_srgb(lin.astype(np.float32)))


def exposure_map(image_bgr: np.ndarray, ev_map: np.ndarray) -> np.ndarray:
    """Per-pixel exposure change in stops (ev_map: H x W, any resolution, resized to the image)."""
    h, w = image_bgr.shape[:2]
    ev = cv2.resize(ev_map.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    lin = to_linear(image_bgr)
    lin *= np.exp2(ev)[..., None]
    return to_srgb(lin)


def shade(image_bgr: np.ndarray, gain_map: np.ndarray) -> np.ndarray:
    """Stored values multiplied by a per-pixel gain (H x W, any resolution): shadows are < 1."""
    h, w = image_bgr.shape[:2]
    gain = cv2.resize(gain_map.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    out = image_bgr.astype(np.float32)
    out *= gain[..., None]
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def add_light(image_bgr: np.ndarray, light_map: np.ndarray) -> np.ndarray:
    """Linear light added (H x W, any resolution; 1.0 saturates a black pixel): glare."""
    h, w = image_bgr.shape[:2]
    extra = cv2.resize(light_map.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    lin = to_linear(image_bgr)
    lin += extra[..., None]
    return to_srgb(lin)


def motion_blur(image_bgr: np.ndarray, length_px: float, angle_rad: float) -> np.ndarray:
    """A straight camera shake of length_px along angle_rad (a line kernel, anti-aliased)."""
    if length_px < 1.0:
        raise ValueError(f"motion blur length {length_px} px is under 1 px")
    size = int(np.ceil(length_px)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = (size - 1) / 2.0
    half = (length_px - 1.0) / 2.0
    dx, dy = np.cos(angle_rad) * half, np.sin(angle_rad) * half
    p0 = (int(round((c - dx) * 16)), int(round((c - dy) * 16)))
    p1 = (int(round((c + dx) * 16)), int(round((c + dy) * 16)))
    cv2.line(kernel, p0, p1, 1.0, 1, cv2.LINE_AA, 4)
    kernel /= kernel.sum()
    return cv2.filter2D(image_bgr, -1, kernel, borderType=cv2.BORDER_REFLECT)


def defocus(image_bgr: np.ndarray, radius_px: float) -> np.ndarray:
    """An out-of-focus lens: the image convolved with a disc of radius_px (anti-aliased)."""
    if radius_px < 0.5:
        raise ValueError(f"defocus radius {radius_px} px is under 0.5 px")
    size = 2 * int(np.ceil(radius_px)) + 1
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    cv2.circle(kernel, (c * 16, c * 16), int(round(radius_px * 16)), 1.0, -1, cv2.LINE_AA, 4)
    kernel /= kernel.sum()
    return cv2.filter2D(image_bgr, -1, kernel, borderType=cv2.BORDER_REFLECT)


def sensor_noise(
    image_bgr: np.ndarray, rng: np.random.Generator, read_sigma: float, shot_gain: float
) -> np.ndarray:
    """Gaussian read noise plus shot noise: sigma**2 = read_sigma**2 + shot_gain x value."""
    sigma_of_value = np.sqrt(read_sigma**2 + shot_gain * np.arange(256, dtype=np.float32))
    img = rng.standard_normal(image_bgr.shape, dtype=np.float32)
    img *= sigma_of_value[image_bgr]
    img += image_bgr
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


def jpeg_bytes(image_bgr: np.ndarray, quality: int, grey: bool = False) -> bytes:
    """JPEG of the image; grey: stored as a one-channel JPEG (of the first channel)."""
    img = image_bgr[..., 0] if grey else image_bgr
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError(f"JPEG encoding failed for an image of shape {image_bgr.shape}")
    return buf.tobytes()
