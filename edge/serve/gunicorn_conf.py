"""gunicorn settings of the edge server in production (README, "Edge server").

    .venv/bin/gunicorn -c python:edge.serve.gunicorn_conf 'edge:create_app()'

Each worker loads the model once (no preload: torch's thread pools do not survive a fork).
Everything can be overridden on the command line or by the EDGE_BIND / EDGE_WORKERS variables.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

from edge.config import ConfigError, load_config
from edge.serve.gunicorn_errors import install_json_errors


def _stop(message: str) -> None:
    """One line on stderr and exit code 2, before any worker starts (as python -m edge)."""
    sys.stderr.write(f"edge server cannot start: {message}\n")
    sys.exit(2)  # SystemExit passes through gunicorn's loading of this file


def _workers() -> int:
    """EDGE_WORKERS, a whole number of at least 1."""
    raw = os.environ.get("EDGE_WORKERS", "2")
    if not raw.strip().isdigit() or int(raw) < 1:
        _stop(f"environment EDGE_WORKERS={raw!r}: must be an integer >= 1")
    return int(raw)


def _check_config() -> None:
    """The configuration the workers will load: a bad value stops the server here, in one
    line, instead of a traceback in every worker."""
    named = os.environ.get("EDGE_CONFIG")
    if named and not Path(named).is_file():
        _stop(f"EDGE_CONFIG={named!r}: no such file")
    try:
        load_config(named or None)
    except ConfigError as exc:
        _stop(str(exc))


bind = os.environ.get("EDGE_BIND", "127.0.0.1:8080")  # loopback unless told otherwise
workers = _workers()
worker_class = "sync"
timeout = 30  # a request takes ~0.2 s; a worker silent for 30 s is killed and replaced
graceful_timeout = 10
# bounds on what a client may send before the app sees it (gunicorn answers these itself)
limit_request_line = 4094
limit_request_fields = 50
limit_request_field_size = 8190
# one torch, OpenCV and destination thread per worker: two workers fill two cores without
# oversubscribing them (OpenCV's own pool in each worker doubled the p99 latency under load)
os.environ.setdefault("EDGE_TORCH_THREADS", "1")
os.environ.setdefault("EDGE_OPENCV_THREADS", "1")
os.environ.setdefault("EDGE_DESTINATION_THREADS", "1")
_check_config()

install_json_errors()

MODEL_LOADED_LOG = "edge worker %s: app created, marker model loaded"
REQUEST_LOG_ENV = "EDGE_REQUEST_LOG_PATH"
_private_log_dir: Path | None = None  # made by on_starting, removed by on_exit


def on_starting(server: object) -> None:
    """Give the workers one request log to share (a private temporary SQLite file), unless
    EDGE_REQUEST_LOG_PATH names one: /v1/requests then lists what every worker served."""
    global _private_log_dir
    if os.environ.get(REQUEST_LOG_ENV):
        return
    _private_log_dir = Path(tempfile.mkdtemp(prefix="edge-requests-"))  # mode 0700
    os.environ[REQUEST_LOG_ENV] = str(_private_log_dir / "requests.sqlite3")  # workers inherit it


def on_exit(server: object) -> None:
    """Remove the temporary request log made by on_starting."""
    if _private_log_dir is not None:
        shutil.rmtree(_private_log_dir, ignore_errors=True)


def post_worker_init(worker: object) -> None:
    """One line per worker once its app (and so its model) is loaded: a load test counts them."""
    worker.log.info(MODEL_LOADED_LOG, worker.pid)  # type: ignore[attr-defined]
