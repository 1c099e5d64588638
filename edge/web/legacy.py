"""Blueprint of the original demo's endpoint, kept so its AGV client works unchanged: it answers
in the original server's frame and numbering (its `area_finder.find_area`), not in ours.

The original numbered the squares from the +x end of the marker row the paths reach, measured x
from that end back toward M0 and y from the far marker row toward the paths, and gave the
confidence in percent. With N destinations of side S (marker_spacing_mm) and a marker row
(marker_columns - 1) x S long:

    storageId s  = destination N + 1 - s
    xcoordinate  = (marker_columns - 1) S - x        (x, y: our cell frame)
    ycoordinate  = S - y
    confidence   = 100 x our confidence

When EdgeConfig.api_token (EDGE_API_TOKEN) is set, this endpoint needs the token like every
other route; the original AGV client sends none, so it works only with the token unset.
"""

from __future__ import annotations

from flask import Blueprint, Response, jsonify, request

from edge.config import EdgeConfig
from edge.errors import UnknownDestinationError
from edge.vision.droppoint import DropPoint
from edge.web.allow_list import allowed_camera_url
from edge.web.params import check_names, required_int
from edge.web.refused import run_logged
from edge.web.service_access import service

bp = Blueprint("legacy", __name__, url_prefix="/AI_Service")
# what the original robot sends; cameraId chose among the original's cameras, and is ignored
PARAMETERS = ("storageId", "cameraHostname", "cameraId")


def destination_of_storage(storage_id: int, cfg: EdgeConfig) -> int:
    """Our destination for the original's storageId; UnknownDestinationError out of 1..N."""
    n = cfg.destinations
    if not 1 <= storage_id <= n:
        raise UnknownDestinationError(f"storageId {storage_id} does not exist (valid: 1..{n})")
    return n + 1 - storage_id


def seed_point_mm(x_mm: float, y_mm: float, cfg: EdgeConfig) -> tuple[float, float]:
    """A cell-frame point in the original's frame: x from the row's far end, y from the far row."""
    row_mm = cfg.marker_spacing_mm * (cfg.marker_columns - 1)
    return row_mm - x_mm, cfg.marker_spacing_mm - y_mm


def seed_answer(drop: DropPoint, confidence: float, cfg: EdgeConfig) -> dict[str, float]:
    """The original's response body for a drop point in our cell frame."""
    x, y = seed_point_mm(drop.x_mm, drop.y_mm, cfg)
    return {
        "xcoordinate": round(x, 2),
        "ycoordinate": round(y, 2),
        "radius-mm": round(drop.radius_mm, 2),
        "confidence": round(100.0 * confidence, 2),
    }


@bp.get("/compute_deliveryInformation")
def compute_delivery_information() -> Response:
    """{"xcoordinate", "ycoordinate", "radius-mm", "confidence"} for storageId=s, all in the
    original's frame, numbering and percent."""
    check_names(request.args, PARAMETERS)
    svc = service()
    destination = destination_of_storage(required_int(request.args, "storageId"), svc.cfg)
    hostname = request.args.get("cameraHostname", "")
    url = allowed_camera_url(hostname, svc.cfg) if hostname else None  # raises before a fetch
    outcome = run_logged(
        svc, svc.camera_bytes(url), destination, (), "/AI_Service/compute_deliveryInformation"
    )
    chosen = outcome.result.chosen
    return jsonify(seed_answer(chosen.drop, chosen.confidence, svc.cfg))
