"""`python -m agv.camera`: GET /capture, GET /healthz and an index at / (sim, file, picamera2)."""

from __future__ import annotations

import argparse
import sys

from agv.camera.backends import BackendError, make_backend
from agv.camera.server import create_app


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
    args = parser.parse_args(argv)
    if not 1 <= args.quality <= 100:
        parser.error(f"--quality {args.quality} must be in 1..100")
    try:
        source = make_backend(
            args.backend, image=args.image, map_path=args.map_path, seed=args.seed
        )
    except BackendError as exc:
        print(f"agv.camera: {exc}", file=sys.stderr)
        return 2
    print(f"agv.camera: backend {args.backend}, http://{args.host}:{args.port}/capture")
    create_app(source, jpeg_quality=args.quality).run(host=args.host, port=args.port, threaded=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
