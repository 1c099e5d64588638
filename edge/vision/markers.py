"""Marker stage, on grey only, so neither the colour nor the level of the light matters: quadrant
candidates at a reduced scale (edge.vision.quadrant), the 2 x 5 layout fit, sub-pixel saddles in
small full-resolution windows, a residual gate that rejects a wrong marker (edge.vision.
layout_gate), then each marker still missing is looked for where the layout puts it, found when
a saddle is there (a clear one, or a faint, partly covered one that the U-Net sees). When the
quadrant candidates give too few markers, the U-Net's heatmap of the whole image adds its own."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.errors import MarkersNotFoundError
from edge.vision.candidates import Candidate, heatmap_candidates
from edge.vision.heatmap import marker_heatmap, window_heat
from edge.vision.homography import project
from edge.vision.layout import fit_layout, layout_mm
from edge.vision.layout_gate import GatedFit, gate_fit
from edge.vision.lens import Lens, fit_lens
from edge.vision.model import MarkerUNet
from edge.vision.normalise import normalise_gray, reduced_gray
from edge.vision.quadrant import quadrant_candidates
from edge.vision.saddle import asymmetry_in_window, corner_in_window, refine_in_window

MIN_SADDLE_SCORE = 0.15
MIN_SNAP_SCORE = 0.6  # a clear cross-hair's saddle score (real ones ~1)
MAX_CLEAR_ASYMMETRY = 0.5  # and its point asymmetry (clear ~0.05, glare ~0.8, covered ~1-1.5)
QUADRANT_WIDTH_PX = 820  # working width of the quadrant search (a quarter of 3280)
MARKER_RADIUS_WIDTHS = 0.01  # expected marker radius / image width (the cell fills ~75 %)
FULL_MODEL_BELOW = 8  # fewer markers than this from the quadrant candidates: ask the U-Net too
MAX_GRID_COS = 0.5  # |cos| of the angle between the layout's rows and columns in the image
MODEL_HEAT = 0.5  # the U-Net sees a marker where its probability reaches this
MODEL_WINDOW_RADII = 3  # half-size of the U-Net's window around an expected marker (x radius)


@dataclass
class MarkerResult:
    """Marker centres M0..M9 (px, full resolution; NaN if unknown) and how they were found."""

    markers_px: np.ndarray  # (10, 2)
    found: np.ndarray  # (10,) bool: detected in the image and refined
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


@dataclass
class _Search:
    """One image under search: the image, its reduced grey copy, and what is known so far."""

    image: np.ndarray  # full resolution, BGR or grey
    small: np.ndarray  # grey, reduced by scale
    scale: float
    cfg: EdgeConfig
    normalised: np.ndarray | None = None  # the U-Net's input at the small scale, made on demand
    model_s: float = 0.0  # time spent in the U-Net (its input included)

    @property
    def size(self) -> tuple[int, int]:
        """Full-resolution (width, height)."""
        return self.image.shape[1], self.image.shape[0]

    def model_input(self) -> np.ndarray:
        """The normalised grey image at the small scale (made once)."""
        if self.normalised is None:
            self.normalised = normalise_gray(self.small)
        return self.normalised

    def timed(self, started_s: float) -> None:
        """Count the time since started_s (perf_counter) as the U-Net's."""
        self.model_s += time.perf_counter() - started_s


