"""Illumination-free input for the marker model: grey, minus its local mean, divided by its local
contrast (local contrast normalisation, as in Jarrett et al. 2009, "What is the best multi-stage
architecture for object recognition?"), squashed to [-1, 1]. Gain, offset, colour cast and the
slow part of a shadow cancel; what is left is the pattern."""

from __future__ import annotations

import cv2
import numpy as np

LCN_SIGMA_PX = 8.0  # about a marker radius at the scales the model runs at
LCN_FLOOR = 0.03  # contrast floor (fraction of full scale): flat floor is not blown up into noise


def to_gray(image: np.ndarray) -> np.ndarray:
    """The image in grey (a grey image as it is; BGR by OpenCV's luma weights)."""
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def normalise_gray(gray: np.ndarray, sigma_px: float = LCN_SIGMA_PX) -> np.ndarray:
    """float32 (H, W) in [-1, 1]: (g - local mean) / (local deviation + floor), tanh-squashed."""
    g = gray.astype(np.float32) * np.float32(1.0 / 255.0)
    mean = cv2.GaussianBlur(g, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT_101)
    d = g - mean
    var = cv2.GaussianBlur(d * d, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT_101)
    return np.tanh(d / (np.sqrt(var) + np.float32(LCN_FLOOR)) * np.float32(0.5))


def reduced_gray(image: np.ndarray, width_px: int) -> tuple[np.ndarray, float]:
    """The image in grey at about width_px wide (area-averaged; never enlarged), and the scale
    (reduced px per full px; a reduced pixel centre (u + 0.5) / scale - 0.5 in full px)."""
    gray = to_gray(image)
    h, w = gray.shape
    if width_px >= w:
        return gray, 1.0
    size = (max(1, round(w * width_px / w)), max(1, round(h * width_px / w)))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA), size[0] / w
