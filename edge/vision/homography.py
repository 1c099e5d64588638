"""Points through a plane homography (Hartley and Zisserman, Multiple View Geometry, ch. 2)."""

from __future__ import annotations

import numpy as np


def project(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, 2) points mapped by the 3x3 homography h (homogeneous coordinates, then divided)."""
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    q = pts @ h[:, :2].T + h[:, 2]
    return q[:, :2] / q[:, 2:3]
