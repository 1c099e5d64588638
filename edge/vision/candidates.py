"""Marker candidates from heatmap blobs (connected components above a
threshold: blobs -> candidates)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Candidate:
    """A heatmap blob: centre and equivalent radius in full-resolution px, and its peak score."""

    u_px: float
    v_px: float
    radius_px: float
    score: float


def heatmap_candidates(
    heat: np.ndarray,
    scale: float,
    threshold: float = 0.5,
    max_count: int = 40,
    min_area_px: int = 3,
) -> list[Candidate]:
    """Blobs of `heat` (at `scale` reduced px per full px) as full-resolution candidates."""
    mask = (heat >= threshold).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = []
    for i in range(1, n):
        x, y, bw, bh, area = (int(v) for v in stats[i])
        if area < min_area_px:
            continue
        win = heat[y : y + bh, x : x + bw] * (labels[y : y + bh, x : x + bw] == i)
        total = float(win.sum())
        yy, xx = np.mgrid[y : y + bh, x : x + bw]
        # +0.5: pixel centres; reduced px -> full px
        u = (float((win * xx).sum()) / total + 0.5) / scale - 0.5
        v = (float((win * yy).sum()) / total + 0.5) / scale - 0.5
        out.append(Candidate(u, v, float(np.sqrt(area / np.pi)) / scale, float(win.max())))
    out.sort(key=lambda c: c.score * c.radius_px, reverse=True)
    return out[:max_count]
