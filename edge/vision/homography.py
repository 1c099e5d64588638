"""Points through a plane homography (Hartley and Zisserman, Multiple View Geometry, ch. 2)."""

from __future__ import annotations

import numpy as np


def project(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, 2) points mapped by the 3x3 homography h (homogeneous coordinates, then divided)."""
    q = np.c_[pts, np.ones(len(pts))] @ h.T
    return q[:, :2] / q[:, 2:3]
