"""Request ids: a short random id for each request, in its answer (body and X-Request-ID) and in
the request log; one maker for the app, the development server and gunicorn's own refusals."""

from __future__ import annotations

import uuid

REQUEST_ID_HEX_DIGITS = 12  # 48 random bits


def new_request_id() -> str:
    """A new request id: 12 random hex digits."""
    return uuid.uuid4().hex[:REQUEST_ID_HEX_DIGITS]
