"""The OpenAPI 3.1 document of the edge server (the contract the tests validate against)."""

from __future__ import annotations

from typing import Any

INT_LIST_PATTERN = r"^( *[0-9]{1,18} *(, *[0-9]{1,18} *)*)?$"  # exclude=1,3 (edge.web.params)

_NUM = {"type": "number"}
_POINT = {
    "type": "object",
    "required": ["x", "y"],
    "properties": {"x": _NUM, "y": _NUM},
    "additionalProperties": False,
}
_CANDIDATE_PROPERTIES: dict[str, Any] = {
    "destination": {"type": "integer", "minimum": 1},
    "drop_point_mm": {"$ref": "#/components/schemas/PointMm"},
    "radius_mm": {"type": "number", "minimum": 0},
    "ridge_length_mm": {"type": "number", "minimum": 0},
    "confidence": {
        "type": "number",
        "minimum": 0,
        "maximum": 1,
        "description": "estimated probability that the drop point lies within 4 mm of the "
        "truth; the chosen destination's is at least min_confidence",
    },
}
_CANDIDATE = {
    "type": "object",
    "required": ["destination", "drop_point_mm", "radius_mm", "confidence"],
    "properties": _CANDIDATE_PROPERTIES,
}
_DELIVERY = {
    "type": "object",
    "required": [
        "destination",
        "drop_point_mm",
        "radius_mm",
        "confidence",
        "candidates",
        "markers_px",
        "image_size",
        "timings_ms",
        "request_id",
    ],
    "properties": {
        **_CANDIDATE_PROPERTIES,
        "candidates": {"type": "array", "items": {"$ref": "#/components/schemas/Candidate"}},
        "markers_px": {
            "type": "array",
            "minItems": 10,
            "maxItems": 10,
            "items": {
                "oneOf": [
                    {"type": "null"},
                    {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
                ]
            },
        },
        "markers_recovered": {"type": "array", "items": {"type": "integer"}},
        "marker_fit_residual_px": {"type": "number", "minimum": 0},
        "image_size": {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2},
        "timings_ms": {"type": "object", "additionalProperties": _NUM},
        "request_id": {"type": "string"},
    },
}
_LEGACY = {
    "type": "object",
    "description": "the original demo's answer, in its frame and numbering, not the cell frame",
    "required": ["xcoordinate", "ycoordinate", "radius-mm", "confidence"],
    "properties": {
        "xcoordinate": {
            "type": "number",
            "description": "mm from the +x end of the marker row the paths reach, toward M0: "
            "(marker_columns - 1) x marker_spacing_mm - x (1120 - x by default)",
        },
        "ycoordinate": {
            "type": "number",
            "description": "mm from the far marker row toward the paths: "
            "marker_spacing_mm - y (280 - y by default)",
        },
        "radius-mm": {"type": "number", "minimum": 0},
        "confidence": {
            "type": "number",
            "minimum": 0,
            "maximum": 100,
            "description": "percent: 100 x the confidence of /v1/delivery",
        },
    },
    "additionalProperties": False,
}
_LEGACY_DESCRIPTION = """The original demo's endpoint, answered as the original server answered
its robot: storageId s is destination N + 1 - s (N = destinations: storageId 1 is destination 4
by default), the drop point (x, y) of the cell frame is returned as xcoordinate =
(marker_columns - 1) x marker_spacing_mm - x and ycoordinate = marker_spacing_mm - y (1120 - x
and 280 - y by default), and the confidence is in percent. A storageId outside 1..N is 404
unknown_destination."""
_REASON = {
    "type": "object",
    "description": "a feature that pulled the confidence down (docs/confidence.md)",
    "required": ["feature", "value", "typical", "effect"],
    "properties": {
        "feature": {"type": "string"},
        "value": _NUM,
        "typical": {**_NUM, "description": "the feature in a typical good answer"},
        "effect": {**_NUM, "description": "change of the log-odds from the typical value's"},
    },
}
_ERROR = {
    "type": "object",
    "required": ["error"],
    "properties": {
        "error": {
            "type": "object",
            "required": ["code", "message", "request_id"],
            "properties": {
                "code": {"type": "string"},
                "message": {"type": "string"},
                "request_id": {"type": "string"},
                "threshold": {
                    **_NUM,
                    "description": "low_confidence only: the server's min_confidence",
                },
                "confidence": {
                    "type": "number",
                    "minimum": 0,
                    "maximum": 1,
                    "description": "low_confidence only: the best fitting candidate's",
                },
                "destination": {"type": "integer", "minimum": 1},
                "reasons": {"type": "array", "items": _REASON},
                "candidates": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "required": ["destination", "confidence"],
                        "properties": {
                            "destination": {"type": "integer", "minimum": 1},
                            "confidence": {"type": "number", "minimum": 0, "maximum": 1},
                        },
                    },
                },
            },
        }
    },
}
_REQUESTS = {
    "type": "object",
    "required": ["requests"],
    "properties": {
        "requests": {
            "type": "array",
            "items": {
                "type": "object",
                "required": [
                    "request_id",
                    "time",
                    "endpoint",
                    "destination",
                    "drop_point_mm",
                    "confidence",
                    "error",
                    "timings_ms",
                ],
                "properties": {
                    "worker_pid": {
                        "type": "integer",
                        "description": "the server process that served it: the log is shared "
                        "by all the workers of one gunicorn server",
                    },
                    "method": {
                        "type": "string",
                        "description": "a request refused before the computation only",
                    },
                    "status": {
                        "type": "integer",
                        "description": "a request refused before the computation only: its "
                        "HTTP status (400 bad_parameter, camera_not_allowed; 404; 414; 415 ...)",
                    },
                    "query_string": {
                        "type": "string",
                        "description": "a request refused before the computation only: the "
                        "query string as sent (at most 300 characters); its query is null",
                    },
                },
            },
        }
    },
}


