"""What the calibrated confidence of a destination's answer is computed from: measures of the
marker fit, the segmentation and the drop area, each in mm on the floor or in relative units, so
that the same answer measures the same at any camera resolution."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from edge.config import EdgeConfig
from edge.vision.droppoint import DropPoint
from edge.vision.layout import layout_mm
from edge.vision.markers import MarkerResult
from edge.vision.rectify import TopView, corner_indices, local_mm_to_top_px, topview_for

OUTLINE_STEP_MM = 1.0  # the outline is checked at points this far apart
ACROSS_MM = 4.0  # grey levels compared this far inside and outside the outline (past the blur)
BORDER_CLEAR_MM = 2.0  # outline this close to the square's edge or a marker's disc: not checked
SUPPORTED_SHARE = 0.5  # a paper edge keeps at least this share of the paper's log contrast
CONTACT_MM = 3.0  # outline this close to the inscribed circle is where the circle touches it
FIT_NOISE_PX = 0.5  # a right fit's residual at any resolution: the markers' localisation noise


@dataclass(frozen=True)
class ConfidenceFeatures:
    """The measured quantities of one destination's answer."""

    fit_residual_mm: float  # the layout fit's RMS residual beyond FIT_NOISE_PX, mm on the floor
    drop_shift_mm: float  # how far the drop point moves with the corners where the fit puts them
    recovered_corners: int  # the destination's corner markers placed from the layout (0..4)
    contrast: float  # 1 - paper / floor light around it (the segmentation's), 0..1
    outline_support: float  # share of the outline that has a paper edge across it, 0..1
    contact_support: float  # the same where the inscribed circle touches the outline, 0..1
    clearance_margin_mm: float  # inscribed radius minus the object's radius
    ridge_length_mm: float  # length of the set of near-optimal centres

    def as_dict(self) -> dict[str, float]:
        """The features by name (as the calibration file names them)."""
        return {k: float(v) for k, v in asdict(self).items()}


def px_per_mm(markers: MarkerResult, destination: int, cfg: EdgeConfig) -> float:
    """The photo's scale at destination k: mean side of its corner markers' quadrilateral (px)
    over the marker spacing (mm)."""
    corners = markers.markers_px[list(corner_indices(destination, cfg.marker_columns))]
    sides = np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)
    return float(np.mean(sides)) / cfg.marker_spacing_mm


def drop_shift_mm(
    markers: MarkerResult,
    destination: int,
    local_mm: tuple[float, float],
    cfg: EdgeConfig,
    view: TopView | None = None,
) -> float:
    """Distance (mm) between the drop point and where the same photo point lands in the top
    view drawn from the corners where the fitted layout puts them instead of where they were
    found: a marker that the fit disagrees with moves the answer by about this much (view: the
    top view from where they were found, if already made)."""
    idx = list(corner_indices(destination, cfg.marker_columns))
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)[idx]
    q = np.c_[layout, np.ones(len(layout))] @ markers.homography.T
    fitted = markers.markers_px.copy()
    fitted[idx] = markers.lens.distort(q[:, :2] / q[:, 2:3])
    found = (
        view
        if view is not None
        else topview_for(markers.markers_px, markers.lens, destination, cfg)
    )
    placed = topview_for(fitted, markers.lens, destination, cfg)
    top = local_mm_to_top_px(np.array([local_mm]), cfg)[0]
    und = found.homography @ np.array([top[0], top[1], 1.0])
    back = np.linalg.solve(placed.homography, und)
    s = cfg.topview_px_per_mm
    return float(np.hypot(*(back[:2] / back[2] - top))) / s


