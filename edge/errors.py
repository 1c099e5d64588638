"""Typed errors of the edge server; each maps to an HTTP status and a stable code."""

from __future__ import annotations

from typing import Any

# the code of an error answered without an EdgeError: by Flask/werkzeug, or by the HTTP server in
# front of the app (gunicorn, the development server) before the app runs. One table for all
# three, so a status has one code whichever server answers it.
HTTP_ERROR_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    413: "image_too_large",
    414: "request_line_too_long",
    415: "unsupported_media_type",
    417: "expectation_failed",
    431: "headers_too_large",
    500: "internal_error",
    501: "not_implemented",
}


class EdgeError(Exception):
    """Base of all edge-server errors: `code` (stable string) and HTTP `status`."""

    code = "edge_error"
    status = 500
    headers: dict[str, str] = {}  # extra response headers (WWW-Authenticate for a 401)

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message
        self.details: dict[str, Any] = {}  # extra fields of the JSON error body


class ModelLoadError(EdgeError):
    """The marker model weights are missing or corrupt (a start-up error)."""

    code = "model_unavailable"
    status = 503


class BadParameterError(EdgeError):
    """A query parameter or request body is malformed."""

    code = "bad_parameter"
    status = 400


class UnsupportedMediaTypeError(EdgeError):
    """An upload whose Content-Type is not an image type the server takes (nor a multipart
    form holding one, nor application/octet-stream)."""

    code = "unsupported_media_type"
    status = 415


class UnknownDestinationError(EdgeError):
    """A destination number that the layout does not have."""

    code = "unknown_destination"
    status = 404


class ImageTooLargeError(EdgeError):
    """The image exceeds the configured byte or pixel limit."""

    code = "image_too_large"
    status = 413


class ImageDecodeError(EdgeError):
    """The bytes are not a decodable JPEG/PNG image."""

    code = "image_undecodable"
    status = 422


class MarkersNotFoundError(EdgeError):
    """Too few markers to fit the 2 x 5 layout (or the destination's corners)."""

    code = "markers_not_found"
    status = 422


class OrientationUnknownError(EdgeError):
    """The photo does not show which marker row the tape paths reach (no tape, or tape on both
    sides), and the configuration leaves it to the photo (paths_side auto)."""

    code = "orientation_unknown"
    status = 422


class NoDropAreaError(EdgeError):
    """No destination holds a drop area."""

    code = "no_drop_area"
    status = 422


class AreaTooSmallError(EdgeError):
    """A drop area exists but the object does not fit in it."""

    code = "area_too_small"
    status = 422


class LowConfidenceError(EdgeError):
    """Every destination whose area fits the object has a confidence below min_confidence: the
    answer would too likely be wrong. The body names the threshold, the best candidate's
    confidence and the features that pulled it down."""

    code = "low_confidence"
    status = 422

    def __init__(
        self,
        message: str,
        threshold: float,
        confidence: float,
        destination: int,
        reasons: list[dict[str, Any]],
        candidates: list[dict[str, Any]],
    ) -> None:
        super().__init__(message)
        self.details = {
            "threshold": threshold,
            "confidence": confidence,
            "destination": destination,
            "reasons": reasons,
            "candidates": candidates,
        }


class CameraUnreachableError(EdgeError):
    """The camera did not answer or answered with an error."""

    code = "camera_unreachable"
    status = 502


class CameraTimeoutError(EdgeError):
    """The camera did not deliver the image in time."""

    code = "camera_timeout"
    status = 504


class CameraNotAllowedError(EdgeError):
    """A cameraHostname that is not on the allow-list (never fetched)."""

    code = "camera_not_allowed"
    status = 400


class CameraIncompleteError(CameraUnreachableError):
    """The camera closed the connection before the whole image arrived."""

    code = "camera_incomplete"
    status = 502


class CameraNotAnImageError(CameraUnreachableError):
    """The camera answered 200 with something that is not a JPEG/PNG (an HTML page, say)."""

    code = "camera_not_an_image"
    status = 502


class CameraImageTooLargeError(CameraUnreachableError):
    """The camera sent more than max_image_bytes (413 stays for uploads: the client's fault)."""

    code = "camera_image_too_large"
    status = 502


class QueryTooLongError(EdgeError):
    """The query string exceeds the configured bound."""

    code = "query_too_long"
    status = 414


class UnauthorizedError(EdgeError):
    """The API token is configured and the request did not carry it."""

    code = "unauthorized"
    status = 401
    headers = {"WWW-Authenticate": 'Bearer realm="edge"'}