def _query(
    name: str, description: str, required: bool = False, kind: str = "string", example: Any = None
) -> dict:
    """A query parameter object."""
    param = {
        "name": name,
        "in": "query",
        "required": required,
        "description": description,
        "schema": {"type": kind},
    }
    if example is not None:
        param["example"] = example
    return param


def _errors(*statuses: int) -> dict[str, Any]:
    """Error responses for the given statuses."""
    body = {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}
    return {str(s): {"description": "error", "content": body} for s in statuses}


def _json(ref: str) -> dict[str, Any]:
    """A 200 JSON response of a component schema."""
    return {
        "200": {
            "description": "ok",
            "content": {"application/json": {"schema": {"$ref": f"#/components/schemas/{ref}"}}},
        }
    }


_EXCLUDE = _query("exclude", "destinations already served, comma-separated, e.g. 1,3")
_EXCLUDE["schema"]["pattern"] = INT_LIST_PATTERN
_DESTINATION = _query("destination", "only this destination (1..4)", kind="integer", example=2)
_DEST_PARAMS = [_DESTINATION, _EXCLUDE]
_PNG = {"200": {"description": "PNG drawing", "content": {"image/png": {}}}}
_BINARY = {"schema": {"type": "string", "format": "binary", "minLength": 1}}
_UPLOAD = {
    "required": True,
    "description": "a JPEG or PNG photo: the body (also as image/jpg or image/pjpeg; the type "
    "only says an image, the bytes say which), or the one file of a multipart form "
    "(curl -F image=@photo.jpg); another type is 415 unsupported_media_type",
    "content": {
        "image/jpeg": _BINARY,
        "image/png": _BINARY,
        "application/octet-stream": _BINARY,
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["image"],
                "properties": {"image": {"type": "string", "format": "binary"}},
                "additionalProperties": False,
            },
            "encoding": {"image": {"contentType": "image/jpeg, image/png"}},
        },
    },
}
_ALL_ERRORS = (400, 401, 404, 413, 414, 422, 502, 504)
_HEALTH = {
    "type": "object",
    "required": ["status", "model_channels", "camera_url", "layout"],
    "properties": {
        "status": {"type": "string", "enum": ["ok"]},
        "model_channels": {"type": "array", "items": {"type": "integer"}},
        "camera_url": {"type": "string"},
        "layout": {
            "type": "object",
            "description": "the cell layout this server assumes (robots check it against the map)",
            "required": ["marker_spacing_mm", "marker_columns", "marker_radius_mm", "destinations"],
            "properties": {
                "marker_spacing_mm": {"type": "number"},
                "marker_columns": {"type": "integer"},
                "marker_radius_mm": {"type": "number"},
                "destinations": {"type": "integer"},
            },
        },
    },
}
_SECURITY_SCHEMES = {
    "bearerToken": {
        "type": "http",
        "scheme": "bearer",
        "description": "the shared token EDGE_API_TOKEN, when the server sets one",
    },
    "apiTokenHeader": {"type": "apiKey", "in": "header", "name": "X-API-Token"},
}
# the token is optional (off unless configured): either scheme, or none ({})
_SECURITY: list[dict[str, list[str]]] = [{"bearerToken": []}, {"apiTokenHeader": []}, {}]


