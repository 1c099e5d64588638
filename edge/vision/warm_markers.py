"""Warm marker path for a fixed camera: the last markers are re-checked where they were (the
saddle refinement in a small window around each, as a tracker re-detects in a window around the
last position, then the layout refitted with the last lens) and accepted only when every one
passes; otherwise the full search runs (the U-Net, the saddles, the layout fit)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.vision.homography import project
from edge.vision.layout import layout_mm
from edge.vision.lens import Lens
from edge.vision.markers import MIN_SADDLE_SCORE, MarkerResult, detect_markers
from edge.vision.model import MarkerUNet
from edge.vision.saddle import refine_saddle, saddle_score

SCORE_RATIO = 0.6  # a re-checked marker keeps at least this share of its last saddle score
RING_RADII = 0.55  # the saddle score's ring, x the marker radius (as the refinement scores it)
MAX_SHIFT_RADII = 0.25  # a marker moved further than this (x its radius): the camera moved
MAX_ERROR_RADII = 0.05  # largest distance of a marker from the refitted layout (x its radius)


@dataclass(frozen=True)
class WarmMarkers:
    """The last markers of one image size (all detected, photo order), to be re-checked."""

    markers_px: np.ndarray  # (2C, 2) in the px of the image they were found in
    image_shape: tuple[int, int]  # (height, width) of that image
    radius_px: np.ndarray  # (2C,) each marker's radius there, from the layout fit
    scores: np.ndarray  # (2C,) saddle scores there
    lens: Lens


def marker_radii_px(markers: MarkerResult, cfg: EdgeConfig) -> np.ndarray:
    """Each marker's radius in image px: the fitted layout's scale at the marker (mean of the
    two axes)."""
    centres = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    r = cfg.marker_radius_mm
    radii = []
    for c in centres:
        ends = project(markers.homography, c + np.array([[0.0, 0.0], [r, 0.0], [0.0, r]]))
        ends = markers.lens.distort(ends)
        radii.append(0.5 * (np.linalg.norm(ends[1] - ends[0]) + np.linalg.norm(ends[2] - ends[0])))
    return np.array(radii)


def remember(markers: MarkerResult, gray: np.ndarray, cfg: EdgeConfig) -> WarmMarkers | None:
    """The state to re-check next time, or None unless every marker was detected (a marker
    placed from the layout has no saddle of its own to re-check)."""
    if not markers.found.all() or not np.isfinite(markers.markers_px).all():
        return None
    radii = marker_radii_px(markers, cfg)
    scores = np.array(
        [
            saddle_score(gray, u, v, RING_RADII * r)
            for (u, v), r in zip(markers.markers_px, radii, strict=True)
        ]
    )
    if (scores < MIN_SADDLE_SCORE).any():
        return None
    return WarmMarkers(markers.markers_px.copy(), gray.shape[:2], radii, scores, markers.lens)


def recheck(gray: np.ndarray, warm: WarmMarkers, cfg: EdgeConfig) -> MarkerResult | None:
    """The markers re-found around their last positions, or None when any fails (moved, not a
    saddle any more, or off the layout) or the image size changed."""
    if gray.shape[:2] != warm.image_shape:
        return None
    pts = np.empty_like(warm.markers_px)
    for m, ((u, v), r, last) in enumerate(
        zip(warm.markers_px, warm.radius_px, warm.scores, strict=True)
    ):
        refined = refine_saddle(gray, u, v, r)
        if refined is None or np.hypot(refined[0] - u, refined[1] - v) > MAX_SHIFT_RADII * r:
            return None
        if refined[2] < max(MIN_SADDLE_SCORE, SCORE_RATIO * last):
            return None
        pts[m] = refined[:2]
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    lens = warm.lens
    homography, _ = cv2.findHomography(layout, lens.undistort(pts), 0)
    if homography is None:
        return None
    errors = np.linalg.norm(lens.distort(project(homography, layout)) - pts, axis=1)
    if (errors > MAX_ERROR_RADII * warm.radius_px).any():
        return None
    all_found = np.ones(len(pts), bool)
    residual_px = float(np.sqrt(np.mean(errors**2)))
    return MarkerResult(pts, all_found, ~all_found, residual_px, homography, 0, lens)


def locate_markers(
    image_bgr: np.ndarray,
    model: MarkerUNet,
    cfg: EdgeConfig,
    warm: WarmMarkers | None,
    gray: np.ndarray | None = None,
) -> tuple[MarkerResult, WarmMarkers | None]:
    """The markers (photo order) by the warm path if it passes, else by the full search; and
    the state for the next image (gray: the image in grey, if already made). Timings: warm_ms
    when tried, then the full search's stages."""
    if gray is None:
        gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY) if image_bgr.ndim == 3 else image_bgr
    timings: dict[str, float] = {}
    if warm is not None:
        t0 = time.perf_counter()
        rechecked = recheck(gray, warm, cfg)
        timings["warm_ms"] = (time.perf_counter() - t0) * 1e3
        if rechecked is not None:  # followed where it is; scored against the full search's
            rechecked.timings_ms = timings
            return rechecked, dataclasses.replace(warm, markers_px=rechecked.markers_px.copy())
    markers = detect_markers(image_bgr, model, cfg)
    markers.timings_ms = {**timings, **markers.timings_ms}
    return markers, remember(markers, gray, cfg)
