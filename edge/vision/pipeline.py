"""The delivery computation: markers, then per destination top view, segmentation and drop
point, then the choice of destination (DESIGN.md sections 5 and 7)."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from edge.config import EdgeConfig
from edge.errors import AreaTooSmallError, NoDropAreaError, UnknownDestinationError
from edge.vision.confidence import confidence
from edge.vision.droppoint import DropPoint, drop_point
from edge.vision.markers import MarkerResult, detect_markers
from edge.vision.model import MarkerUNet
from edge.vision.orientation import orient_markers
from edge.vision.rectify import TopView, corner_indices, topview, topview_for
from edge.vision.segment import AreaSegmentation, segment_area


@dataclass
class DestinationResult:
    """Drop point (cell frame, mm) of one destination that holds a drop area."""

    destination: int
    drop: DropPoint  # cell frame
    confidence: float
    fits_object: bool
    segmentation: AreaSegmentation
    view: TopView

    def as_json(self) -> dict:
        """The candidate entry of the HTTP response."""
        return {
            "destination": self.destination,
            "drop_point_mm": {"x": round(self.drop.x_mm, 2), "y": round(self.drop.y_mm, 2)},
            "radius_mm": round(self.drop.radius_mm, 2),
            "ridge_length_mm": round(self.drop.ridge_length_mm, 2),
            "confidence": self.confidence,
        }


@dataclass
class DeliveryResult:
    """The chosen destination, all candidates, the markers and the stage timings."""

    chosen: DestinationResult
    candidates: list[DestinationResult]
    markers: MarkerResult
    image_size: tuple[int, int]
    timings_ms: dict[str, float] = field(default_factory=dict)


def destinations_to_check(
    cfg: EdgeConfig, destination: int | None, exclude: Iterable[int]
) -> list[int]:
    """The destinations to look at; UnknownDestinationError for a number out of range."""
    excluded = set(exclude)
    for k in ([destination] if destination is not None else []) + sorted(excluded):
        if not 1 <= k <= cfg.destinations:
            raise UnknownDestinationError(
                f"destination {k} does not exist (valid: 1..{cfg.destinations})"
            )
    wanted = [destination] if destination is not None else range(1, cfg.destinations + 1)
    return [k for k in wanted if k not in excluded]


def analyse_destination(
    image_bgr: np.ndarray, markers: MarkerResult, k: int, cfg: EdgeConfig
) -> DestinationResult | None:
    """Drop point of destination k, or None if it holds no drop area."""
    view = topview_for(markers.markers_px, markers.lens, k, cfg)
    seg = segment_area(topview(image_bgr, view), cfg)
    if seg is None or seg.polygon_mm.is_empty:
        return None
    local = drop_point(seg.polygon_mm, cfg.drop_tolerance_mm)
    x0 = cfg.marker_spacing_mm * (k - 1)
    drop = DropPoint(local.x_mm + x0, local.y_mm, local.radius_mm, local.ridge_length_mm)
    recovered = int(markers.recovered[list(corner_indices(k, cfg.marker_columns))].sum())
    conf = confidence(
        markers.residual_px,
        recovered,
        seg.contrast,
        drop.radius_mm,
        cfg.object_radius_mm,
        cfg.min_contrast,
    )
    return DestinationResult(k, drop, conf, drop.radius_mm >= cfg.object_radius_mm, seg, view)


def choose(
    candidates: list[DestinationResult], cfg: EdgeConfig, checked: Iterable[int] = ()
) -> DestinationResult:
    """The lowest-numbered destination whose area fits the object; typed error otherwise."""
    if not candidates:
        raise NoDropAreaError(f"no drop area found in the destinations checked {list(checked)}")
    fitting = [c for c in candidates if c.fits_object]
    if not fitting:
        best = max(candidates, key=lambda c: c.drop.radius_mm)
        raise AreaTooSmallError(
            f"largest clearance {best.drop.radius_mm:.1f} mm (destination {best.destination}) "
            f"is below the object's radius {cfg.object_radius_mm:.1f} mm"
        )
    return min(fitting, key=lambda c: c.destination)


def compute_delivery(
    image_bgr: np.ndarray,
    model: MarkerUNet,
    cfg: EdgeConfig,
    destination: int | None = None,
    exclude: Iterable[int] = (),
) -> DeliveryResult:
    """Delivery information for a full-resolution BGR photo of the destinations."""
    wanted = destinations_to_check(cfg, destination, exclude)
    t0 = time.perf_counter()
    markers = detect_markers(image_bgr, model, cfg)
    t1 = time.perf_counter()
    markers = orient_markers(image_bgr, markers, cfg)  # photo order -> the cell's M0..M9
    t_oriented = time.perf_counter()
    found = [analyse_destination(image_bgr, markers, k, cfg) for k in wanted]
    candidates = [c for c in found if c is not None]
    t2 = time.perf_counter()
    chosen = choose(candidates, cfg, wanted)
    timings = dict(markers.timings_ms)
    timings.update(
        {
            "markers_ms": (t1 - t0) * 1e3,
            "orientation_ms": (t_oriented - t1) * 1e3,
            "destinations_ms": (t2 - t_oriented) * 1e3,
        }
    )
    h, w = image_bgr.shape[:2]
    return DeliveryResult(chosen, candidates, markers, (w, h), timings)
