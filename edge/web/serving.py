"""The development server's own refusals as JSON errors too (a request line over 64 KiB, bad
request syntax, too many or too long headers are answered by http.server before the app runs,
and it would answer them with an HTML page)."""

from __future__ import annotations

import json
from http import HTTPStatus

from werkzeug.serving import WSGIRequestHandler

from edge.errors import HTTP_ERROR_CODES
from edge.serve.request_id import new_request_id


class JsonErrorRequestHandler(WSGIRequestHandler):
    """werkzeug's request handler whose protocol-level errors are the API's JSON error."""

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """{"error": {"code", "message", "request_id"}} with the status, and close."""
        short = self.responses.get(code, ("Error", ""))[0]
        text = message or short
        self.log_error("code %d, message %s", code, text)
        self.send_response(code, short)
        self.send_header("Connection", "close")
        body = b""
        if code >= 200 and code not in (HTTPStatus.NO_CONTENT, HTTPStatus.NOT_MODIFIED):
            error = {"code": HTTP_ERROR_CODES.get(code, "http_error"), "message": text}
            body = json.dumps({"error": {**error, "request_id": new_request_id()}}).encode()
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.command != "HEAD" and body:
            self.wfile.write(body)
        self.close_connection = True