def detect_markers(image: np.ndarray, model: MarkerUNet, cfg: EdgeConfig) -> MarkerResult:
    """Find M0..M9 (photo order) in a full-resolution BGR or grey image; MarkersNotFoundError
    if fewer than cfg.min_markers_fit are found. Timings: quadrant_ms (grey, reduced, scored),
    refine_ms (layout fits and saddles), unet_ms (0 when the quadrant candidates sufficed)."""
    t0 = time.perf_counter()
    small, scale = reduced_gray(image, QUADRANT_WIDTH_PX)
    search = _Search(image, small, scale, cfg)
    radius_small = MARKER_RADIUS_WIDTHS * small.shape[1]
    cands = quadrant_candidates(small, scale, radius_small, cfg.max_candidates)
    t1 = time.perf_counter()
    best = _attempt(search, model, cands)
    if best is None or int(best[1].sum()) < FULL_MODEL_BELOW:
        t2 = time.perf_counter()
        cands = _merge(cands, _model_candidates(search, model), radius_small / scale)
        search.timed(t2)
        again = _attempt(search, model, cands)
        if again is not None and (best is None or _better(again, best)):
            best = again
    if best is None or int(best[1].sum()) < cfg.min_markers_fit:
        n = 0 if best is None else int(best[1].sum())
        raise MarkersNotFoundError(
            f"found {n} of {2 * cfg.marker_columns} markers ({len(cands)} candidates); "
            f"need {cfg.min_markers_fit}"
        )
    markers, found = best[0], best[1]
    result = _result(markers, found, search, len(cands))
    unet_ms = search.model_s * 1e3
    result.timings_ms = {
        "quadrant_ms": (t1 - t0) * 1e3,
        "refine_ms": (time.perf_counter() - t1) * 1e3 - unet_ms,
        "unet_ms": unet_ms,
    }
    return result


def _attempt(search: _Search, model: MarkerUNet, cands: list[Candidate]):
    """_fit_refine_gate, then the markers still missing looked for again: (markers, found,
    GatedFit) or None."""
    fitted = _fit_refine_gate(search, cands)
    if fitted is None:
        return None
    markers, found, gated, radius_px = fitted
    faint = _look_again(search, model, markers, found, gated, radius_px)
    _settle_faint(search, markers, found, faint, radius_px)
    return markers, found, gated


def _better(new, old) -> bool:
    """The second search (with the U-Net's candidates) replaces the first only if it finds more
    markers and puts every marker both found where the first did (within the gate)."""
    both = new[1] & old[1]
    if new[1].sum() <= old[1].sum():
        return False
    gate = max(new[2].gate_px, old[2].gate_px)
    return bool((np.linalg.norm(new[0][both] - old[0][both], axis=1) <= gate).all())


def _fit_refine_gate(search: _Search, cands: list[Candidate]):
    """Coarse layout fit of the candidates, saddles refined at full resolution, residual gate:
    (markers (10, 2), found (10,), GatedFit, marker radius px) or None."""
    cfg = search.cfg
    pts = np.array([[c.u_px, c.v_px] for c in cands], np.float64).reshape(-1, 2)
    coarse = fit_layout(pts, cfg.marker_columns, cfg.marker_spacing_mm)
    if coarse is None or int((coarse.assignment >= 0).sum()) < 4:
        return None
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    if not _plausible(project(coarse.homography, layout), cfg.marker_columns):
        return None
    spacing_px = _spacing_px(project(coarse.homography, layout), cfg.marker_columns)
    radius_px = spacing_px * cfg.marker_radius_mm / cfg.marker_spacing_mm
    markers = np.full((len(layout), 2), np.nan)
    scores = np.zeros(len(layout))
    for m, j in enumerate(coarse.assignment):
        if j >= 0:
            saddle = refine_in_window(search.image, pts[j, 0], pts[j, 1], radius_px)
            if saddle is not None and saddle[2] >= MIN_SADDLE_SCORE:
                markers[m] = saddle[:2]
                scores[m] = saddle[2] if _is_clear(search.image, saddle, radius_px) else 0.0
    found = np.isfinite(markers).all(axis=1)
    if found.sum() < 4:
        return None
    clear = found & (scores >= MIN_SNAP_SCORE)
    per_row = clear.reshape(2, -1).sum(axis=1)
    if clear.sum() >= cfg.min_markers_fit and per_row.min() >= 3:  # a faint (partly covered)
        markers[found & ~clear] = np.nan  # saddle sits off centre: fit the clear ones only
        found = clear
    gated = gate_fit(layout, np.nan_to_num(markers), found, search.size, spacing_px)
    if not _plausible(gated.predicted_px(layout), cfg.marker_columns):
        return None
    markers[~gated.kept] = np.nan
    return markers, gated.kept, gated, radius_px


