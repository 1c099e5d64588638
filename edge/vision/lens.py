"""Radial lens distortion estimated from the marker layout itself (Brown-Conrady k1, k2 about the
image centre, nominal focal = image width) jointly with the floor homography by Levenberg-Marquardt.
A different nominal focal only rescales k1, k2, so no calibration is needed."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from edge.vision.homography import project

MAX_ABS_K = 2.0
UNDISTORT_TOLERANCE = 1e-12  # normalised units (a focal of 3280 px: 3e-9 px)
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
            last, x = x, xd / (1 + self.k1 * r2 + self.k2 * r2 * r2)
            if np.abs(x - last).max(initial=0.0) < UNDISTORT_TOLERANCE:
                break
        return x * f + c


def _residuals(
    params: np.ndarray,
    model_mm: np.ndarray,
    image_px: np.ndarray,
    base: Lens,
    weights: np.ndarray | None = None,
    k2_weight: float = K2_WEIGHT,
):
    """Stacked reprojection residuals (B, 2N + 1) px, plus the k2 prior, for parameter rows
    (B, 10): the homography's first 8 entries, k1, k2; each point's scaled by sqrt(weight)."""
    f, c = base.camera_matrix[0, 0], base.camera_matrix[:2, 2]
    b, n = len(params), len(model_mm)
    h = np.empty((b, 9))
    h[:, :8], h[:, 8] = params[:, :8], 1.0
    homogeneous = np.empty((n, 3))
    homogeneous[:, :2], homogeneous[:, 2] = model_mm, 1.0
    q = homogeneous @ h.reshape(b, 3, 3).transpose(0, 2, 1)  # (B, N, 3)
    x = (q[..., :2] / q[..., 2:3] - c) / f
    r2 = (x * x).sum(axis=-1, keepdims=True)
    k1, k2 = params[:, 8, None, None], params[:, 9, None, None]
    r = x * (1 + k1 * r2 + k2 * r2 * r2) * f + c - image_px
    if weights is not None:
        r = r * np.sqrt(weights)[None, :, None]
    r = r.reshape(len(params), -1)
    return np.concatenate([r, k2_weight * params[:, 9:10] * f / 100], axis=1)


def _jacobian(p: np.ndarray, res: np.ndarray, model_mm, image_px, base: Lens, *prior):
    """Forward-difference Jacobian (2N + 1, 10) of _residuals at p (all columns at once);
    prior: _residuals' weights and k2_weight."""
    steps = 1e-6 * np.maximum(np.abs(p), 1e-6)
    moved = _residuals(p[None] + np.diag(steps), model_mm, image_px, base, *prior)
    return ((moved - res[None]) / steps[:, None]).T


@dataclass(frozen=True)
class LensFit:
    """A lens and floor homography fitted to matched markers, with each marker's residual and
    its leave-one-out residual (px; from the fit's leverage, as regression diagnostics do)."""

    lens: Lens
    homography: np.ndarray  # cell mm -> undistorted image px
    residual_px: np.ndarray  # (N,)
    loo_residual_px: np.ndarray  # (N,) what the residual would be with the marker left out
    params: np.ndarray  # (10,) the homography's first 8 entries, k1, k2 (a warm start)

    @property
    def rms_px(self) -> float:
        """RMS reprojection error of the markers."""
        return float(np.sqrt(np.mean(self.residual_px**2)))


def fit_lens(
    model_mm: np.ndarray, image_px: np.ndarray, width: int, height: int, iterations: int = 30
) -> tuple[Lens, np.ndarray, float]:
    """Lens, homography (mm -> undistorted px) and RMS residual (px) for matched points."""
    fit = fit_lens_residuals(model_mm, image_px, width, height, iterations)
    return fit.lens, fit.homography, fit.rms_px


def fit_lens_residuals(
    model_mm: np.ndarray,
    image_px: np.ndarray,
    width: int,
    height: int,
    iterations: int = 30,
    weights: np.ndarray | None = None,
    k2_weight: float = K2_WEIGHT,
    start: np.ndarray | None = None,
) -> LensFit:
    """Levenberg-Marquardt fit of the homography and k1, k2 to matched points (N >= 4), each
    point's squared residual weighted (default 1), k2 held toward 0 by k2_weight; from start
    (LensFit.params of a fit to nearly the same points) or from the plain homography."""
    base = Lens.nominal(width, height)
    h0, _ = cv2.findHomography(model_mm, image_px, 0)
    if h0 is None:
        raise ValueError(f"no homography for {len(model_mm)} marker correspondences")
    p = np.append((h0 / h0[2, 2]).ravel()[:8], [0.0, 0.0]) if start is None else start.copy()
    p = _levenberg_marquardt(p, model_mm, image_px, base, iterations, weights, k2_weight)
    if not (abs(p[8]) < MAX_ABS_K and abs(p[9]) < MAX_ABS_K):
        p = np.append((h0 / h0[2, 2]).ravel()[:8], [0.0, 0.0])
    lens = Lens(base.camera_matrix, float(p[8]), float(p[9]))
    h = np.append(p[:8], 1.0).reshape(3, 3)
    err = lens.distort(project(h, model_mm)) - image_px
    res = _residuals(p[None], model_mm, image_px, base)[0]
    loo = _leave_one_out(_jacobian(p, res, model_mm, image_px, base), err)
    return LensFit(lens, h, np.linalg.norm(err, axis=1), loo, p)


def _levenberg_marquardt(p, model_mm, image_px, base: Lens, iterations: int, *prior):
    """Parameters that minimise the (weighted) squared residuals from p (prior: _residuals')."""
    lam = 1e-3
    res = _residuals(p[None], model_mm, image_px, base, *prior)[0]
    cost = float(res @ res)
    for _ in range(iterations):
        jac = _jacobian(p, res, model_mm, image_px, base, *prior)
        a = jac.T @ jac
        try:
            delta = np.linalg.solve(a + lam * np.diag(np.diag(a)), -(jac.T @ res))
        except np.linalg.LinAlgError:
            break  # singular normal equations: keep the last good parameters
        new = _residuals((p + delta)[None], model_mm, image_px, base, *prior)[0]
        new_cost = float(new @ new)
        if new_cost < cost:
            converged = cost - new_cost <= 1e-8 * cost + 1e-12
            p, res, cost, lam = p + delta, new, new_cost, lam * 0.3
            if converged:
                break
        else:
            lam *= 10
            if lam > 1e8:
                break
    return p


def _leave_one_out(jac: np.ndarray, err: np.ndarray) -> np.ndarray:
    """Leave-one-out residual norms (N,) of a least-squares fit: (I - H_ii)^-1 r_i, H_ii the
    2 x 2 block of the hat matrix for point i (exact for a linear model, close here)."""
    n = len(err)
    try:
        hat = jac @ np.linalg.solve(jac.T @ jac, jac.T)
        blocks = np.stack([hat[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] for i in range(n)])
        loo = np.linalg.solve(np.eye(2)[None] - blocks, err[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.full(n, np.inf)  # too few points to tell one from the others
    return np.linalg.norm(loo, axis=1)
