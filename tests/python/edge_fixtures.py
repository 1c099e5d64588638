"""Test helpers for the edge server: a small synthetic remote-camera scene with exact truth
(markers, drop area) for tests that must not depend on the simulator, and a loopback camera."""

from __future__ import annotations

import functools
import socket
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from harness.loopback import served
from shapely.geometry import Polygon
from werkzeug.serving import make_server

from edge.vision.layout import layout_mm
from edge.vision.model import MarkerUNet, load_model

CANVAS_PX_PER_MM = 2.0
ORIGIN_MM = np.array([-140.0, -140.0])  # canvas covers x in [-140, 1260], y in [-140, 420]
CANVAS_MM = np.array([1400.0, 560.0])


@dataclass
class SyntheticScene:
    """A rendered image and its truth."""

    image_bgr: np.ndarray
    markers_px: np.ndarray  # (10, 2)
    areas: dict[int, Polygon]  # destination -> polygon in the cell frame (mm)
    jpeg: bytes


def _canvas_h(scale: float) -> np.ndarray:
    """Cell mm -> canvas px."""
    return np.array(
        [[scale, 0, -ORIGIN_MM[0] * scale], [0, scale, -ORIGIN_MM[1] * scale], [0, 0, 1]]
    )


def _draw_marker(img: np.ndarray, c_px: np.ndarray, r_px: float) -> None:
    """Cross-hair disc: black and white quadrants."""
    centre = (int(round(c_px[0] * 16)), int(round(c_px[1] * 16)))
    axes = (int(round(r_px * 16)), int(round(r_px * 16)))
    for q, colour in enumerate([(235, 235, 235), (15, 15, 15)] * 2):
        cv2.ellipse(img, centre, axes, 0, 90 * q, 90 * (q + 1), colour, -1, cv2.LINE_AA, 4)


def _draw_tape(canvas: np.ndarray, s: float, sides: tuple[str, ...]) -> None:
    """A 20 mm tape from the canvas edge to 2 mm short of the near and/or far marker row."""
    unknown = set(sides) - {"near", "far"}
    if unknown:
        raise ValueError(f"tape sides {sorted(unknown)} unknown (near, far)")
    h_c = canvas.shape[0]
    rows = {"near": (0, int(138 * s)), "far": (int((280 + 2 - ORIGIN_MM[1]) * s), h_c)}
    for side in sides:
        top, bottom = rows[side]
        for i in range(4):
            x = (i * 280 + 140 - ORIGIN_MM[0]) * s
            ends = (int(x - 10 * s), top), (int(x + 10 * s), bottom)
            cv2.rectangle(canvas, *ends, (20, 20, 20), -1)


def default_area(k: int) -> Polygon:
    """An irregular drop area inside destination k (cell frame, mm)."""
    x0 = 280.0 * (k - 1)
    return Polygon(
        [(x0 + 60, 50), (x0 + 220, 70), (x0 + 240, 200), (x0 + 150, 235), (x0 + 50, 190)]
    )


