"""Confidence of a delivery answer in [0, 1], from measured quantities only (DESIGN.md section 7,
step 4: marker fit residual, contrast, radius margin)."""

from __future__ import annotations


def confidence(
    residual_px: float,
    recovered_corners: int,
    contrast: float,
    radius_mm: float,
    object_radius_mm: float,
    min_contrast: float,
) -> float:
    """Product of a marker-fit, a contrast and a radius-margin factor, each in [0, 1]."""
    fit = 1.0 / (1.0 + (residual_px / 4.0) ** 2) * 0.85**recovered_corners
    contrast_f = min(1.0, max(0.0, (contrast - min_contrast) / max(1.0 - min_contrast, 1e-6) * 2))
    margin = radius_mm / max(object_radius_mm, 1e-6) - 1.0
    margin_f = min(1.0, max(0.0, margin * 2.0)) if object_radius_mm > 0 else 1.0
    return round(max(0.0, min(1.0, fit * contrast_f * (0.5 + 0.5 * margin_f))), 4)
