"""Sub-pixel marker centre: the saddle where the quadrants meet (cv2.cornerSubPix, after
Foerstner's corner operator), then polished by the marker's point symmetry (Gauss-Newton on
I(c + d) - I(c - d), as in symmetry-based centre estimators), checked by the ring's pattern."""

from __future__ import annotations

import cv2
import numpy as np

MIN_RING_MEAN_DEVIATION = 12.0  # gray levels; a dim marker still has about 40, wood grain < 8
CORNER_WINDOW_RADII = 0.35  # corner_in_window's half-window, x the marker radius
MIN_CORNER_RATIO = 0.2  # its structure tensor's eigenvalue ratio: a corner ~0.3-1, an edge ~0
_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.01)


def refine_saddle(
    gray: np.ndarray, u_px: float, v_px: float, radius_px: float
) -> tuple[float, float, float] | None:
    """Refined (u, v) and a saddle score in [0, 1], or None if no saddle is near (u, v)."""
    best = _refine(gray, u_px, v_px, radius_px, 0.55)
    if best is None or best[2] < 0.5:  # a blob radius inflated by dark surroundings: look closer
        closer = _refine(gray, u_px, v_px, radius_px, 0.35)
        if closer is not None and (best is None or closer[2] > best[2]):
            best = closer
    return best


def refine_in_window(
    image: np.ndarray, u_px: float, v_px: float, radius_px: float
) -> tuple[float, float, float] | None:
    """refine_saddle on a grey copy of only the window around (u, v) of a BGR or grey image."""
    half = int(2 * np.clip(radius_px * 0.55, 3, 40) + 8)  # the search's reach, and its ring
    h, w = image.shape[:2]
    x0, y0 = max(0, int(u_px) - half), max(0, int(v_px) - half)
    x1, y1 = min(w, int(u_px) + half + 1), min(h, int(v_px) + half + 1)
    crop = image[y0:y1, x0:x1]
    gray = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) if crop.ndim == 3 else crop
    found = refine_saddle(gray, u_px - x0, v_px - y0, radius_px)
    return None if found is None else (found[0] + x0, found[1] + y0, found[2])


def corner_in_window(
    image: np.ndarray, u_px: float, v_px: float, radius_px: float
) -> tuple[float, float] | None:
    """Where the quadrants meet near (u, v) by cv2.cornerSubPix alone, in a window of
    CORNER_WINDOW_RADII x radius (a partly covered marker's centre, which the symmetric polish
    would pull toward the uncovered side), or None without a corner there (a flat patch, or
    an edge along which the point slides off)."""
    half = int(np.clip(radius_px * CORNER_WINDOW_RADII, 3, 40))
    pad = 2 * half + 2
    h, w = image.shape[:2]
    if not (pad <= u_px < w - pad - 1 and pad <= v_px < h - pad - 1):
        return None
    x0, y0 = int(u_px) - pad, int(v_px) - pad
    crop = image[y0 : int(v_px) + pad + 1, x0 : int(u_px) + pad + 1]
    gray = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) if crop.ndim == 3 else crop
    patch = np.ascontiguousarray(gray, np.float32)
    gx = cv2.Sobel(patch, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(patch, cv2.CV_32F, 0, 1, ksize=3)
    c = pad
    win = np.s_[c - half : c + half + 1, c - half : c + half + 1]
    sxx, syy, sxy = (float((a * b)[win].sum()) for a, b in ((gx, gx), (gy, gy), (gx, gy)))
    spread = np.sqrt((sxx - syy) ** 2 + 4 * sxy * sxy)
    low, high = (sxx + syy - spread) / 2, (sxx + syy + spread) / 2
    if high <= 0 or low / high < MIN_CORNER_RATIO:  # flat, or one edge direction only
        return None
    pt = np.array([[[u_px - x0, v_px - y0]]], np.float32)
    for _ in range(2):
        pt = np.asarray(cv2.cornerSubPix(patch, pt, (half, half), (-1, -1), _CRITERIA))
    return float(pt[0, 0, 0]) + x0, float(pt[0, 0, 1]) + y0


def asymmetry_in_window(image: np.ndarray, u_px: float, v_px: float, radius_px: float) -> float:
    """How far the disc around (u, v) is from point symmetry: mean |I(c + d) - I(c - d)| over
    the mean absolute deviation (0 for a clear cross-hair, about 1 or more when something covers
    part of it). A BGR or grey image; only the window is converted."""
    reach = int(np.ceil(0.8 * radius_px)) + 2
    h, w = image.shape[:2]
    x0, y0 = max(0, int(u_px) - reach), max(0, int(v_px) - reach)
    crop = image[y0 : min(h, int(v_px) + reach + 1), x0 : min(w, int(u_px) + reach + 1)]
    gray = (cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) if crop.ndim == 3 else crop).astype(np.float32)
    d = _half_disc(radius_px)
    c = np.array([u_px - x0, v_px - y0], np.float32)
    a, b = (
        cv2.remap(
            gray, p[None, :, 0], p[None, :, 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )[0]
        for p in (c + d, c - d)
    )
    both = np.concatenate([a, b])
    return float(np.abs(a - b).mean() / (np.abs(both - both.mean()).mean() + 4.0))


def _half_disc(radius_px: float) -> np.ndarray:
    """Offsets (N, 2) float32 over half a disc of 0.2-0.8 radius (each pairs with its negative)."""
    angles = np.linspace(0, np.pi, 24, endpoint=False)
    radii = np.linspace(0.2, 0.8, 6) * radius_px
    offsets = radii[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], 1)[None]
    return offsets.reshape(-1, 2).astype(np.float32)