_DESCRIPTION = """Every error is JSON {"error": {"code", "message", "request_id"}}:
400 bad_parameter (also an unknown or repeated query parameter, a destination that is also
excluded, an empty upload, a form without exactly one file) / camera_not_allowed (a
cameraHostname not on camera_allow_list, EDGE_CAMERA_ALLOW_LIST); 401 unauthorized (the
shared token is set and the request lacks it); 404 unknown_destination / unknown_request /
not_found; 405 method_not_allowed (with Allow); 413 image_too_large (an upload over
max_image_bytes, or an image whose header says more than max_image_pixels); 414 query_too_long
(over max_query_bytes); 415 unsupported_media_type (an upload whose Content-Type is not an
image type); 422 image_undecodable (not a JPEG/PNG, truncated) / markers_not_found /
orientation_unknown (the photo does not show which marker row the tape paths reach, and
paths_side is auto) /
no_drop_area / area_too_small / low_confidence (every area that fits the object has a
confidence below min_confidence: the body adds threshold, confidence, destination, reasons and
candidates); 502 camera_unreachable / camera_incomplete / camera_not_an_image /
camera_image_too_large; 504 camera_timeout (camera_total_timeout_s covers headers and body)."""


def openapi_document() -> dict[str, Any]:
    """The OpenAPI document as a dict."""
    delivery_get = {
        "summary": "Delivery information from the camera's current image",
        "parameters": _DEST_PARAMS,
        "responses": {**_json("Delivery"), **_errors(*_ALL_ERRORS)},
    }
    delivery_post = {
        "summary": "Delivery information for an uploaded image",
        "parameters": _DEST_PARAMS,
        "requestBody": _UPLOAD,
        "responses": {**_json("Delivery"), **_errors(400, 401, 404, 413, 414, 415, 422)},
    }
    vis: dict[str, Any] = {
        "parameters": _DEST_PARAMS,
        "responses": {**_PNG, **_errors(*_ALL_ERRORS)},
    }
    vis_post: dict[str, Any] = {
        **vis,
        "requestBody": _UPLOAD,
        "responses": {**_PNG, **_errors(*_ALL_ERRORS, 415)},
    }
    legacy = {
        "summary": "The original demo's endpoint",
        "description": _LEGACY_DESCRIPTION,
        "parameters": [
            _query(
                "storageId",
                "the original's storage number 1..N: destination N + 1 - storageId",
                required=True,
                kind="integer",
                example=3,
            ),
            _query(
                "cameraHostname",
                "camera host[:port] or http(s)://host[:port]; must name an entry of "
                "camera_allow_list (EDGE_CAMERA_ALLOW_LIST), compared without resolving names",
            ),
            _query("cameraId", "ignored (kept for the original client)"),
        ],
        "responses": {**_json("Legacy"), **_errors(*_ALL_ERRORS)},
    }
    return {
        "openapi": "3.1.0",
        "info": {
            "title": "Edge server: delivery information",
            "version": "1.0.0",
            "description": _DESCRIPTION,
        },
        "paths": {
            "/v1/delivery": {"get": delivery_get, "post": delivery_post},
            "/v1/delivery/visualization": {"get": vis, "post": vis_post},
            "/AI_Service/compute_deliveryInformation": {"get": legacy},
            "/v1/requests": {
                "get": {
                    "summary": "The last requests",
                    "responses": {**_json("Requests"), **_errors(401, 414)},
                }
            },
            "/v1/requests/{request_id}/visualization": {
                "get": {
                    "parameters": [
                        {
                            "name": "request_id",
                            "in": "path",
                            "required": True,
                            "schema": {"type": "string"},
                        }
                    ],
                    "responses": {**_PNG, **_errors(401, 404, 414)},
                }
            },
            "/healthz": {
                "get": {
                    "summary": "Liveness (no token needed)",
                    "security": [],
                    "responses": {**_json("Health"), **_errors(414)},
                }
            },
            "/openapi.json": {
                "get": {
                    "summary": "This document (no token needed)",
                    "security": [],
                    "responses": {
                        "200": {
                            "description": "ok",
                            "content": {"application/json": {"schema": {"type": "object"}}},
                        },
                        **_errors(414),
                    },
                }
            },
        },
        "security": _SECURITY,
        "components": {
            "schemas": {
                "PointMm": _POINT,
                "Candidate": _CANDIDATE,
                "Delivery": _DELIVERY,
                "Legacy": _LEGACY,
                "Error": _ERROR,
                "Requests": _REQUESTS,
                "Health": _HEALTH,
            },
            "securitySchemes": _SECURITY_SCHEMES,
        },
    }
