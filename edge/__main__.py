"""`python -m edge`: the edge server's development server (production: gunicorn, see README)."""

from __future__ import annotations

import argparse
import os
import sys

from edge.errors import ModelLoadError


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(prog="python -m edge", description=__doc__)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--camera", default=None, help="camera base URL, e.g. http://HOST:8000")
    p.add_argument("--config", default=None, help="YAML config file (EdgeConfig fields)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Start the development server; a clear message and exit code 2 if it cannot start."""
    args = parse_args(argv)
    if args.config:
        os.environ["EDGE_CONFIG"] = args.config
    from edge import create_app

    overrides = {"camera_url": args.camera} if args.camera else None
    try:
        app = create_app(overrides)
    except (ModelLoadError, FileNotFoundError, ValueError) as exc:
        print(f"edge server cannot start: {exc}", file=sys.stderr)
        return 2
    from edge.web.serving import JsonErrorRequestHandler

    app.run(host=args.host, port=args.port, threaded=True, request_handler=JsonErrorRequestHandler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