def _refine(
    gray: np.ndarray, u_px: float, v_px: float, radius_px: float, window: float
) -> tuple[float, float, float] | None:
    """cornerSubPix with a window of `window` x radius; (u, v, score) or None."""
    h, w = gray.shape
    half = int(np.clip(radius_px * window, 3, 40))
    if not (half + 2 <= u_px < w - half - 2 and half + 2 <= v_px < h - half - 2):
        return None
    pad = 2 * half + 2  # room for the window to move; clipped at the image border
    x0, y0 = max(0, int(u_px) - pad), max(0, int(v_px) - pad)
    x1, y1 = min(w, int(u_px) + pad + 1), min(h, int(v_px) + pad + 1)
    patch = np.ascontiguousarray(gray[y0:y1, x0:x1])
    pt = np.array([[[u_px - x0, v_px - y0]]], np.float32)
    for _ in range(2):  # second pass starts closer, so the window sits on the saddle
        pt = np.asarray(cv2.cornerSubPix(patch, pt, (half, half), (-1, -1), _CRITERIA))
    u, v = float(pt[0, 0, 0]) + x0, float(pt[0, 0, 1]) + y0
    sym = refine_symmetric(patch, u - x0, v - y0, radius_px * 0.7)
    if sym is not None:
        u, v = sym[0] + x0, sym[1] + y0
    if np.hypot(u - u_px, v - v_px) > max(radius_px * 0.6, 4):
        return None
    score = saddle_score(gray, u, v, radius_px * 0.55)
    return (u, v, score) if score > 0 else None


def saddle_score(gray: np.ndarray, u_px: float, v_px: float, ring_px: float) -> float:
    """How strongly a ring around (u, v) alternates dark/light twice (cross-hair), in [0, 1]."""
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    radii = np.array([0.6, 0.8, 1.0]) * max(ring_px, 2.0)
    xs = (u_px + np.outer(radii, np.cos(angles))).astype(np.float32)
    ys = (v_px + np.outer(radii, np.sin(angles))).astype(np.float32)
    ring = cv2.remap(gray, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    ring = ring.astype(np.float64).mean(axis=0)
    ring = ring - ring.mean()
    spread = np.abs(ring).sum()
    if spread < MIN_RING_MEAN_DEVIATION * len(ring):  # too faint to be black and white quadrants
        return 0.0
    second = np.abs(np.sum(ring * np.exp(-2j * angles)))  # cross-hair: 2 periods per turn
    first = np.abs(np.sum(ring * np.exp(-1j * angles)))  # an edge or a corner of tape
    # a pure square wave of two periods gives second/spread = 2/pi * ... ~ 0.64
    score = (second - first) / spread / 0.64
    return float(np.clip(score, 0.0, 1.0))


_OFFSET_RADII = np.linspace(0.15, 1.0, 12)
_OFFSET_ANGLES = np.linspace(0, np.pi, 48, endpoint=False)
_OFFSET_DIRS = np.stack([np.cos(_OFFSET_ANGLES), np.sin(_OFFSET_ANGLES)], 1)


def _offsets(reach_px: float) -> np.ndarray:
    """Half-plane sample offsets (N, 2) within reach_px; each pairs with its negative."""
    radii = _OFFSET_RADII * reach_px
    return (radii[:, None, None] * _OFFSET_DIRS).reshape(-1, 2)


def refine_symmetric(
    patch: np.ndarray, u_px: float, v_px: float, reach_px: float, iterations: int = 8
) -> tuple[float, float] | None:
    """Centre of 180-degree symmetry near (u, v) in a patch, or None if it does not converge."""
    img = patch.astype(np.float32)
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3) / 8
    planes = cv2.merge([img, gx, gy])  # one remap samples the grey and its gradient together
    d = _offsets(max(reach_px, 3.0))
    n = len(d)
    both = np.concatenate([d, -d])  # the points c + d, then their mirrors c - d
    c = np.array([u_px, v_px], np.float64)
    for _ in range(iterations):
        pts = (c + both).astype(np.float32)
        sampled = cv2.remap(
            planes, pts[:, 0:1], pts[:, 1:2], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        ).reshape(2 * n, 3)
        sampled = sampled.astype(np.float64)
        diff = sampled[:n] - sampled[n:]  # I, gx, gy at c + d minus at c - d
        res, jac = diff[:, 0], diff[:, 1:]
        a = jac.T @ jac
        if np.linalg.det(a) < 1e-9:
            return None
        step = -np.linalg.solve(a, jac.T @ res)
        c = c + np.clip(step, -2.0, 2.0)
        if np.hypot(*step) < 1e-3:
            break
    return float(c[0]), float(c[1])
