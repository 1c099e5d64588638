"""Blueprint of the original demo's endpoint, kept so its AGV client works unchanged.

When EdgeConfig.api_token (EDGE_API_TOKEN) is set, this endpoint needs the token like every
other route; the original AGV client sends none, so it works only with the token unset.
"""

from __future__ import annotations

from flask import Blueprint, Response, jsonify, request

from edge.serve.acquire import legacy_camera_url
from edge.vision.pipeline import destinations_to_check
from edge.web.errors import request_id
from edge.web.params import required_int
from edge.web.service_access import service

bp = Blueprint("legacy", __name__, url_prefix="/AI_Service")


@bp.get("/compute_deliveryInformation")
def compute_delivery_information() -> Response:
    """{"xcoordinate", "ycoordinate", "radius-mm", "confidence"} for storageId=k (cell frame)."""
    storage = required_int(request.args, "storageId")
    svc = service()
    destinations_to_check(svc.cfg, storage, ())
    hostname = request.args.get("cameraHostname", "")
    url = legacy_camera_url(hostname, svc.cfg) if hostname else None  # raises before any fetch
    outcome = svc.run(
        svc.camera_bytes(url), storage, (), request_id(), "/AI_Service/compute_deliveryInformation"
    )
    chosen = outcome.result.chosen
    return jsonify(
        {
            "xcoordinate": round(chosen.drop.x_mm, 2),
            "ycoordinate": round(chosen.drop.y_mm, 2),
            "radius-mm": round(chosen.drop.radius_mm, 2),
            "confidence": chosen.confidence,
        }
    )
