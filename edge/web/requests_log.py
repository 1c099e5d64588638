"""Blueprint /v1/requests: the last requests (for the dashboard) and their drawings."""

from __future__ import annotations

from flask import Blueprint, Response, jsonify

from edge.errors import EdgeError
from edge.vision.visualize import encode_png, render
from edge.web.service_access import service

bp = Blueprint("requests_log", __name__, url_prefix="/v1/requests")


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
    """The drawing of a logged request (PNG)."""
    record = service().log.get(request_id)
    small = record.image_small_bgr() if record is not None else None
    if record is None or small is None:
        raise UnknownRequestError(f"request {request_id!r} is not in the log (or has no image)")
    error = record.summary.get("error")
    message = f"{error['code']}: {error['message']}" if error else ""
    png = encode_png(render(small, record.scale, record.result, service().cfg, None, message))
    return Response(png, mimetype="image/png")
