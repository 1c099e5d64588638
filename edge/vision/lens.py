"""Radial lens distortion estimated from the marker layout itself (Brown-Conrady k1, k2 about the
image centre, nominal focal = image width) jointly with the floor homography by Levenberg-Marquardt.
A different nominal focal only rescales k1, k2, so no calibration is needed."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

MAX_ABS_K = 2.0
K2_WEIGHT = 0.02  # weak prior on k2: two marker rows constrain it poorly


@dataclass(frozen=True)
class Lens:
    """Nominal camera matrix and radial coefficients (k1, k2)."""

    camera_matrix: np.ndarray
    k1: float = 0.0
    k2: float = 0.0

    @classmethod
    def nominal(cls, width: int, height: int, k1: float = 0.0, k2: float = 0.0) -> Lens:
        """Lens with focal = width and principal point at the image centre."""
        k = np.array([[width, 0, (width - 1) / 2], [0, width, (height - 1) / 2], [0, 0, 1.0]])
        return cls(k, k1, k2)

    def distort(self, undistorted_px: np.ndarray) -> np.ndarray:
        """Ideal pinhole pixels (N, 2) -> distorted image pixels."""
        f, c = self.camera_matrix[0, 0], self.camera_matrix[:2, 2]
        x = (np.asarray(undistorted_px, np.float64) - c) / f
        r2 = (x * x).sum(axis=-1, keepdims=True)
        return x * (1 + self.k1 * r2 + self.k2 * r2 * r2) * f + c

    def undistort(self, image_px: np.ndarray) -> np.ndarray:
        """Distorted image pixels (N, 2) -> ideal pinhole pixels."""
        if self.k1 == 0 and self.k2 == 0:
            return np.asarray(image_px, np.float64).copy()
        f, c = self.camera_matrix[0, 0], self.camera_matrix[:2, 2]
        xd = (np.asarray(image_px, np.float64).reshape(-1, 2) - c) / f
        x = xd.copy()
        for _ in range(20):  # fixed point x = xd / factor(x): converges fast for |k r^2| << 1
            r2 = (x * x).sum(axis=1, keepdims=True)
            x = xd / (1 + self.k1 * r2 + self.k2 * r2 * r2)
        return x * f + c


def _project(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a homography to (N, 2) points."""
    q = np.c_[pts, np.ones(len(pts))] @ h.T
    return q[:, :2] / q[:, 2:3]


def _residuals(params: np.ndarray, model_mm: np.ndarray, image_px: np.ndarray, base: Lens):
    """Stacked reprojection residuals (px) plus the k2 prior."""
    h = np.append(params[:8], 1.0).reshape(3, 3)
    lens = Lens(base.camera_matrix, float(params[8]), float(params[9]))
    r = (lens.distort(_project(h, model_mm)) - image_px).ravel()
    return np.append(r, K2_WEIGHT * params[9] * base.camera_matrix[0, 0] / 100)


def fit_lens(
    model_mm: np.ndarray, image_px: np.ndarray, width: int, height: int, iterations: int = 30
) -> tuple[Lens, np.ndarray, float]:
    """Lens, homography (mm -> undistorted px) and RMS residual (px) for matched points."""
    base = Lens.nominal(width, height)
    h0, _ = cv2.findHomography(model_mm, image_px, 0)
    if h0 is None:
        raise ValueError(f"no homography for {len(model_mm)} marker correspondences")
    h0 = h0 / h0[2, 2]
    p = np.append(h0.ravel()[:8], [0.0, 0.0])
    lam = 1e-3
    res = _residuals(p, model_mm, image_px, base)
    for _ in range(iterations):
        jac = np.empty((len(res), len(p)))
        for j in range(len(p)):
            step = 1e-6 * max(abs(p[j]), 1e-6)
            dp = p.copy()
            dp[j] += step
            jac[:, j] = (_residuals(dp, model_mm, image_px, base) - res) / step
        a = jac.T @ jac
        g = jac.T @ res
        try:
            delta = np.linalg.solve(a + lam * np.diag(np.diag(a)), -g)
        except np.linalg.LinAlgError:
            break  # singular normal equations: keep the last good parameters
        trial = p + delta
        new = _residuals(trial, model_mm, image_px, base)
        if new @ new < res @ res:
            p, res, lam = trial, new, lam * 0.3
            if np.abs(delta).max() < 1e-12:
                break
        else:
            lam *= 10
    k1, k2 = float(p[8]), float(p[9])
    if not (abs(k1) < MAX_ABS_K and abs(k2) < MAX_ABS_K):
        k1, k2 = 0.0, 0.0
        p = np.append(h0.ravel()[:8], [0.0, 0.0])
    lens = Lens(base.camera_matrix, k1, k2)
    h = np.append(p[:8], 1.0).reshape(3, 3)
    err = lens.distort(_project(h, model_mm)) - image_px
    return lens, h, float(np.sqrt((err**2).sum(axis=1).mean()))
