"""The delivery computation: markers, then per destination top view, segmentation and drop
point, then the choice of destination (docs/http-api.md). The photo may come decoded
at a reduced scale (image_scale reduced px per camera px); the answer's pixels are the camera's."""

from __future__ import annotations

import time
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.errors import AreaTooSmallError, NoDropAreaError, UnknownDestinationError
from edge.vision.confidence import confidence, low_confidence_error
from edge.vision.confidence_features import ConfidenceFeatures, destination_features
from edge.vision.droppoint import DropPoint, drop_point
from edge.vision.markers import MarkerResult
from edge.vision.model import MarkerUNet
from edge.vision.orientation import orient_markers
from edge.vision.rectify import TopView, topview, topview_for
from edge.vision.reduced import markers_at_scale
from edge.vision.segment import AreaSegmentation, segment_area
from edge.vision.warm_markers import WarmMarkers, locate_markers


@dataclass
class DestinationResult:
    """Drop point (cell frame, mm) of one destination that holds a drop area."""

    destination: int
    drop: DropPoint  # cell frame
    confidence: float
    fits_object: bool
    segmentation: AreaSegmentation
    view: TopView
    features: ConfidenceFeatures | None = None  # what the confidence was computed from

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
    markers: MarkerResult  # camera (full-resolution) px
    image_size: tuple[int, int]  # the camera's (width, height), whatever the decoded scale
    timings_ms: dict[str, float] = field(default_factory=dict)
    warm: WarmMarkers | None = None  # markers to re-check in the next photo of this size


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
    image_bgr: np.ndarray,
    markers: MarkerResult,
    k: int,
    cfg: EdgeConfig,
    image_scale: float = 1.0,
    timings_ms: dict[str, float] | None = None,
) -> DestinationResult | None:
    """Drop point of destination k, or None if it holds no drop area; the markers are in
    full-resolution px, the image may be that photo resized by image_scale. Adds the time of
    its stages to timings_ms (topview_ms, segment_ms, drop_point_ms) when given."""
    spent = timings_ms if timings_ms is not None else {}
    t0 = time.perf_counter()
    view = topview_for(markers.markers_px, markers.lens, k, cfg)
    sampled = view if image_scale == 1.0 else view.scaled(image_scale)
    gray_top = topview(image_bgr, sampled)
    t1 = time.perf_counter()
    seg = segment_area(gray_top, cfg)
    t2 = time.perf_counter()
    _add(spent, {"topview_ms": t1 - t0, "segment_ms": t2 - t1})
    if seg is None or seg.polygon_mm.is_empty:
        return None
    local = drop_point(seg.polygon_mm, cfg.drop_tolerance_mm)
    x0 = cfg.marker_spacing_mm * (k - 1)
    drop = DropPoint(local.x_mm + x0, local.y_mm, local.radius_mm, local.ridge_length_mm)
    features = destination_features(
        markers, k, gray_top, seg.polygon_mm, seg.contrast, drop, cfg, view
    )
    conf = confidence(features)
    _add(spent, {"drop_point_ms": time.perf_counter() - t2})
    fits = drop.radius_mm >= cfg.object_radius_mm
    return DestinationResult(k, drop, conf, fits, seg, view, features)


def choose(
    candidates: list[DestinationResult], cfg: EdgeConfig, checked: Iterable[int] = ()
) -> DestinationResult:
    """The lowest-numbered destination whose area fits the object with a confidence of at
    least min_confidence; typed error otherwise."""
    if not candidates:
        raise NoDropAreaError(f"no drop area found in the destinations checked {list(checked)}")
    fitting = [c for c in candidates if c.fits_object]
    if not fitting:
        best = max(candidates, key=lambda c: c.drop.radius_mm)
        raise AreaTooSmallError(
            f"largest clearance {best.drop.radius_mm:.1f} mm (destination {best.destination}) "
            f"is below the object's radius {cfg.object_radius_mm:.1f} mm"
        )
    confident = [c for c in fitting if c.confidence >= cfg.min_confidence]
    if not confident:
        raise low_confidence_error(fitting, cfg.min_confidence)
    return min(confident, key=lambda c: c.destination)


def analyse_destinations(
    image_bgr: np.ndarray,
    markers: MarkerResult,
    wanted: list[int],
    cfg: EdgeConfig,
    image_scale: float = 1.0,
) -> tuple[list[DestinationResult | None], dict[str, float]]:
    """analyse_destination for each wanted destination, on cfg.destination_threads threads
    (OpenCV and shapely release the GIL), and their stage times summed over destinations."""
    spent: list[dict[str, float]] = [{} for _ in wanted]

    def one(i: int) -> DestinationResult | None:
        return analyse_destination(image_bgr, markers, wanted[i], cfg, image_scale, spent[i])

    threads = min(cfg.destination_threads, len(wanted))
    if threads > 1:
        with ThreadPoolExecutor(threads) as pool:
            found = list(pool.map(one, range(len(wanted))))
    else:
        found = [one(i) for i in range(len(wanted))]
    total: dict[str, float] = {}
    for part in spent:
        for key, ms in part.items():
            total[key] = total.get(key, 0.0) + ms
    return found, total


def _add(timings_ms: dict[str, float], spent_s: dict[str, float]) -> None:
    """Add durations (s) to a dict of stage times (ms)."""
    for key, seconds in spent_s.items():
        timings_ms[key] = timings_ms.get(key, 0.0) + seconds * 1e3


def compute_delivery(
    image_bgr: np.ndarray,
    model: MarkerUNet,
    cfg: EdgeConfig,
    destination: int | None = None,
    exclude: Iterable[int] = (),
    *,
    image_scale: float = 1.0,
    full_size: tuple[int, int] | None = None,
    warm: WarmMarkers | None = None,
) -> DeliveryResult:
    """Delivery information for a BGR photo of the destinations, decoded at image_scale of the
    camera's full_size (default: the image's own size); warm: the last request's markers, which
    are re-checked before the full marker search (DeliveryResult.warm is the next state)."""
    wanted = destinations_to_check(cfg, destination, exclude)
    t0 = time.perf_counter()
    gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY) if image_bgr.ndim == 3 else image_bgr
    found_px, next_warm = locate_markers(image_bgr, model, cfg, warm, gray)  # decoded image px
    t1 = time.perf_counter()
    found_px = orient_markers(gray, found_px, cfg)  # photo order -> the cell's M0..M9
    markers = found_px if image_scale == 1.0 else markers_at_scale(found_px, 1.0 / image_scale)
    t_oriented = time.perf_counter()
    found, stages = analyse_destinations(gray, markers, wanted, cfg, image_scale)
    candidates = [c for c in found if c is not None]
    t2 = time.perf_counter()
    chosen = choose(candidates, cfg, wanted)
    timings = dict(markers.timings_ms)
    timings.update(
        {
            "markers_ms": (t1 - t0) * 1e3,
            "orientation_ms": (t_oriented - t1) * 1e3,
            **stages,
            "destinations_ms": (t2 - t_oriented) * 1e3,
        }
    )
    h, w = image_bgr.shape[:2]
    size = full_size or (w, h)
    return DeliveryResult(chosen, candidates, markers, size, timings, next_warm)
