"""`python -m agv.camera`: GET /capture, GET /healthz and an index at / (sim, file, picamera2)."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys

from agv.camera.backends import BackendError, make_backend
from agv.camera.server import CONNECTION_TIMEOUT_S, create_server


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the server until interrupted."""
    parser = argparse.ArgumentParser(prog="python -m agv.camera", description=__doc__)
    parser.add_argument("--backend", choices=["sim", "file", "picamera2"], default="sim")
    parser.add_argument("--image", help="file backend: an image file or a folder of images")
    parser.add_argument("--map", dest="map_path", help="sim backend: map YAML (default map)")
    parser.add_argument("--seed", type=int, default=0, help="sim backend: world seed")
    parser.add_argument("--host", default="127.0.0.1", help="bind address (default loopback)")
    parser.add_argument("--port", type=int, default=8000)
    parser.add_argument("--quality", type=int, default=90, help="JPEG quality 1..100")
    parser.add_argument(
        "--timeout",
        type=float,
        default=CONNECTION_TIMEOUT_S,
        help=f"seconds a request may take to arrive, and a connection may idle "
        f"(default {CONNECTION_TIMEOUT_S:g})",
    )
    args = parser.parse_args(argv)
    if not 1 <= args.quality <= 100:
        parser.error(f"--quality {args.quality} must be in 1..100")
    if not args.timeout > 0:
        parser.error(f"--timeout {args.timeout} must be > 0")
    try:
        source = make_backend(
            args.backend, image=args.image, map_path=args.map_path, seed=args.seed
        )
    except BackendError as exc:
        print(f"agv.camera: {exc}", file=sys.stderr)
        return 2
    try:
        server = create_server(
            source, args.host, args.port, jpeg_quality=args.quality, timeout_s=args.timeout
        )
    except OSError as exc:
        print(f"agv.camera: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    print(f"agv.camera: backend {args.backend}, http://{args.host}:{server.server_port}/capture")
    with server, contextlib.suppress(KeyboardInterrupt):
        server.serve_forever()
    return 0


if __name__ == "__main__":
    sys.exit(main())