def supported_points(
    gray_top: np.ndarray, polygon_mm: BaseGeometry, contrast: float, cfg: EdgeConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The checked outline points (local mm: away from the square's edge and the markers' discs,
    and where the area and the floor are both wider than ACROSS_MM) and whether each has a
    paper edge across it: the top view ACROSS_MM inside darker than outside by at least
    SUPPORTED_SHARE of the paper's log contrast. An outline drawn along a shadow's soft edge, or
    through the floor, has no such step."""
    points, normals = _outline_points(polygon_mm, cfg)
    ins, outs = points - ACROSS_MM * normals, points + ACROSS_MM * normals
    # where the area (or the floor) is thinner than that, its other side is not what is seen
    wide = shapely.contains_xy(polygon_mm, ins[:, 0], ins[:, 1]) & ~shapely.contains_xy(
        polygon_mm, outs[:, 0], outs[:, 1]
    )
    if not wide.any():
        return np.zeros((0, 2)), np.zeros(0, bool)
    inside = _sample(gray_top, ins[wide], cfg)
    outside = _sample(gray_top, outs[wide], cfg)
    step = np.log(np.maximum(outside, 1.0)) - np.log(np.maximum(inside, 1.0))
    paper_log_contrast = -np.log(1.0 - float(np.clip(contrast, 0.0, 0.95)))
    return points[wide], step >= SUPPORTED_SHARE * paper_log_contrast


def outline_support(
    gray_top: np.ndarray, polygon_mm: BaseGeometry, contrast: float, cfg: EdgeConfig
) -> float:
    """Share of the checked outline points with a paper edge across them (1.0 when none is
    checked)."""
    _, supported = supported_points(gray_top, polygon_mm, contrast, cfg)
    return float(supported.mean()) if supported.size else 1.0


def contact_support(
    points_mm: np.ndarray, supported: np.ndarray, centre_mm: tuple[float, float], radius_mm: float
) -> float:
    """Share of the checked outline points within CONTACT_MM of the inscribed circle (where it
    touches the outline, which places the drop point) that have a paper edge across them; 1.0
    when none is checked there."""
    if not supported.size:
        return 1.0
    d = np.hypot(points_mm[:, 0] - centre_mm[0], points_mm[:, 1] - centre_mm[1])
    near = d <= radius_mm + CONTACT_MM
    return float(supported[near].mean()) if near.any() else 1.0


def _outline_points(polygon_mm: BaseGeometry, cfg: EdgeConfig) -> tuple[np.ndarray, np.ndarray]:
    """Points of every ring (local mm) every OUTLINE_STEP_MM, with their outward unit normals,
    except those near the square's edge or a corner marker's disc."""
    side = cfg.marker_spacing_mm
    points, normals = [], []
    for part in getattr(polygon_mm, "geoms", [polygon_mm]):
        if not isinstance(part, Polygon) or part.is_empty:
            continue
        dense = shapely.segmentize(orient(part, 1.0), OUTLINE_STEP_MM)
        for ring in [dense.exterior, *dense.interiors]:
            xy = np.asarray(ring.coords)[:-1, :2]
            if len(xy) < 3:
                continue
            tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
            length = np.linalg.norm(tangent, axis=1, keepdims=True)
            # outward: the right of the direction of travel (exterior CCW, holes CW)
            normal = np.c_[tangent[:, 1], -tangent[:, 0]] / np.maximum(length, 1e-9)
            points.append(xy)
            normals.append(normal)
    if not points:
        return np.zeros((0, 2)), np.zeros((0, 2))
    p, n = np.concatenate(points), np.concatenate(normals)
    lo = cfg.edge_margin_mm + BORDER_CLEAR_MM
    inside = ((p > lo) & (p < side - lo)).all(axis=1)
    corners = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    to_corner = np.min(np.linalg.norm(p[:, None, :] - corners[None], axis=2), axis=1)
    keep = inside & (to_corner > cfg.marker_exclusion_mm + BORDER_CLEAR_MM)
    return p[keep], n[keep]


def _sample(gray_top: np.ndarray, pts_mm: np.ndarray, cfg: EdgeConfig) -> np.ndarray:
    """Bilinear grey levels of the top view at local-mm points (border replicated)."""
    px = local_mm_to_top_px(pts_mm, cfg).astype(np.float32)
    got = cv2.remap(
        np.ascontiguousarray(gray_top, np.float32),
        px[:, 0].reshape(-1, 1),
        px[:, 1].reshape(-1, 1),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return np.asarray(got, np.float64).ravel()


def destination_features(
    markers: MarkerResult,
    destination: int,
    gray_top: np.ndarray,
    polygon_mm: BaseGeometry,
    contrast: float,
    drop: DropPoint,
    cfg: EdgeConfig,
    view: TopView | None = None,
) -> ConfidenceFeatures:
    """The features of destination k's answer (markers in full-resolution px: the fit's
    residual in mm is its excess over the localisation noise, in px, over the photo's px per mm
    there; view: destination k's top view from those markers, if already made)."""
    recovered = int(markers.recovered[list(corner_indices(destination, cfg.marker_columns))].sum())
    scale = max(px_per_mm(markers, destination, cfg), 1e-9)
    x0 = cfg.marker_spacing_mm * (destination - 1)
    local = (drop.x_mm - x0, drop.y_mm)
    points, supported = supported_points(gray_top, polygon_mm, contrast, cfg)
    return ConfidenceFeatures(
        fit_residual_mm=max(float(markers.residual_px) - FIT_NOISE_PX, 0.0) / scale,
        drop_shift_mm=drop_shift_mm(markers, destination, local, cfg, view),
        recovered_corners=recovered,
        contrast=float(contrast),
        outline_support=float(supported.mean()) if supported.size else 1.0,
        contact_support=contact_support(points, supported, local, drop.radius_mm),
        clearance_margin_mm=float(drop.radius_mm - cfg.object_radius_mm),
        ridge_length_mm=float(drop.ridge_length_mm),
    )
