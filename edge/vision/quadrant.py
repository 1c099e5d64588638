"""Classical marker candidates at a reduced scale: a quadrant checker score from box filters (as
the corner prototypes of Geiger et al. 2012, "Automatic camera and range sensor calibration using
a single shot"), normalised by its own local contrast, in two orientations; its local maxima are
re-ranked by the saddle score on two rings (a cross-hair keeps two periods at every radius, a
tape edge or a gap between dark shapes does not) and thinned to one per marker."""

from __future__ import annotations

import cv2
import numpy as np

from edge.vision.candidates import Candidate

BOX_PX = 3  # quadrant box side (odd: centred) at the working scale (marker radius ~8 px)
CONTRAST_FLOOR = 6.0  # grey levels added to the contrast: flat floor scores 0, not noise
MIN_CHECKER_SCORE = 0.5
MAX_PEAKS = 600
RING_RADII = (0.35, 0.6)  # x the marker radius: both rings inside the quadrants
MIN_RING_SCORE = 0.25
THIN_RADII = 1.5  # a candidate this close (x radius) to a better one is its rim or a quadrant
_ANGLES = np.linspace(0, 2 * np.pi, 32, endpoint=False)
_HARMONICS = np.exp(-1j * np.outer([1, 2], _ANGLES))  # (2, 32): one and two periods a turn


def checker_score(gray: np.ndarray, box_px: int = BOX_PX) -> np.ndarray:
    """Per pixel in [-1, 1]: (|P - N| - asymmetry) / (|P - N| + asymmetry + floor) for the four
    boxes around it (P, N: the two diagonal pairs), the better of two orientations (0 and 45
    degrees). A cross-hair centre scores about 1, an edge or a corner of one dark shape <= 0."""
    g = gray.astype(np.float32, copy=False)
    h, w = g.shape
    o = (box_px + 1) // 2
    d = int(round(o * np.sqrt(2)))
    pad = max(o, d)
    boxes = cv2.boxFilter(
        cv2.copyMakeBorder(g, pad, pad, pad, pad, cv2.BORDER_REPLICATE), -1, (box_px, box_px)
    )

    def box(dx: int, dy: int) -> np.ndarray:
        return boxes[pad + dy : pad + dy + h, pad + dx : pad + dx + w]

    upright = _pair_score(box(-o, -o), box(o, o), box(o, -o), box(-o, o))
    turned = _pair_score(box(-d, 0), box(d, 0), box(0, -d), box(0, d))  # the boxes at 45 degrees
    return np.asarray(cv2.max(upright, turned))


def _pair_score(a: np.ndarray, b: np.ndarray, c: np.ndarray, e: np.ndarray) -> np.ndarray:
    """(|a + b - c - e| - |a - b| - |c - e|) / (the same with + and the floor): a, b one
    diagonal pair of boxes, c, e the other."""
    contrast = cv2.absdiff(cv2.add(a, b), cv2.add(c, e))
    asymmetry = cv2.add(cv2.absdiff(a, b), cv2.absdiff(c, e))
    return np.asarray(
        cv2.divide(
            cv2.subtract(contrast, asymmetry),
            cv2.add(cv2.add(contrast, asymmetry), CONTRAST_FLOOR),
        )
    )


def checker_peaks(score: np.ndarray, threshold: float, max_count: int) -> np.ndarray:
    """Local maxima (3 x 3) of the score above threshold, best first: (N, 2) x, y."""
    local_max = cv2.compare(score, cv2.dilate(score, np.ones((3, 3), np.uint8)), cv2.CMP_GE)
    high = np.asarray(score >= threshold, np.uint8)
    # row by row, as np.nonzero gives them (which is slow on a large mask with few peaks)
    found = cv2.findNonZero(cv2.bitwise_and(local_max, high))
    if found is None:
        return np.zeros((0, 2))
    xs, ys = found.reshape(-1, 2).T
    order = np.argsort(-score[ys, xs], kind="stable")[:max_count]
    return np.stack([xs[order], ys[order]], 1).astype(np.float64)


def ring_scores(gray: np.ndarray, pts: np.ndarray, radii_px: np.ndarray) -> np.ndarray:
    """Saddle score (N, R) on R rings around each point: (two-period - one-period harmonic) /
    mean absolute deviation, scaled so a square wave of two periods scores 1."""
    n, r = len(pts), len(radii_px)
    cos, sin = np.cos(_ANGLES), np.sin(_ANGLES)
    xs = pts[:, 0, None, None] + radii_px[None, :, None] * cos
    ys = pts[:, 1, None, None] + radii_px[None, :, None] * sin
    shape = (n * r, len(_ANGLES))
    ring = cv2.remap(
        gray.astype(np.float32, copy=False),
        xs.reshape(shape).astype(np.float32),
        ys.reshape(shape).astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(np.float64)
    ring -= ring.mean(axis=1, keepdims=True)
    spread = np.abs(ring).sum(axis=1) + CONTRAST_FLOOR * len(_ANGLES)
    first, second = np.abs(ring @ _HARMONICS.T).T
    return ((second - first) / spread / (2 / np.pi)).reshape(n, r)


def _thin(pts: np.ndarray, scores: np.ndarray, min_dist_px: float, max_count: int) -> list[int]:
    """Indices of the best points, none within min_dist_px of a better one kept."""
    kept: list[int] = []
    for i in np.argsort(-scores, kind="stable"):
        if scores[i] < MIN_RING_SCORE or len(kept) >= max_count:
            break
        if all(np.hypot(*(pts[i] - pts[j])) > min_dist_px for j in kept):
            kept.append(int(i))
    return kept


def quadrant_candidates(
    gray_small: np.ndarray, scale: float, radius_px: float, max_count: int = 24
) -> list[Candidate]:
    """Marker candidates in full-resolution px from a grey image reduced by `scale` in which
    markers are about radius_px (reduced px) in radius; score = the worse ring's score."""
    pts = checker_peaks(checker_score(gray_small), MIN_CHECKER_SCORE, MAX_PEAKS)
    if len(pts) == 0:
        return []
    rings = ring_scores(gray_small, pts, np.asarray(RING_RADII) * radius_px).min(axis=1)
    kept = _thin(pts, rings, THIN_RADII * radius_px, max_count)
    return [
        Candidate(
            (pts[i, 0] + 0.5) / scale - 0.5,
            (pts[i, 1] + 0.5) / scale - 0.5,
            radius_px / scale,
            float(rings[i]),
        )
        for i in kept
    ]
