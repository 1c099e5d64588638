"""JSON errors for every failure: {"error": {"code", "message", "request_id"}}, never HTML."""

from __future__ import annotations

from typing import Any

from flask import Flask, Response, g, jsonify, request
from werkzeug.exceptions import HTTPException

from edge.errors import HTTP_ERROR_CODES, EdgeError
from edge.serve.request_id import new_request_id
from edge.web.service_access import service
from edge.web.upload import too_large_message

# the WSGI server's own request parser: it raises these while the app reads the body (a
# malformed chunked encoding), after the app has started, so they reach the app as exceptions
CLIENT_ERROR_MODULES = frozenset({"gunicorn.http.errors"})


def request_id() -> str:
    """The current request's id (made on first use)."""
    if "request_id" not in g:
        g.request_id = new_request_id()
    return str(g.request_id)


def error_response(
    status: int, code: str, message: str, details: dict[str, Any] | None = None
) -> Response:
    """The JSON error body with a status (and the error's extra fields, if any)."""
    body = {
        "error": {"code": code, "message": message, "request_id": request_id(), **(details or {})}
    }
    response = jsonify(body)
    response.status_code = status
    return response


def init_app(app: Flask) -> None:
    """Register the error handlers and the X-Request-ID header."""

    @app.errorhandler(EdgeError)
    def _edge(exc: EdgeError) -> Response:
        response = error_response(exc.status, exc.code, exc.message, exc.details)
        response.headers.update(exc.headers)
        return response

    @app.errorhandler(HTTPException)
    def _http(exc: HTTPException) -> Response:
        code = HTTP_ERROR_CODES.get(exc.code or 500, "http_error")
        message = exc.description or str(exc)
        if exc.code == 413:  # a declared Content-Length over the bound: name the bound
            message = too_large_message(service().cfg.max_image_bytes)
        response = error_response(exc.code or 500, code, message)
        for name, value in exc.get_headers():  # Allow of a 405 (RFC 9110), not the HTML type
            if name.lower() != "content-type":
                response.headers[name] = value
        return response

    @app.errorhandler(Exception)
    def _other(exc: Exception) -> Response:
        if type(exc).__module__ in CLIENT_ERROR_MODULES:  # a malformed body, read late
            return error_response(400, "bad_request", f"{exc.__class__.__name__}: {exc}")
        app.logger.exception("unhandled error in request %s", request_id())
        # the text stays in the log: it may name files, addresses or configuration
        message = f"internal error ({exc.__class__.__name__}); the server log has the details"
        return error_response(500, "internal_error", message)

    @app.after_request
    def _header(response: Response) -> Response:
        response.headers["X-Request-ID"] = request_id()
        if request.method == "OPTIONS" and response.status_code == 200 and not response.data:
            response.status_code = 204  # Flask's automatic answer: Allow, and no "text/html"
            del response.headers["Content-Type"]
        return response
