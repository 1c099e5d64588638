"""Robust fit of the known 2 x 5 marker layout to candidate points (hypotheses from three
neighbouring candidates, scored by inliers, refined by a homography - RANSAC-like, after
Fischler & Bolles 1981, with exhaustive local hypotheses instead of random draws)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from edge.vision.homography import project


def layout_mm(columns: int = 5, spacing_mm: float = 280.0) -> np.ndarray:
    """Cell-frame positions (2*columns, 2) of M0..M9: row y=0 then row y=spacing."""
    i = np.arange(columns, dtype=np.float64) * spacing_mm
    return np.concatenate([np.stack([i, 0 * i], 1), np.stack([i, 0 * i + spacing_mm], 1)])


@dataclass(frozen=True)
class LayoutFit:
    """Which candidate each marker is (-1: none), the image->cell homography and its residual."""

    assignment: np.ndarray  # (10,) candidate index or -1
    homography: np.ndarray  # (3, 3) cell mm -> image px
    residual_px: float  # RMS reprojection error of the assigned markers


def _hypotheses(pts: np.ndarray, columns: int, k: int) -> list[tuple[int, int, int, int]]:
    """(a, b, c, col): a is marker (col, row 0), b its +x neighbour, c its +y neighbour."""
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    out = []
    for a in range(len(pts)):
        near = [j for j in np.argsort(d[a])[1 : k + 1]]
        for b in near:
            ex = pts[b] - pts[a]
            if ex[0] <= abs(ex[1]):  # camera roughly upright: +x points right in the image
                continue
            for c in near:
                ey = pts[c] - pts[a]
                if c == b or ey[1] <= abs(ey[0]):  # +y points down in the image
                    continue
                ratio = float(np.linalg.norm(ex)) / max(float(np.linalg.norm(ey)), 1e-9)
                cos = ex @ ey / (np.linalg.norm(ex) * np.linalg.norm(ey))
                if 0.5 < ratio < 2.0 and abs(cos) < 0.6:
                    out += [(a, int(b), int(c), col) for col in range(columns - 1)]
    return out


def _match(pred: np.ndarray, pts: np.ndarray, tol_px: float) -> np.ndarray:
    """Nearest candidate for each predicted marker within tol_px (-1 if none), one-to-one."""
    d = np.linalg.norm(pred[:, None] - pts[None], axis=2)
    out = np.full(len(pred), -1)
    used: set[int] = set()
    for m in np.argsort(d.min(axis=1)):
        for j in np.argsort(d[m]):
            if d[m, j] > tol_px:
                break
            if j not in used:
                out[m] = j
                used.add(int(j))
                break
    return out


def _refine(model: np.ndarray, pts: np.ndarray, assign: np.ndarray, spacing_px: float):
    """Iterate homography fit and re-matching; returns (assignment, H, rms) or None."""
    for tol in (0.25, 0.12, 0.06):
        h = _fit_assigned(model, pts, assign)
        if h is None:
            return None
        assign = _match(project(h, model), pts, tol * spacing_px)
    h = _fit_assigned(model, pts, assign)
    if h is None:
        return None
    ok = assign >= 0
    err = np.linalg.norm(project(h, model[ok]) - pts[assign[ok]], axis=1)
    return assign, h, float(np.sqrt(np.mean(err**2)))


def _fit_assigned(model: np.ndarray, pts: np.ndarray, assign: np.ndarray) -> np.ndarray | None:
    """Least-squares homography model -> assigned points; None with fewer than 4 pairs."""
    ok = assign >= 0
    if ok.sum() < 4:
        return None
    h, _ = cv2.findHomography(model[ok], pts[assign[ok]], 0)
    return h


def fit_layout(
    pts: np.ndarray, columns: int = 5, spacing_mm: float = 280.0, neighbours: int = 6
) -> LayoutFit | None:
    """Best assignment of candidate points (N, 2) px to M0..M9, or None if nothing fits."""
    model = layout_mm(columns, spacing_mm)
    if len(pts) < 3:
        return None
    hyps = _hypotheses(pts, columns, neighbours)
    if not hyps:
        return None
    h_arr = np.array(hyps)
    a, b, c, col = (pts[h_arr[:, 0]], pts[h_arr[:, 1]], pts[h_arr[:, 2]], h_arr[:, 3])
    ex, ey = b - a, c - a
    origin = a - ex * col[:, None]  # image position of M0 under each hypothesis (affine)
    unit = model / spacing_mm
    pred = origin[:, None] + unit[None, :, :1] * ex[:, None] + unit[None, :, 1:] * ey[:, None]
    spacing_px = np.minimum(np.linalg.norm(ex, axis=1), np.linalg.norm(ey, axis=1))
    dist = np.linalg.norm(pred[:, :, None] - pts[None, None], axis=3).min(axis=2)
    inliers = (dist < 0.25 * spacing_px[:, None]).sum(axis=1)
    cost = inliers - np.minimum(dist / spacing_px[:, None], 0.25).sum(axis=1)
    best: tuple[int, float, LayoutFit] | None = None
    for idx in np.argsort(-cost)[:8]:
        assign = _match(pred[idx], pts, 0.25 * spacing_px[idx])
        res = _refine(model, pts, assign, float(spacing_px[idx]))
        if res is None:
            continue
        count = int((res[0] >= 0).sum())
        if best is None or (count, -res[2]) > (best[0], -best[1]):
            best = (count, res[2], LayoutFit(res[0], res[1], res[2]))
        if count == len(model):
            break  # every marker matched: the next hypotheses can only tie
    return None if best is None else best[2]