def _plausible(pred_px: np.ndarray, columns: int) -> bool:
    """A layout a camera above the cell can see: at each column the row and column directions
    near perpendicular, and every spacing within a factor of 2 of the median (a grid sheared by
    a whole column, or one that a fit to too few markers folds, is not)."""
    rows = pred_px.reshape(2, columns, 2)
    along = np.diff(rows, axis=1)  # (2, C - 1, 2) between neighbours of a row
    across = rows[1] - rows[0]  # (C, 2) between the rows
    steps = np.concatenate([np.linalg.norm(along, axis=2).ravel(), np.linalg.norm(across, axis=1)])
    if not np.isfinite(steps).all() or steps.min() <= 0:
        return False
    mid = float(np.median(steps))
    ends = [(0, 0), (columns - 1, columns - 2)]  # (column, its row step) at both ends
    cos = [
        abs(along[0, a] @ across[c]) / (np.linalg.norm(along[0, a]) * np.linalg.norm(across[c]))
        for c, a in ends
    ]
    return bool(max(cos) < MAX_GRID_COS and (steps / mid).min() > 0.5 and (steps / mid).max() < 2)


def _spacing_px(pred_px: np.ndarray, columns: int) -> float:
    """Median distance (px) between neighbouring markers of a row."""
    rows = pred_px.reshape(2, columns, 2)
    return float(np.median(np.linalg.norm(np.diff(rows, axis=1), axis=2)))


def _model_candidates(search: _Search, model: MarkerUNet) -> list[Candidate]:
    """The U-Net's blobs over the whole image (at cfg.detect_width_px) as candidates."""
    cfg = search.cfg
    small, scale = reduced_gray(search.image, cfg.detect_width_px)
    heat = marker_heatmap(model, normalise_gray(small), cfg.tile_px, cfg.tile_overlap_px)
    return heatmap_candidates(heat, scale, cfg.heatmap_threshold, cfg.max_candidates)


def _merge(first: list[Candidate], more: list[Candidate], radius_px: float) -> list[Candidate]:
    """first, plus those of more farther than a marker radius from all of first."""
    have = np.array([[c.u_px, c.v_px] for c in first]).reshape(-1, 2)
    extra = [
        c
        for c in more
        if len(have) == 0 or np.hypot(*(have - (c.u_px, c.v_px)).T).min() > radius_px
    ]
    return first + extra


def _look_again(search, model, markers, found, gated: GatedFit, radius_px: float) -> np.ndarray:
    """Each marker not found (or rejected), in the image where the layout puts it: found at the
    saddle there if it is clear and agrees with the layout within the gate; found faint (partly
    covered) if the U-Net sees a marker there and a saddle that is not clear lies within the
    gate, or, when enough clear markers make the layout sure, the quadrants meet within the gate
    (a cover can hide most of the saddle's ring and pull its symmetric centre away); otherwise
    placed by the layout and not found (recovered). Returns which markers were found faint
    (their saddles sit off centre)."""
    cfg = search.cfg
    w, h = search.size
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    predicted = gated.predicted_px(layout)
    inside = (predicted >= 0).all(axis=1) & (predicted[:, 0] < w) & (predicted[:, 1] < h)
    faint = np.zeros(len(found), bool)
    sure = int(found.sum()) >= cfg.min_markers_distortion  # _settle_faint will place them
    for m in np.nonzero(~found & inside)[0]:
        u, v = predicted[m]
        markers[m] = (u, v)
        taken = markers[found]
        if len(taken) and np.hypot(*(taken - (u, v)).T).min() < 2 * radius_px:
            continue  # another marker is there: the fit cannot be right about this one
        saddle = refine_in_window(search.image, u, v, radius_px)
        clear = saddle is not None and _is_clear(search.image, saddle, radius_px)
        off_px = np.inf if saddle is None else np.hypot(saddle[0] - u, saddle[1] - v)
        if clear and saddle is not None:  # a clear one off the layout is a wrong one
            if off_px <= gated.gate_px:
                markers[m], found[m] = saddle[:2], True
        elif saddle is not None and off_px <= gated.gate_px and saddle[2] >= MIN_SADDLE_SCORE:
            markers[m], faint[m] = saddle[:2], True
        elif sure:  # the layout is sure: the quadrants meeting where it says will do
            corner = corner_in_window(search.image, u, v, radius_px)
            if corner is not None and np.hypot(corner[0] - u, corner[1] - v) <= gated.gate_px:
                markers[m], faint[m] = corner, True
    if faint.any():
        t0 = time.perf_counter()
        faint[faint] = _model_sees(search, model, predicted[faint], radius_px)
        search.timed(t0)
        found |= faint
        markers[~found & inside] = predicted[~found & inside]
    return faint


