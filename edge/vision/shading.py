"""Smooth estimate of a surface's grey level from the pixels known to show it: normalized
convolution (Knutsson & Westin 1993), fine where those pixels are close, coarser where they are
far (the middle of a large drop area), so the estimate covers the whole image."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

BLUR_SIGMA_PX = 1.5  # each scale is a Gaussian of this sigma on an image reduced to that scale
MIN_SUPPORT = 0.1  # below this local fraction of known pixels, the next coarser scale takes over


def _blur_at(image: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian blur of sigma_px (every channel), done on a reduced copy for large sigmas."""
    h, w = image.shape[:2]
    factor = max(1.0, sigma_px / BLUR_SIGMA_PX)
    small_w, small_h = max(2, round(w / factor)), max(2, round(h / factor))
    reduced = (small_w, small_h) != (w, h)
    small = (
        cv2.resize(image, (small_w, small_h), interpolation=cv2.INTER_AREA) if reduced else image
    )
    sigma = sigma_px * small_w / w
    k = 2 * int(np.ceil(3 * sigma)) + 1
    blurred = cv2.GaussianBlur(small, (k, k), sigma, borderType=cv2.BORDER_REPLICATE)
    if not reduced:
        return np.asarray(blurred)
    return np.asarray(cv2.resize(blurred, (w, h), interpolation=cv2.INTER_LINEAR))


def _blur_planes(planes: list[np.ndarray], sigma_px: float) -> list[np.ndarray]:
    """The planes blurred together, four channels at a time (what cv2 blurs in one pass)."""
    out: list[np.ndarray] = []
    for i in range(0, len(planes), 4):
        group = planes[i : i + 4]
        blurred = _blur_at(cv2.merge(group) if len(group) > 1 else group[0], sigma_px)
        out.extend(cv2.split(blurred) if len(group) > 1 else [blurred])
    return out


def masked_smooth(
    values: np.ndarray, known: Sequence[np.ndarray], sigmas_px: Sequence[float]
) -> list[np.ndarray | None]:
    """For each mask of known pixels, the weighted average of their values around each pixel, at
    the finest of the scales (sigmas, rising) with enough support; None for an empty mask."""
    if not sigmas_px or not known:
        raise ValueError(f"masked_smooth needs scales and masks, got {sigmas_px!r}, {len(known)}")
    v = values.astype(np.float32)
    weights = [m.astype(np.float32) for m in known]
    planes = [v * w for w in weights] + weights
    k = len(known)
    estimate: list[np.ndarray] = []
    support: list[np.ndarray] = []
    for sigma in sigmas_px:
        blurred = _blur_planes(planes, sigma)
        for j in range(k):
            den = blurred[k + j]
            here = blurred[j] / np.maximum(den, 1e-6)
            if len(estimate) < k:
                estimate.append(here)
                support.append(den)
                continue
            keep = np.clip(support[j] / MIN_SUPPORT, 0.0, 1.0)
            estimate[j] = keep * estimate[j] + (1.0 - keep) * here
            support[j] = np.maximum(support[j], den)
    out: list[np.ndarray | None] = []
    for j, mask in enumerate(known):
        if not mask.any():
            out.append(None)
            continue
        mean = float(v[mask > 0].mean())  # where even the coarsest scale is out of reach
        keep = np.clip(support[j] / MIN_SUPPORT, 0.0, 1.0)
        out.append(keep * estimate[j] + (1.0 - keep) * mean)
    return out
