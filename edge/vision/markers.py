"""Marker stage: U-Net heatmap -> candidates -> saddle refinement -> 2 x 5 layout fit ->
recovery of missing markers."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.errors import MarkersNotFoundError
from edge.vision.candidates import heatmap_candidates
from edge.vision.heatmap import marker_heatmap, reduce_image
from edge.vision.layout import _project, fit_layout, layout_mm
from edge.vision.lens import Lens, fit_lens
from edge.vision.model import MarkerUNet
from edge.vision.saddle import refine_saddle

MIN_SADDLE_SCORE = 0.15
MIN_SNAP_SCORE = 0.6  # a recovered marker snaps only to a clear cross-hair (real ones score ~1)


@dataclass
class MarkerResult:
    """Marker centres M0..M9 (px, full resolution; NaN if unknown) and how they were found."""

    markers_px: np.ndarray  # (10, 2)
    found: np.ndarray  # (10,) bool: detected by the model and refined
    recovered: np.ndarray  # (10,) bool: placed from the layout fit (not detected)
    residual_px: float
    homography: np.ndarray  # cell mm -> undistorted image px
    candidates: int
    lens: Lens
    timings_ms: dict[str, float] = field(default_factory=dict)

    def as_json(self) -> list[list[float] | None]:
        """markers_px for the HTTP response: [u, v] or null per marker."""
        return [
            None if not np.isfinite(p).all() else [round(float(p[0]), 2), round(float(p[1]), 2)]
            for p in self.markers_px
        ]


def detect_markers(image_bgr: np.ndarray, model: MarkerUNet, cfg: EdgeConfig) -> MarkerResult:
    """Find M0..M9 in a full-resolution BGR image; MarkersNotFoundError if the layout fails."""
    t0 = time.perf_counter()
    small, scale = reduce_image(image_bgr, cfg.detect_width_px)
    heat = marker_heatmap(model, small, cfg.tile_px, cfg.tile_overlap_px)
    t1 = time.perf_counter()
    cands = heatmap_candidates(heat, scale, cfg.heatmap_threshold, cfg.max_candidates)
    gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
    refined = [refine_saddle(gray, c.u_px, c.v_px, c.radius_px) for c in cands]
    keep = [(r, c) for r, c in zip(refined, cands, strict=True) if r and r[2] >= MIN_SADDLE_SCORE]
    pts = np.array([[r[0], r[1]] for r, _ in keep], np.float64).reshape(-1, 2)
    t2 = time.perf_counter()
    fit = fit_layout(pts, cfg.marker_columns, cfg.marker_spacing_mm)
    n_found = 0 if fit is None else int((fit.assignment >= 0).sum())
    if fit is None or n_found < cfg.min_markers_fit:
        raise MarkersNotFoundError(
            f"found {n_found} of {2 * cfg.marker_columns} markers "
            f"({len(cands)} candidates, {len(pts)} saddles); need {cfg.min_markers_fit}"
        )
    markers = np.full((2 * cfg.marker_columns, 2), np.nan)
    found = fit.assignment >= 0
    markers[found] = pts[fit.assignment[found]]
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    h, w = gray.shape
    if cfg.fit_distortion and n_found >= cfg.min_markers_distortion:
        lens, homography, residual_px = fit_lens(layout[found], markers[found], w, h)
    else:
        lens, homography, residual_px = Lens.nominal(w, h), fit.homography, fit.residual_px
    radius_px = float(np.median([c.radius_px for _, c in keep])) if keep else 10.0
    _recover(gray, markers, found, lens.distort(_project(homography, layout)), radius_px)
    t3 = time.perf_counter()
    timings = {"unet_ms": (t1 - t0) * 1e3, "refine_ms": (t2 - t1) * 1e3, "fit_ms": (t3 - t2) * 1e3}
    return MarkerResult(markers, found, ~found, residual_px, homography, len(cands), lens, timings)


def _recover(
    gray: np.ndarray,
    markers: np.ndarray,
    found: np.ndarray,
    predicted: np.ndarray,
    radius_px: float,
) -> None:
    """Fill missing markers from the layout fit, snapped to a saddle if one is close."""
    h, w = gray.shape
    for m in np.nonzero(~found)[0]:
        u, v = predicted[m]
        if not (0 <= u < w and 0 <= v < h):
            continue  # outside the image: stays NaN
        snap = refine_saddle(gray, u, v, radius_px)
        if snap and snap[2] >= MIN_SNAP_SCORE and np.hypot(snap[0] - u, snap[1] - v) < radius_px:
            markers[m] = snap[:2]
        else:
            markers[m] = (u, v)
