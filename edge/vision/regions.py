"""Paper or floor for the pixels between a sure-paper and a sure-floor level: marker-controlled
watershed (Meyer 1992, OpenCV's flooding) on log grey levels. Each such pixel joins the side that
reaches it across the weaker edges: lit paper joins the shadowed paper across the shadow's soft
edge, shadowed floor joins the lit floor the same way, and the paper's sharp edge stays between."""

from __future__ import annotations

import cv2
import numpy as np

PAPER, FLOOR = 1, 2


def flood_labels(
    log_grey: np.ndarray, paper_seed: np.ndarray, floor_seed: np.ndarray
) -> np.ndarray:
    """PAPER, FLOOR or 0 (on the edge between them) for every pixel, grown from the seeds."""
    if paper_seed.shape != log_grey.shape or floor_seed.shape != log_grey.shape:
        raise ValueError(
            f"seed masks {paper_seed.shape}, {floor_seed.shape} differ from {log_grey.shape}"
        )
    lo, hi = float(log_grey.min()), float(log_grey.max())
    scaled = np.round((log_grey - lo) * (255.0 / max(hi - lo, 1e-6))).astype(np.uint8)
    markers = np.zeros(log_grey.shape, np.int32)
    markers[floor_seed > 0] = FLOOR
    markers[paper_seed > 0] = PAPER
    cv2.watershed(cv2.merge([scaled, scaled, scaled]), markers)
    return np.where(markers > 0, markers, 0).astype(np.uint8)
