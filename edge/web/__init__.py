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

from edge.config import EdgeConfig, load_config
from edge.serve.service import EdgeService

CONFIG_FILE_NAME = "edge.yaml"


def _edge_config(app: Flask, test_config: dict[str, Any] | None) -> EdgeConfig:
    """Defaults <- instance/edge.yaml or $EDGE_CONFIG <- EDGE_* env <- test_config fields."""
    path = os.environ.get("EDGE_CONFIG") or Path(app.instance_path) / CONFIG_FILE_NAME
    cfg = load_config(path if Path(path).is_file() else None)
    if os.environ.get("EDGE_CONFIG") and not Path(path).is_file():
        raise FileNotFoundError(f"EDGE_CONFIG names a missing file: {path}")
    fields = {k: v for k, v in (test_config or {}).items() if k.islower() and k != "model"}
    return cfg.replace(**fields) if fields else cfg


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

    from edge.web import delivery, errors, guard, health, legacy, requests_log, ui

    errors.init_app(app)
    guard.init_app(app)
    app.register_blueprint(delivery.bp)
    app.register_blueprint(legacy.bp)
    app.register_blueprint(health.bp)
    app.register_blueprint(requests_log.bp)
    app.register_blueprint(ui.bp)
    return app