def _settle_faint(search: _Search, markers, found, faint, radius_px: float) -> None:
    """Faint markers placed where the lens and layout fitted to the clear ones put them (the
    cover pulls a saddle off centre), when there are enough clear ones for the lens; one whose
    saddle lies farther than the gate from that place is placed there but not found."""
    cfg = search.cfg
    clear = found & ~faint
    if not faint.any() or clear.sum() < cfg.min_markers_distortion:
        return
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    spacing_px = radius_px * cfg.marker_spacing_mm / cfg.marker_radius_mm
    gated = gate_fit(layout, np.nan_to_num(markers), clear, search.size, spacing_px)
    predicted = gated.predicted_px(layout)
    near = np.linalg.norm(predicted - np.nan_to_num(markers), axis=1) <= gated.gate_px
    markers[faint] = predicted[faint]
    found[faint & ~near] = False  # the saddle is not this marker's: placed, not found


def _is_clear(image: np.ndarray, saddle: tuple[float, float, float], radius_px: float) -> bool:
    """A clear cross-hair: a strong saddle and point-symmetric around it."""
    u, v, score = saddle
    return score >= MIN_SNAP_SCORE and asymmetry_in_window(image, u, v, radius_px) <= (
        MAX_CLEAR_ASYMMETRY
    )


def _model_sees(search: _Search, model: MarkerUNet, at_px: np.ndarray, radius_px: float):
    """Whether the U-Net sees a marker centred at each full-resolution point (N,) bool."""
    r_small = radius_px * search.scale
    half = int(np.ceil(MODEL_WINDOW_RADII * r_small))
    centres = (at_px + 0.5) * search.scale - 0.5
    heat = window_heat(model, search.model_input(), centres, half)
    c = heat.shape[1] // 2
    near = int(np.ceil(0.5 * r_small))
    core = heat[:, c - near : c + near + 1, c - near : c + near + 1]
    return core.reshape(len(at_px), -1).max(axis=1) >= MODEL_HEAT


def _result(markers, found, search: _Search, n_cands: int) -> MarkerResult:
    """The final lens and homography from the markers found (distortion from enough of them)."""
    cfg = search.cfg
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    w, h = search.size
    if cfg.fit_distortion and found.sum() >= cfg.min_markers_distortion:
        lens, homography, residual_px = fit_lens(layout[found], markers[found], w, h)
    else:
        lens = Lens.nominal(w, h)
        homography = _homography(layout[found], markers[found])
        err = project(homography, layout[found]) - markers[found]
        residual_px = float(np.sqrt((err**2).sum(axis=1).mean()))
    return MarkerResult(markers, found, ~found, residual_px, homography, n_cands, lens)


def _homography(model_mm: np.ndarray, image_px: np.ndarray) -> np.ndarray:
    """Least-squares homography mm -> px."""
    h, _ = cv2.findHomography(model_mm, image_px, 0)
    return h
