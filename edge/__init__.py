"""Edge server: turns a remote-camera photo of the destinations into delivery information.

Its parts, each importing only those above it in this list:

- `edge.errors`, `edge.config`: the typed errors and the configuration, shared by all.
- `edge.vision`: the image algorithms (no HTTP); `edge.vision.pipeline.compute_delivery` is the
  computation itself.
- `edge.serve`: the process: the service (model, configuration, request log), image
  acquisition, gunicorn settings.
- `edge.web`: the Flask layer; `create_app()` builds the app.
- `edge.train`: `python -m edge.train` trains the marker model (`edge/unet_markers.pt`).

`python -m edge` runs the development server.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flask import Flask

__all__ = ["create_app"]


def create_app(test_config: dict[str, Any] | None = None) -> Flask:
    """The edge server's Flask app (lazy import: `import edge` stays light)."""
    from edge.web import create_app as _create_app

    return _create_app(test_config)
