"""A WSGI app served over real HTTP on loopback, for tests and benchmarks."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from werkzeug.serving import make_server


@contextmanager
def served(app: Any, quiet: bool = True) -> Iterator[str]:
    """The app served on a free loopback port (werkzeug, threaded, as `python -m edge`): its URL."""
    if quiet:
        logging.getLogger("werkzeug").setLevel(logging.ERROR)  # no line per request on stderr
    server = make_server("127.0.0.1", 0, app, threaded=True)
    thread = threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_port}"
    finally:
        server.shutdown()
        thread.join(5)
