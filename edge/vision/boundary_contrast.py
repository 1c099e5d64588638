"""Threshold selection by the mean contrast of the boundary a threshold draws (Kohler 1981, "A
segmentation system based on thresholding", CGIP 15), on log grey levels so that the light's gain
cancels: a sharp paper edge keeps its contrast in a shadow, a shadow's soft edge has almost none."""

from __future__ import annotations

import numpy as np


def neighbour_pairs(
    log_grey: np.ndarray, valid: np.ndarray, min_span: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and higher value of the 4-neighbour pairs whose two pixels are both valid and whose
    values differ by more than min_span."""
    lows, highs = [], []
    for a, b, va, vb in (
        (log_grey[:, :-1], log_grey[:, 1:], valid[:, :-1], valid[:, 1:]),
        (log_grey[:-1, :], log_grey[1:, :], valid[:-1, :], valid[1:, :]),
    ):
        keep = va & vb
        keep &= np.abs(a - b) > min_span
        a_kept, b_kept = a[keep], b[keep]
        lows.append(np.minimum(a_kept, b_kept))
        highs.append(np.maximum(a_kept, b_kept))
    return np.concatenate(lows).astype(np.float64), np.concatenate(highs).astype(np.float64)


def _ranges(start: np.ndarray, stop: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Sum over items of weight x [start <= j < stop] at each level index j (0..n-1)."""
    d = np.bincount(np.minimum(start, n), weights=weights, minlength=n + 1)
    d -= np.bincount(np.minimum(stop, n), weights=weights, minlength=n + 1)
    return np.cumsum(d)[:n]


def boundary_contrast(
    log_grey: np.ndarray, valid: np.ndarray, levels: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Mean contrast min(t - low, high - t) of the pairs a threshold t cuts (low < t <= high), and
    their count, at each of the evenly spaced levels (log grey units). Pairs that differ by less
    than one level step are left out: they cut at most one level, with next to no contrast."""
    if len(levels) < 2 or not levels[1] > levels[0]:
        raise ValueError(f"levels must rise evenly, got {levels[:3]}...")
    n, step = len(levels), float(levels[1] - levels[0])
    low, high = neighbour_pairs(log_grey, valid, step)

    def first_above(v: np.ndarray) -> np.ndarray:  # index of the first level above v, >= 0
        return np.maximum(np.floor((v - levels[0]) / step).astype(np.int64) + 1, 0)

    a, b, c = first_above(low), first_above((low + high) / 2), first_above(high)
    ones = np.ones_like(low)
    # rising half (low < t <= middle): t - low; falling half (middle < t <= high): high - t
    rising, falling = _ranges(a, b, ones, n), _ranges(b, c, ones, n)
    total = levels * rising - _ranges(a, b, low, n) + _ranges(b, c, high, n) - levels * falling
    count = rising + falling
    return np.where(count > 0, total / np.maximum(count, 1.0), 0.0), count
