"""Blueprint /v1/requests: the last requests (for the dashboard) and their drawings."""

from __future__ import annotations

from flask import Blueprint, Response, jsonify

from edge.errors import EdgeError
from edge.vision.visualize import encode_png, render, render_failure
from edge.web.failed_drawing import found_before_failure
from edge.web.service_access import service

bp = Blueprint("requests_log", __name__, url_prefix="/v1/requests")
# the pipeline's own refusals of a photo: their drawing shows what was found before them
PIPELINE_REFUSALS = frozenset(
    {"markers_not_found", "orientation_unknown", "no_drop_area", "area_too_small", "low_confidence"}
)


class UnknownRequestError(EdgeError):
    """A request id that the log does not hold (never seen, or dropped as too old)."""

    code = "unknown_request"
    status = 404


@bp.get("")
def list_requests() -> Response:
    """Summaries of the last requests, newest first."""
    return jsonify({"requests": service().log.summaries()})


@bp.get("/<request_id>/visualization")
def request_visualization(request_id: str) -> Response:
    """The drawing of a logged request (PNG); a failed one shows what was found before the
    failure."""
    svc = service()
    record = svc.log.get(request_id)
    small = record.image_small_bgr() if record is not None else None
    if record is None or small is None:
        raise UnknownRequestError(f"request {request_id!r} is not in the log (or has no image)")
    error = record.summary.get("error")
    message = f"{error['code']}: {error['message']}" if error else ""
    if record.result is None and error and error["code"] in PIPELINE_REFUSALS:
        markers, candidates = found_before_failure(small, svc, record.summary.get("query"))
        drawn = render_failure(small, markers, candidates, svc.cfg, 1.0, message)
    else:
        drawn = render(small, record.scale, record.result, svc.cfg, None, message)
    return Response(encode_png(drawn), mimetype="image/png")
