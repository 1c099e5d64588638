"""Blueprint of the edge server's own page (/ui): its last requests and their drawings, a photo
upload, a "request now" button, its health and a configuration summary (plain HTML, JS, CSS)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from flask import Blueprint, Response, redirect, render_template, url_for

from edge.acquire import redacted
from edge.model import WEIGHTS_PATH
from edge.service import EdgeService
from edge.web.delivery import service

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
        "camera_allow_list": list(cfg.camera_allow_list),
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
