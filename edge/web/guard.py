"""Checks run before every route: the query-string bound and the optional shared API token
(compared in constant time, never logged, never echoed).

A browser cannot add a header, so the page at /ui/ signs in once at /ui/login and then carries
a cookie (HttpOnly, SameSite=Strict) whose value is derived from the token, never the token.
"""

from __future__ import annotations

import hashlib
import hmac

from flask import Flask, Response, redirect, request
from werkzeug.datastructures import Headers

from edge.errors import QueryTooLongError, UnauthorizedError
from edge.web.service_access import service

# liveness, the contract, the sign-in page and the page's script and style: no token
OPEN_PATHS = frozenset({"/healthz", "/openapi.json", "/ui/login"})
OPEN_PREFIXES = ("/ui/static/",)
PAGES = frozenset({"/", "/ui/"})  # a browser without the cookie is sent to sign in
UI_COOKIE = "edge_ui"


def ui_cookie_value(token: str) -> str:
    """The sign-in cookie's value: an HMAC of a fixed label under the token (not the token)."""
    return hmac.new(token.encode("utf-8"), b"edge-ui-session", hashlib.sha256).hexdigest()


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


def cookie_matches(cookie: str | None, token: str) -> bool:
    """True if the sign-in cookie was made with the configured token (constant-time)."""
    expected = ui_cookie_value(token).encode("ascii")
    return cookie is not None and hmac.compare_digest(cookie.encode("utf-8", "replace"), expected)


def is_open(path: str) -> bool:
    """Paths served without the token."""
    return path in OPEN_PATHS or path.startswith(OPEN_PREFIXES)


def init_app(app: Flask) -> None:
    """Register the checks."""

    @app.before_request
    def _guard() -> Response | None:
        cfg = service().cfg
        size = len(request.query_string)
        if size > cfg.max_query_bytes:
            raise QueryTooLongError(
                f"query string of {size} bytes exceeds max_query_bytes={cfg.max_query_bytes}"
            )
        if not cfg.api_token or is_open(request.path):
            return None
        if token_matches(request.headers, cfg.api_token):
            return None
        if cookie_matches(request.cookies.get(UI_COOKIE), cfg.api_token):
            return None
        if request.method == "GET" and request.path in PAGES:
            return redirect("/ui/login")  # type: ignore[return-value]
        raise UnauthorizedError(
            "missing or wrong API token: send 'Authorization: Bearer <token>' "
            "or 'X-API-Token: <token>'"
        )
