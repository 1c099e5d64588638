"""The edge server's HTTP layer: the Flask application factory (after Flask's tutorial app,
flaskr), its blueprints (delivery, health, legacy, request log, the /ui page), the request guard,
the JSON error handler, the OpenAPI document, and the page's templates and static files.

It may import Flask, `edge.serve` and `edge.vision` (and `edge.errors`, `edge.config`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from flask import Flask

from edge.config import ConfigError, EdgeConfig, load_config
from edge.errors import CameraUnreachableError
from edge.serve.acquire import capture_url
from edge.serve.service import EdgeService
from edge.web.allow_list import check_allow_list

CONFIG_FILE_NAME = "edge.yaml"


def _edge_config(app: Flask, test_config: dict[str, Any] | None) -> EdgeConfig:
    """Defaults <- instance/edge.yaml or $EDGE_CONFIG <- EDGE_* env <- test_config fields
    (ConfigError, a ValueError, naming the key, the value and what is allowed)."""
    named = os.environ.get("EDGE_CONFIG")
    if named and not Path(named).is_file():
        raise ConfigError(f"EDGE_CONFIG={named!r}: no such file")
    path = named or Path(app.instance_path) / CONFIG_FILE_NAME
    cfg = load_config(path if Path(path).is_file() else None)
    fields = {k: v for k, v in (test_config or {}).items() if k.islower() and k != "model"}
    cfg = cfg.replace_from(fields, "") if fields else cfg
    check_allow_list(cfg.camera_allow_list)
    try:
        capture_url(cfg.camera_url)
    except CameraUnreachableError as exc:
        raise ConfigError(f"camera_url: {exc.message}") from None
    return cfg


def create_app(test_config: dict[str, Any] | None = None) -> Flask:
    """The edge server's Flask app; loads the marker model once (ModelLoadError if it cannot)."""
    app = Flask(__name__.split(".")[0], instance_relative_config=True)
    cfg = _edge_config(app, test_config)
    # one byte over the bound: werkzeug cuts a chunked body at MAX_CONTENT_LENGTH silently, so
    # a body that reaches max_image_bytes + 1 is how an oversized chunked upload shows itself
    app.config.from_mapping(MAX_CONTENT_LENGTH=cfg.max_image_bytes + 1)
    app.json.sort_keys = False  # type: ignore[attr-defined]  # keep the documented field order
    app.config.update({k: v for k, v in (test_config or {}).items() if k.isupper()})
    app.extensions["edge"] = EdgeService(cfg, (test_config or {}).get("model"))

    from edge.web import delivery, errors, guard, health, legacy, refused, requests_log, ui

    errors.init_app(app)
    guard.init_app(app)
    refused.init_app(app)
    app.register_blueprint(delivery.bp)
    app.register_blueprint(legacy.bp)
    app.register_blueprint(health.bp)
    app.register_blueprint(requests_log.bp)
    app.register_blueprint(ui.bp)
    return app
