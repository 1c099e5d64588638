"""Residual gate on the fitted marker layout. With the lens fitted, a robust fit first (iteratively
reweighted least squares with Tukey's biweight, Beaton & Tukey 1974) keeps the markers within the
gate of it; then the marker whose leave-one-out residual is worst is dropped while that residual
exceeds the gate, and the layout is fitted again (backward elimination, as regression
diagnostics do; Belsley, Kuh & Welsch 1980). Without enough markers for the lens, the same
elimination runs on a homography with a looser gate. A wrong marker is rejected instead of
bending the fit; it is left to the recovery to look again."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from edge.vision.homography import project
from edge.vision.lens import Lens, fit_lens_residuals

LENS_GATE_SPACINGS = 0.01  # with the lens fitted: 1 % of the marker spacing (6 px at 3280)
LENS_GATE_MIN_PX = 1.0
HOMOGRAPHY_GATE_SPACINGS = 0.06  # a homography alone, extrapolated, misses the lens by ~5 %
TUKEY_C = 4.685  # biweight cut-off in robust standard deviations (95 % efficiency)
ROBUST_ROUNDS = 4
MIN_PER_ROW = 2
ROBUST_K2_WEIGHT = 1.0  # k2 held near 0 while outliers are sought: it would bend to meet one


@dataclass(frozen=True)
class GatedFit:
    """The markers kept, the lens and homography fitted to them, and the gate applied (px)."""

    kept: np.ndarray  # (10,) bool
    lens: Lens
    homography: np.ndarray  # cell mm -> undistorted image px
    residual_px: float  # RMS over the kept markers
    gate_px: float

    def predicted_px(self, layout_mm: np.ndarray) -> np.ndarray:
        """Image positions (distorted px) of the layout under the fit."""
        return self.lens.distort(project(self.homography, layout_mm))


def gate_fit(
    layout_mm: np.ndarray,
    markers_px: np.ndarray,
    kept: np.ndarray,
    size: tuple[int, int],
    spacing_px: float,
    min_lens: int = 8,
    min_kept: int = 6,
) -> GatedFit:
    """Drop markers (rows of markers_px where kept) one at a time, worst leave-one-out residual
    first, while it exceeds the gate; lens fitted from min_lens markers, else a homography. With
    the lens, the elimination starts from the robust fit's inliers; when that fit loses more
    than one marker (a wrong one at the end of a row can drag it into a bent consensus), it
    starts from all of them too, and the clean fit (every kept marker within the gate) that
    keeps the most markers wins."""
    args = (layout_mm, markers_px)
    if kept.sum() < min_lens:
        return _eliminate(*args, kept, size, spacing_px, min_lens, min_kept)[0]
    gate_px = max(LENS_GATE_MIN_PX, LENS_GATE_SPACINGS * spacing_px)
    robust = _robust_inliers(layout_mm, markers_px, kept, size, gate_px)
    fits = [_eliminate(*args, robust, size, spacing_px, min_lens, min_kept)]
    if robust.sum() < kept.sum() - 1:  # the robust fit lost more than one: start from all too
        fits.append(_eliminate(*args, kept, size, spacing_px, min_lens, min_kept))
    # clean first, then the most markers kept; a tie goes to the robust start (the first)
    best = max(range(len(fits)), key=lambda i: (fits[i][1], int(fits[i][0].kept.sum()), -i))
    return fits[best][0]


def _eliminate(
    layout_mm, markers_px, kept: np.ndarray, size, spacing_px: float, min_lens: int, min_kept: int
) -> tuple[GatedFit, bool]:
    """Backward elimination from kept: the fit, and whether every kept marker is within the
    gate (not stopped at min_kept)."""
    kept = kept.copy()
    while True:
        idx = np.nonzero(kept)[0]
        fit = _fit(layout_mm[idx], markers_px[idx], size, spacing_px, len(idx) >= min_lens)
        lens, h, err, loo, gate = fit
        worst = int(np.argmax(np.where(_removable(kept, idx), loo, -np.inf)))
        if loo[worst] <= gate or len(idx) <= min_kept:
            rms = float(np.sqrt(np.mean(err**2)))
            return GatedFit(kept, lens, h, rms, gate), bool(loo[worst] <= gate)
        kept[idx[worst]] = False


def _removable(kept: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Which kept markers (at idx) the gate may drop: not the last two of their row (the fit
    without one of those has nothing to place that row by, so its residual tells nothing)."""
    per_row = kept.reshape(2, -1).sum(axis=1)
    columns = len(kept) // 2
    return per_row[idx // columns] > MIN_PER_ROW


def _robust_inliers(layout_mm, markers_px, kept: np.ndarray, size, gate_px: float) -> np.ndarray:
    """kept, less the markers farther than gate_px from an IRLS (Tukey biweight) lens fit."""
    idx = np.nonzero(kept)[0]
    weights = np.ones(len(idx))
    start = None
    for _ in range(ROBUST_ROUNDS):
        fit = fit_lens_residuals(
            layout_mm[idx],
            markers_px[idx],
            size[0],
            size[1],
            weights=weights,
            k2_weight=ROBUST_K2_WEIGHT,
            start=start,
        )
        r, start = fit.residual_px, fit.params
        sigma = max(1.4826 * float(np.median(r)), gate_px / 2)
        u = r / (TUKEY_C * sigma)
        new_weights = np.where(u < 1, (1 - u * u) ** 2, 0.0)
        if (new_weights > 0).sum() < 6:
            return kept.copy()  # no consensus of enough markers: leave it to the elimination
        if np.abs(new_weights - weights).max() < 0.01:
            break
        weights = new_weights
    out = np.zeros_like(kept)
    out[idx[fit.residual_px <= gate_px]] = True
    return out if out.sum() >= 6 else kept.copy()


def _fit(model_mm, image_px, size: tuple[int, int], spacing_px: float, with_lens: bool):
    """(lens, homography, residuals, leave-one-out residuals, gate) for matched points."""
    if with_lens:
        fit = fit_lens_residuals(model_mm, image_px, *size)
        gate = max(LENS_GATE_MIN_PX, LENS_GATE_SPACINGS * spacing_px)
        return fit.lens, fit.homography, fit.residual_px, fit.loo_residual_px, gate
    h, _ = cv2.findHomography(model_mm, image_px, 0)
    err = np.linalg.norm(project(h, model_mm) - image_px, axis=1)
    loo = np.empty(len(image_px))
    for i in range(len(image_px)):  # a homography fit is cheap: leave each one out for real
        others = np.arange(len(image_px)) != i
        hi, _ = cv2.findHomography(model_mm[others], image_px[others], 0)
        loo[i] = (
            np.inf if hi is None else np.linalg.norm(project(hi, model_mm[i : i + 1]) - image_px[i])
        )
    return Lens.nominal(*size), h, err, loo, HOMOGRAPHY_GATE_SPACINGS * spacing_px
