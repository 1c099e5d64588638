"""`python -m edge`: the edge server's development server (production: gunicorn, see README)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from edge.errors import ModelLoadError

ENVIRONMENT = """environment variables:
  EDGE_CONFIG             a YAML file of EdgeConfig keys (what --config sets)
  EDGE_CAMERA_URL         the camera's base URL (what --camera sets)
  EDGE_CAMERA_ALLOW_LIST  cameras the legacy endpoint may fetch from (cameraHostname),
                          comma-separated host:port or http(s)://host:port; empty: none
  EDGE_API_TOKEN          a shared token every route but /healthz and /openapi.json needs
  EDGE_MAX_IMAGE_BYTES    the largest upload or camera image, in bytes
  EDGE_<KEY>              any other key of the configuration, e.g. EDGE_MIN_CONFIDENCE=0.8
                          (the list, with ranges: docs/configuration.md)

A value of the wrong type or out of range stops the server at start with a one-line message
naming the key, the value and what is allowed (exit status 2)."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(
        prog="python -m edge",
        description=__doc__,
        epilog=ENVIRONMENT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default: %(default)s, this machine only; 0.0.0.0: every "
        "interface, for a robot on the network)",
    )
    p.add_argument(
        "--port", type=int, default=8080, help="port to listen on (default: %(default)s)"
    )
    p.add_argument(
        "--camera",
        default=None,
        help="camera base URL, e.g. http://HOST:8000 (default: camera_url, http://127.0.0.1:8000)",
    )
    p.add_argument(
        "--config",
        default=None,
        help="YAML file of configuration keys (default: $EDGE_CONFIG, else instance/edge.yaml "
        "if present); EDGE_* variables override it",
    )
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Start the development server; a clear message and exit code 2 if it cannot start."""
    args = parse_args(argv)
    if args.config:
        if not Path(args.config).is_file():
            print(
                f"edge server cannot start: --config {args.config}: no such file", file=sys.stderr
            )
            return 2
        os.environ["EDGE_CONFIG"] = args.config
    if not 0 < args.port < 65536:
        print(f"edge server cannot start: --port {args.port}: must be in 1..65535", file=sys.stderr)
        return 2
    from edge import create_app

    overrides = {"camera_url": args.camera} if args.camera else None
    try:
        app = create_app(overrides)
    except (ModelLoadError, FileNotFoundError, PermissionError, ValueError) as exc:
        print(f"edge server cannot start: {exc}", file=sys.stderr)
        return 2
    from edge.web.serving import JsonErrorRequestHandler

    app.run(host=args.host, port=args.port, threaded=True, request_handler=JsonErrorRequestHandler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
