"""Checks run before every route: the query-string bound and the optional shared API token
(compared in constant time, never logged, never echoed)."""

from __future__ import annotations

import hmac

from flask import Flask, request
from werkzeug.datastructures import Headers

from edge.errors import QueryTooLongError, UnauthorizedError
from edge.web.delivery import service

OPEN_PATHS = frozenset({"/healthz", "/openapi.json"})  # liveness and the contract: no token


def presented_tokens(headers: Headers) -> list[str]:
    """The tokens a request carries: "Authorization: Bearer <t>" and "X-API-Token: <t>"."""
    tokens = []
    scheme, _, value = headers.get("Authorization", "").partition(" ")
    if scheme.lower() == "bearer":
        tokens.append(value.strip())
    if "X-API-Token" in headers:
        tokens.append(headers.get("X-API-Token", "").strip())
    return tokens


def token_matches(headers: Headers, token: str) -> bool:
    """True if one of the presented tokens is the configured one (constant-time compare)."""
    expected = token.encode("utf-8")
    found = False
    for presented in presented_tokens(headers):
        found |= hmac.compare_digest(presented.encode("utf-8", "replace"), expected)
    return found


def init_app(app: Flask) -> None:
    """Register the checks."""

    @app.before_request
    def _guard() -> None:
        cfg = service().cfg
        size = len(request.query_string)
        if size > cfg.max_query_bytes:
            raise QueryTooLongError(
                f"query string of {size} bytes exceeds max_query_bytes={cfg.max_query_bytes}"
            )
        needs_token = bool(cfg.api_token) and request.path not in OPEN_PATHS
        if needs_token and not token_matches(request.headers, cfg.api_token):
            raise UnauthorizedError(
                "missing or wrong API token: send 'Authorization: Bearer <token>' "
                "or 'X-API-Token: <token>'"
            )
