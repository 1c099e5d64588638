"""The JSON error body (docs/http-api.md) for the errors gunicorn answers itself.

gunicorn refuses a malformed or oversized request (request line too long, bad header, bad
method) before the app runs, and answers with an HTML page of its own. Clients of the edge
server expect `{"error": {"code", "message", "request_id"}}` for every failure, so the config
file swaps gunicorn's one writer of those pages (`gunicorn.util.write_error`, called by
`Worker.handle_error`) for one that writes the JSON body.
"""

from __future__ import annotations

import json
import socket

from gunicorn import util

from edge.errors import HTTP_ERROR_CODES
from edge.serve.request_id import new_request_id


def json_error_bytes(status: int, reason: str, message: str) -> bytes:
    """A whole HTTP/1.1 response carrying the JSON error body."""
    body = json.dumps(
        {
            "error": {
                "code": HTTP_ERROR_CODES.get(status, "http_error"),
                "message": f"{reason}: {message}" if message else reason,
                "request_id": new_request_id(),
            }
        }
    ).encode()
    head = (
        f"HTTP/1.1 {status} {reason}\r\nConnection: close\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    return head.encode("latin-1") + body


def write_json_error(sock: socket.socket, status_int: int, reason: str, mesg: str) -> None:
    """Drop-in for gunicorn.util.write_error (same signature)."""
    util.write_nonblock(sock, json_error_bytes(status_int, reason, mesg))


def install_json_errors() -> None:
    """Make gunicorn write JSON error bodies (idempotent)."""
    util.write_error = write_json_error
