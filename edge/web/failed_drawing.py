"""What a failed request's drawing shows: the service keeps no partial result of a request that
failed, so the stages that ran before the failure (the marker search, the numbering from the
tape, each destination's analysis) run again on the logged copy of its photo, each as far as it
gets, when the drawing is asked for (not on the request's own path)."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from edge.errors import EdgeError
from edge.serve.service import EdgeService
from edge.vision.markers import MarkerResult
from edge.vision.orientation import orient_markers
from edge.vision.pipeline import DestinationResult, analyse_destinations, destinations_to_check
from edge.vision.warm_markers import locate_markers


def found_before_failure(
    image_bgr: np.ndarray, svc: EdgeService, query: dict[str, Any] | None
) -> tuple[MarkerResult | None, list[DestinationResult]]:
    """The markers (in the image's px; photo order if the numbering failed) and the candidate
    destinations of the request's query, as far as the stages get on this image."""
    cfg = svc.cfg
    gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
    try:
        found, _ = locate_markers(image_bgr, svc.model, cfg, None, gray)
    except EdgeError:
        return None, []
    try:
        markers = orient_markers(gray, found, cfg)
        q = query or {}
        wanted = destinations_to_check(cfg, q.get("destination"), q.get("exclude") or ())
        results, _ = analyse_destinations(gray, markers, wanted, cfg)
    except EdgeError:
        return found, []
    return markers, [r for r in results if r is not None]
