"""The app's edge service, for the blueprints and the request guard."""

from __future__ import annotations

from flask import current_app

from edge.serve.service import EdgeService


def service() -> EdgeService:
    """The current app's edge service (made by create_app)."""
    service_: EdgeService = current_app.extensions["edge"]
    return service_
