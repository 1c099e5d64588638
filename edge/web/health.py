"""Blueprint: /healthz and /openapi.json."""

from __future__ import annotations

from flask import Blueprint, Response, jsonify

from edge.serve.acquire import redacted
from edge.web.openapi import openapi_document
from edge.web.service_access import service

bp = Blueprint("health", __name__)


@bp.get("/healthz")
def healthz() -> Response:
    """200 when the model is loaded (the camera is checked per request)."""
    svc = service()
    return jsonify(
        {
            "status": "ok",
            "model_channels": list(svc.model.channels),
            "camera_url": redacted(svc.cfg.camera_url),
            # the cell layout this server assumes, so that a robot can check it against its map
            "layout": {
                "marker_spacing_mm": svc.cfg.marker_spacing_mm,
                "marker_columns": svc.cfg.marker_columns,
                "marker_radius_mm": svc.cfg.marker_radius_mm,
                "destinations": svc.cfg.destinations,
            },
        }
    )


@bp.get("/openapi.json")
def openapi() -> Response:
    """The OpenAPI 3.1 document of this server."""
    return jsonify(openapi_document())
