"""Blueprint /v1/delivery: the delivery information (JSON), from the camera or an upload,
and its visualization (PNG)."""

from __future__ import annotations

from typing import Any

from flask import Blueprint, Response, jsonify, request

from edge.errors import BadParameterError
from edge.serve.service import Outcome, log_image
from edge.vision.pipeline import destinations_to_check
from edge.vision.visualize import encode_png, render
from edge.web.params import check_names, int_list, optional_int
from edge.web.refused import run_logged
from edge.web.service_access import service
from edge.web.upload import upload_bytes

bp = Blueprint("delivery", __name__, url_prefix="/v1")
PARAMETERS = ("destination", "exclude")


def delivery_json(outcome: Outcome) -> dict[str, Any]:
    """The 200 body (docs/http-api.md)."""
    res = outcome.result
    chosen = res.chosen.as_json()
    return {
        "destination": chosen["destination"],
        "drop_point_mm": chosen["drop_point_mm"],
        "radius_mm": chosen["radius_mm"],
        "ridge_length_mm": chosen["ridge_length_mm"],
        "confidence": chosen["confidence"],
        "candidates": [c.as_json() for c in res.candidates],
        "markers_px": res.markers.as_json(),
        "markers_recovered": [int(i) for i, r in enumerate(res.markers.recovered) if r],
        "marker_fit_residual_px": round(res.markers.residual_px, 3),
        "image_size": list(res.image_size),
        "timings_ms": outcome.timings_ms,
        "request_id": outcome.request_id,
    }


def _run(endpoint: str) -> Outcome:
    """Parse the query, take the image (camera or body) and run the pipeline (raises the
    request's EdgeError, answered by the app's error handler)."""
    check_names(request.args, PARAMETERS)
    destination = optional_int(request.args, "destination")
    exclude = int_list(request.args, "exclude")
    svc = service()
    destinations_to_check(svc.cfg, destination, exclude)  # 404 before any camera access
    if destination is not None and destination in exclude:
        raise BadParameterError(
            f"destination={destination} is also in exclude={request.args['exclude']!r}: "
            "ask for one destination, or exclude some, not both for the same one"
        )
    if request.method == "POST":
        body = upload_bytes(request, svc.cfg.max_image_bytes)
        source = lambda: body  # noqa: E731
    else:
        source = svc.camera_bytes()
    return run_logged(svc, source, destination, exclude, endpoint)


@bp.route("/delivery", methods=["GET", "POST"])
def delivery() -> Response:
    """Delivery information for the current camera image (GET) or an uploaded image (POST)."""
    outcome = _run("/v1/delivery")
    return jsonify(delivery_json(outcome))


@bp.route("/delivery/visualization", methods=["GET", "POST"])
def visualization() -> Response:
    """The same computation drawn on the image (PNG); errors are JSON as everywhere (the failed
    request's drawing stays available at /v1/requests/<id>/visualization)."""
    outcome = _run("/v1/delivery/visualization")
    record = service().log.get(outcome.request_id)
    small = record.image_small_bgr() if record is not None else None
    if record is None or small is None:  # dropped from the log by newer requests: resize again
        small, scale = log_image(outcome.image_bgr, outcome.image_scale)
    else:
        scale = record.scale
    full = outcome.image_bgr if outcome.image_scale == 1.0 else None  # else the small copy's view
    png = encode_png(render(small, scale, outcome.result, service().cfg, full))
    return Response(png, mimetype="image/png")
