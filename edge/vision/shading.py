"""Smooth estimate of a surface's grey level from the pixels known to show it: normalized
convolution (Knutsson & Westin 1993) at a few scales, each on an image reduced to it, combined
from coarse to fine (a pull-push fill): the finest scale wherever it has enough known pixels
around, coarser ones where they are far (the middle of a large drop area)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

BLUR_SIGMA_PX = 1.5  # each scale is a Gaussian of this sigma on an image reduced to that scale
MIN_SUPPORT = 0.1  # below this local fraction of known pixels, the next coarser scale takes over


def _reduced_size(shape: tuple[int, ...], sigma_px: float) -> tuple[int, int]:
    """(width, height) of the image reduced so that sigma_px becomes BLUR_SIGMA_PX."""
    factor = max(1.0, sigma_px / BLUR_SIGMA_PX)
    return max(2, round(shape[1] / factor)), max(2, round(shape[0] / factor))


def _normalized(planes: np.ndarray, k: int, size: tuple[int, int], sigma: float):
    """Per mask, the weighted mean and the support (local share of known pixels) at one scale,
    on an image of the given size; planes hold k value x weight channels then k weights."""
    small = cv2.resize(planes, size, interpolation=cv2.INTER_AREA)
    ksize = 2 * int(np.ceil(3 * sigma)) + 1
    blurred = cv2.GaussianBlur(small, (ksize, ksize), sigma, borderType=cv2.BORDER_REPLICATE)
    blurred = blurred.reshape(size[1], size[0], 2 * k)
    den = blurred[..., k:]
    return blurred[..., :k] / np.maximum(den, 1e-6), den


def masked_smooth(
    values: np.ndarray, known: Sequence[np.ndarray], sigmas_px: Sequence[float]
) -> list[np.ndarray | None]:
    """For each mask of known pixels (at most two), the weighted average of their values around
    each pixel, at the finest of the scales (sigmas in px, rising) with enough support, at the
    input's size; None for an empty mask."""
    if not sigmas_px or not 1 <= len(known) <= 2:
        raise ValueError(
            f"masked_smooth needs scales and 1-2 masks, got {sigmas_px!r}, {len(known)}"
        )
    h, w = values.shape
    k = len(known)
    v = values.astype(np.float32)
    weights = [m.astype(np.float32) for m in known]
    planes = cv2.merge([v * wt for wt in weights] + weights)  # cv2 blurs up to 4 channels at once
    means = [float(v[m > 0].mean()) if m.any() else 0.0 for m in known]
    estimate = np.array(means, np.float32).reshape(1, 1, k)  # beyond the coarsest scale's reach
    for sigma_px in sorted(sigmas_px, reverse=True):
        size = _reduced_size(values.shape, sigma_px)
        here, support = _normalized(planes, k, size, sigma_px * size[0] / w)
        coarser = cv2.resize(estimate, size, interpolation=cv2.INTER_LINEAR).reshape(here.shape)
        keep = np.clip(support / MIN_SUPPORT, 0.0, 1.0)
        estimate = keep * here + (1.0 - keep) * coarser
    full = cv2.resize(estimate, (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w, k)
    return [full[..., j] if known[j].any() else None for j in range(k)]
