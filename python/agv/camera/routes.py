"""The camera server's routes (docs/http-api.md): a request's method and target to its answer."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl, unquote, urlsplit

from agv.camera.backends import BackendError, FrameSource

MIN_WIDTH_PX = 64
ENDPOINTS = {
    "GET /": "this index",
    "GET /capture": "a JPEG photo at full resolution",
    "GET /capture?width=W": f"the photo W pixels wide (an integer from {MIN_WIDTH_PX} up to "
    "full_width)",
    "GET /healthz": "200 when a photo can be taken now, else 503",
}
ALLOWED_METHODS = ("GET", "HEAD")
ALLOW_HEADER = ", ".join(ALLOWED_METHODS)
HTTP_CODES = {
    400: "bad_request",
    404: "not_found",
    405: "method_not_allowed",
    414: "uri_too_long",
    431: "request_header_fields_too_large",
    500: "internal_error",
    505: "http_version_not_supported",
}
INTERNAL_ERROR_MESSAGE = (
    "The server encountered an internal error and was unable to complete your request. "
    "Either the server is overloaded or there is an error in the application."
)
METHOD_NOT_ALLOWED_MESSAGE = "The method is not allowed for the requested URL."


@dataclass
class Answer:
    """An HTTP answer: status, body, its Content-Type and any further headers."""

    status: int
    body: bytes
    content_type: str = "application/json"
    headers: dict[str, str] = field(default_factory=dict)


def json_answer(status: int, document: Any) -> Answer:
    """A JSON answer, encoded as Flask's jsonify did (sorted keys, compact, a final newline)."""
    text = json.dumps(document, sort_keys=True, separators=(",", ":")) + "\n"
    return Answer(status, text.encode("ascii"))


def error(status: int, code: str, message: str, request_id: str) -> Answer:
    """The JSON error body {"error": {code, message, request_id}} with its status."""
    return json_answer(
        status, {"error": {"code": code, "message": message, "request_id": request_id}}
    )


def http_error(status: int, message: str, request_id: str) -> Answer:
    """An HTTP-level error (bad request line, too long, 404, 405, 500) as a JSON error."""
    answer = error(status, HTTP_CODES.get(status, "http_error"), message, request_id)
    if status == 405:
        answer.headers["Allow"] = ALLOW_HEADER
    return answer


def capture(source: FrameSource, quality: int, query: str, request_id: str) -> Answer:
    """A JPEG frame, ?width= pixels wide when asked (400 for a bad width, 503 without camera)."""
    raw = next((value for name, value in parse_qsl(query, keep_blank_values=True)
                if name == "width"), None)  # fmt: skip
    width = None
    if raw is not None:
        # isascii: str.isdigit also accepts digits such as '²' that int() refuses
        digits = raw.isascii() and raw.isdigit()
        if not digits or not (MIN_WIDTH_PX <= int(raw) <= source.full_width):
            message = f"width={raw!r} must be an integer in [{MIN_WIDTH_PX}, {source.full_width}]"
            return error(400, "bad_parameter", message, request_id)
        width = int(raw)
    try:
        jpeg = source.capture_jpeg(width, quality)
    except BackendError as exc:
        return error(503, "camera_unavailable", str(exc), request_id)
    return Answer(200, jpeg, "image/jpeg", {"Cache-Control": "no-store"})


def healthz(source: FrameSource, request_id: str) -> Answer:
    """200 when the source can take a frame, else 503."""
    if source.healthy():
        return json_answer(200, {"status": "ok", "full_width": source.full_width})
    return error(503, "camera_unavailable", "the camera cannot take a frame now", request_id)


def index(source: FrameSource) -> Answer:
    """The endpoints, and the source's full width."""
    return json_answer(
        200,
        {"service": "agv camera server", "full_width": source.full_width, "endpoints": ENDPOINTS},
    )


def route(source: FrameSource, quality: int, method: str, target: str, request_id: str) -> Answer:
    """The answer to `method target` (HEAD answers as GET; the caller drops the body)."""
    parts = urlsplit(target)
    path = unquote(parts.path)
    if path not in ("/", "/capture", "/healthz"):
        message = f"no route {path!r}; the endpoints are listed at GET /"
        return http_error(404, message, request_id)
    if method not in ALLOWED_METHODS:
        return http_error(405, METHOD_NOT_ALLOWED_MESSAGE, request_id)
    if path == "/capture":
        return capture(source, quality, parts.query, request_id)
    if path == "/healthz":
        return healthz(source, request_id)
    return index(source)
