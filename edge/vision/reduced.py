"""Coordinates between a photo decoded at a reduced scale (libjpeg's DCT scaling, as OpenCV's
IMREAD_REDUCED_* modes give it, or any pixel-centre aligned resize) and its full resolution:
reduced pixel (u + 0.5) * scale - 0.5 is full pixel u."""

from __future__ import annotations

import dataclasses

import numpy as np

from edge.vision.lens import Lens
from edge.vision.markers import MarkerResult


def pixel_map(scale: float) -> np.ndarray:
    """The 3x3 map full-resolution px -> px of the image resized by `scale` (centres aligned)."""
    return np.array([[scale, 0.0, 0.5 * scale - 0.5], [0.0, scale, 0.5 * scale - 0.5], [0, 0, 1.0]])


def to_scale(points_px: np.ndarray, scale: float) -> np.ndarray:
    """Full-resolution points (N, 2) -> the same points in the image resized by `scale`."""
    return (np.asarray(points_px, np.float64) + 0.5) * scale - 0.5


def lens_at_scale(lens: Lens, scale: float) -> Lens:
    """The same lens for the image resized by `scale` (k1, k2 are in normalised units)."""
    return Lens(pixel_map(scale) @ lens.camera_matrix, lens.k1, lens.k2)


def markers_at_scale(markers: MarkerResult, scale: float) -> MarkerResult:
    """A marker result re-expressed in the image resized by `scale` (residual in its px too)."""
    if scale <= 0:
        raise ValueError(f"scale must be > 0, not {scale}")
    return dataclasses.replace(
        markers,
        markers_px=to_scale(markers.markers_px, scale),
        residual_px=markers.residual_px * scale,
        homography=pixel_map(scale) @ markers.homography,
        lens=lens_at_scale(markers.lens, scale),
    )
