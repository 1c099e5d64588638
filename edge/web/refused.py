"""Requests refused before the pipeline ran (an unknown parameter, a camera not on the
allow-list, an unknown route, a query string too long, an upload of the wrong type) go into the
request log too, so that the page and /v1/requests show a robot being refused.

The pipeline's own requests are logged by the service (with their image); a 401 is not logged,
so that a client without the token cannot fill the log; nor are the page, its files, the
health check, the document and the log's own routes (polled all the time).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from datetime import UTC, datetime
from typing import Any

from flask import Flask, Response, g, request

from edge.errors import EdgeError
from edge.serve.reqlog import RequestRecord
from edge.serve.service import EdgeService, Outcome
from edge.web.errors import request_id
from edge.web.service_access import service

UNLOGGED_PATHS = frozenset({"/", "/healthz", "/openapi.json", "/favicon.ico"})
UNLOGGED_PREFIXES = ("/ui/", "/v1/requests")
MAX_SHOWN_CHARS = 300  # of the path and the query string


def run_logged(
    svc: EdgeService,
    source: Callable[[], bytes],
    destination: int | None,
    exclude: Iterable[int],
    endpoint: str,
) -> Outcome:
    """svc.run, noting that the service logged this request (its EdgeError is raised)."""
    try:
        outcome = svc.run(source, destination, exclude, request_id(), endpoint)
    except EdgeError:
        g.edge_logged = True
        raise
    g.edge_logged = True
    return outcome


def refused_summary(response: Response) -> dict[str, Any]:
    """The log summary of a refused request: the fields of a pipeline request's, empty where
    the pipeline did not run, plus the method, the status and the query string as sent."""
    body = response.get_json(silent=True) or {}
    error = body.get("error") if isinstance(body, dict) else None
    if not isinstance(error, dict):
        error = {"code": "http_error", "message": response.status}
    return {
        "request_id": request_id(),
        "worker_pid": os.getpid(),
        "time": datetime.now(UTC).isoformat(timespec="milliseconds"),
        "endpoint": request.path[:MAX_SHOWN_CHARS],
        "method": request.method,
        "status": response.status_code,
        "query": None,
        "query_string": request.query_string.decode("latin-1")[:MAX_SHOWN_CHARS],
        "destination": None,
        "drop_point_mm": None,
        "radius_mm": None,
        "confidence": None,
        "error": {"code": str(error.get("code")), "message": str(error.get("message"))},
        "timings_ms": {},
        "visualization": None,
    }


def is_logged_path(path: str) -> bool:
    """Paths whose refusals go into the log."""
    return path not in UNLOGGED_PATHS and not path.startswith(UNLOGGED_PREFIXES)


def init_app(app: Flask) -> None:
    """Log every refusal that the service did not log itself."""

    @app.after_request
    def _log_refusal(response: Response) -> Response:
        if (
            response.status_code >= 400
            and response.status_code != 401
            and not g.get("edge_logged")
            and is_logged_path(request.path)
        ):
            summary = refused_summary(response)
            service().log.add(RequestRecord(summary["request_id"], summary))
        return response
