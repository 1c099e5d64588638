"""Blueprint of the edge server's own page (/ui): its last requests and their drawings, a photo
upload, a "request now" button, its health and a configuration summary (plain HTML, JS, CSS)."""

from __future__ import annotations

import hmac
from pathlib import Path
from typing import Any

from flask import Blueprint, Response, make_response, redirect, render_template, request, url_for

from edge.errors import EdgeError, ImageTooLargeError, UnauthorizedError
from edge.serve.acquire import redacted, shown_entry
from edge.serve.service import EdgeService
from edge.vision.model import WEIGHTS_PATH
from edge.web.guard import UI_COOKIE, ui_cookie_value
from edge.web.service_access import service

MAX_LOGIN_BYTES = 4096  # a form with one token field
UI_SESSION_S = 12 * 3600  # the sign-in cookie lasts a working day

bp = Blueprint(
    "ui",
    __name__,
    static_folder="static/ui",
    static_url_path="/ui/static",
    template_folder="templates",
)


def config_summary(svc: EdgeService) -> dict[str, Any]:
    """What a person wants to know about this server's setup (shown on the page)."""
    cfg = svc.cfg
    weights = Path(cfg.weights_path) if cfg.weights_path else WEIGHTS_PATH
    return {
        "camera_url": redacted(cfg.camera_url),
        "camera_allow_list": [shown_entry(e) for e in cfg.camera_allow_list],
        "model_file": weights.name,
        "model_channels": list(svc.model.channels),
        "destinations": cfg.destinations,
        "max_image_bytes": cfg.max_image_bytes,
        "detect_width_px": cfg.detect_width_px,
        "request_log_size": cfg.request_log_size,
    }


@bp.get("/")
def root() -> Response:
    """The server's address leads to its page."""
    return redirect(url_for("ui.page"))  # type: ignore[return-value]


@bp.get("/ui/")
def page() -> str:
    """The page: the request table is filled by the page's script from /v1/requests."""
    svc = service()
    return render_template(
        "ui.html", config=config_summary(svc), destinations=range(1, svc.cfg.destinations + 1)
    )


@bp.route("/ui/login", methods=["GET", "POST"])
def login() -> Response:
    """Sign in to the page with the API token (when one is set); a cookie keeps the session."""
    token = service().cfg.api_token
    if not token:
        return redirect(url_for("ui.page"))  # type: ignore[return-value]
    if request.method == "GET":
        return make_response(render_template("login.html", wrong=False))
    if (request.content_length or 0) > MAX_LOGIN_BYTES:
        return _refused(ImageTooLargeError(f"a sign-in form is at most {MAX_LOGIN_BYTES} bytes"))
    presented = request.form.get("token", "").encode("utf-8", "replace")
    if not hmac.compare_digest(presented, token.encode("utf-8")):
        return _refused(UnauthorizedError("wrong token"))
    answer = redirect(url_for("ui.page"))
    answer.set_cookie(
        UI_COOKIE,
        ui_cookie_value(token),
        max_age=UI_SESSION_S,
        httponly=True,
        samesite="Strict",
        secure=request.is_secure,
    )
    return answer  # type: ignore[return-value]


def _refused(error: EdgeError) -> Response:
    """A refused sign-in: the form again for a browser, the JSON error for any other client."""
    if any(kind == "text/html" for kind, _ in request.accept_mimetypes):
        return make_response(render_template("login.html", wrong=True), error.status)
    raise error