def render_scene(
    seed: int = 0,
    areas: dict[int, Polygon] | None = None,
    size: tuple[int, int] = (1640, 1232),
    missing: tuple[int, ...] = (),
    markers: bool = True,
    tape: tuple[str, ...] = ("near",),
) -> SyntheticScene:
    """A top-down-ish camera view of the four destinations with a mild perspective; tape
    reaches the marker row y = 0 ("near", the paths) and/or y = 280 ("far") at each destination."""
    rng = np.random.default_rng(seed)
    areas = {2: default_area(2)} if areas is None else areas
    s = CANVAS_PX_PER_MM
    w_c, h_c = (CANVAS_MM * s).astype(int)
    yy, xx = np.mgrid[0:h_c, 0:w_c].astype(np.float32)
    grain = 0.85 + 0.15 * (0.5 + 0.5 * np.sin(xx * 0.075 + 3 * np.sin(yy * 0.015)))
    canvas = (grain[..., None] * np.array([70, 140, 200], np.float32)).astype(np.uint8)  # BGR
    hc = _canvas_h(s)
    alpha = np.zeros((h_c, w_c), np.uint8)
    for poly in areas.values():
        for ring, value in [(poly.exterior, 255)] + [(r, 0) for r in poly.interiors]:
            pts = np.c_[np.asarray(ring.coords), np.ones(len(ring.coords))] @ hc.T
            pts16 = np.round(pts[:, :2] * 16).astype(np.int32)
            cv2.fillPoly(alpha, [pts16], value, cv2.LINE_AA, 4)
    a = alpha[..., None].astype(np.float32) / 255
    dark = np.array([25, 20, 30], np.float32)
    canvas = (canvas * (1 - a) + dark * a).astype(np.uint8)
    _draw_tape(canvas, s, tape)
    model = layout_mm()
    if markers:
        for m, p in enumerate(model):
            if m not in missing:
                _draw_marker(canvas, (p - ORIGIN_MM) * s, 15 * s)
    w, h = size
    # camera homography: cell mm -> image px, scaled so the layout spans about 75 % of the width
    ppmm = 0.75 * w / 1120
    rot = rng.uniform(-0.03, 0.03)
    c, sn = np.cos(rot), np.sin(rot)
    cam = np.array([[ppmm * c, -ppmm * sn, 0], [ppmm * sn, ppmm * c, 0], [0, 0, 1]])
    cam[:2, 2] = (
        np.array([w / 2, h / 2]) - cam[:2, :2] @ np.array([560, 140]) + rng.uniform(-20, 20, 2)
    )
    cam[2, :2] = rng.uniform(-2e-5, 2e-5, 2)
    cam = cam / cam[2, 2]
    full = cam @ np.linalg.inv(hc)
    image = cv2.warpPerspective(
        canvas, full, (w, h), flags=cv2.INTER_AREA, borderValue=(60, 110, 160)
    )
    ramp_u = np.linspace(0, 1, w, dtype=np.float32)[None, :]
    light = 0.8 + 0.35 * ramp_u * np.linspace(1, 0.6, h, dtype=np.float32)[:, None]
    noise = rng.standard_normal(image.shape, dtype=np.float32) * 3
    noisy = image * light[..., None] + noise
    image = np.clip(noisy, 0, 255).astype(np.uint8)
    q = np.c_[model, np.ones(10)] @ cam.T
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    return SyntheticScene(image, q[:, :2] / q[:, 2:], dict(areas), buf.tobytes())


@contextmanager
def camera_server(frames: list[bytes], delay_s: float = 0.0) -> Iterator[str]:
    """A real HTTP camera on loopback serving the frames in turn at /capture; yields its URL."""
    from flask import Flask, Response

    app = Flask("test_camera")
    state = {"n": 0}

    @app.get("/capture")
    def capture() -> Response:
        import time

        time.sleep(delay_s)
        frame = frames[state["n"] % len(frames)]
        state["n"] += 1
        return Response(frame, mimetype="image/jpeg")

    @app.get("/healthz")
    def healthz() -> str:
        return "ok"

    with served(app, quiet=False) as url:
        yield url


@functools.lru_cache(maxsize=1)
def shared_model() -> MarkerUNet:
    """The shipped marker model, loaded once per test session."""
    return load_model()


@contextmanager
def raw_server(handler: Callable[[socket.socket], None]) -> Iterator[str]:
    """A TCP server on loopback whose connections are handled by `handler`; yields its URL."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    listener.settimeout(0.2)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except TimeoutError:
                continue
            with conn:
                handler(conn)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        listener.close()


@contextmanager
def serve_app(app: Any) -> Iterator[str]:
    """A WSGI app (the edge server) served over real HTTP on loopback, threaded, as
    `python -m edge` serves it (JSON errors for http.server's own refusals); yields its URL."""
    from edge.web.serving import JsonErrorRequestHandler

    server = make_server(
        "127.0.0.1", 0, app, threaded=True, request_handler=JsonErrorRequestHandler
    )
    thread = threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_port}"
    finally:
        server.shutdown()
        thread.join(5)
