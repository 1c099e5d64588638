"""Acquisition: fetching from a real camera server on loopback, and decoding, with typed errors."""

from __future__ import annotations

import socket
import time

import cv2
import numpy as np
import pytest
from edge_fixtures import camera_server, raw_server

from edge.acquire import (
    capture_url,
    decode_image,
    fetch_image,
    image_size,
    legacy_camera_url,
)
from edge.config import EdgeConfig
from edge.errors import (
    CameraImageTooLargeError,
    CameraNotAllowedError,
    CameraTimeoutError,
    CameraUnreachableError,
    ImageDecodeError,
    ImageTooLargeError,
)

CFG = EdgeConfig(
    camera_connect_timeout_s=0.5, camera_read_timeout_s=0.4, camera_total_timeout_s=1.0
)


def _jpeg(w: int = 64, h: int = 48) -> bytes:
    ok, buf = cv2.imencode(".jpg", np.full((h, w, 3), 128, np.uint8))
    assert ok
    return buf.tobytes()


def test_fetch_returns_the_cameras_bytes() -> None:
    frame = _jpeg()
    with camera_server([frame]) as url:
        assert fetch_image(capture_url(url), CFG) == frame


def test_capture_url_appends_capture_only_to_a_base_url() -> None:
    assert capture_url("http://cam:8000") == "http://cam:8000/capture"
    assert capture_url("http://cam:8000/still.jpg") == "http://cam:8000/still.jpg"
    with pytest.raises(CameraUnreachableError, match="ftp://x"):
        capture_url("ftp://x")


def test_unreachable_camera_is_a_502_error() -> None:
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(CameraUnreachableError, match=str(port)) as info:
        fetch_image(f"http://127.0.0.1:{port}/capture", CFG)
    assert info.value.status == 502


def test_camera_error_status_is_unreachable() -> None:
    def answer_500(conn: socket.socket) -> None:
        conn.recv(4096)
        conn.sendall(b"HTTP/1.1 500 Oops\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")

    with raw_server(answer_500) as url, pytest.raises(CameraUnreachableError, match="500"):
        fetch_image(url + "/capture", CFG)


def test_slow_camera_times_out_with_504() -> None:
    with camera_server([_jpeg()], delay_s=1.5) as url:
        started = time.monotonic()
        with pytest.raises(CameraTimeoutError) as info:
            fetch_image(capture_url(url), CFG)
    assert info.value.status == 504
    assert time.monotonic() - started < 1.4


def test_dripping_camera_hits_the_total_deadline() -> None:
    def drip(conn: socket.socket) -> None:
        conn.recv(4096)
        conn.sendall(
            b"HTTP/1.1 200 OK\r\nContent-Type: image/jpeg\r\nContent-Length: 100000\r\n\r\n"
        )
        for _ in range(40):  # 2 kB every 0.05 s: never a read timeout, but far too slow
            try:
                conn.sendall(b"\xff" * 2000)
            except OSError:
                return
            time.sleep(0.05)

    with raw_server(drip) as url, pytest.raises(CameraTimeoutError, match="took over"):
        fetch_image(url + "/capture", CFG)


def test_oversized_camera_image_is_a_502_of_its_own() -> None:
    """413 is the client's fault (an upload); a camera sending too much is a camera error."""
    with camera_server([b"\xff" * 5000]) as url:
        with pytest.raises(CameraImageTooLargeError, match="declares 5000 bytes, over 1000") as e:
            fetch_image(capture_url(url), CFG.replace(max_image_bytes=1000))
    assert (e.value.status, e.value.code) == (502, "camera_image_too_large")


def test_decode_jpeg_and_png() -> None:
    img = np.random.default_rng(0).integers(0, 255, (30, 40, 3), dtype=np.uint8)
    ok, png = cv2.imencode(".png", img)
    assert ok
    assert np.array_equal(decode_image(png.tobytes(), CFG), img)
    assert decode_image(_jpeg(40, 30), CFG).shape == (30, 40, 3)


def test_corrupt_image_is_a_decode_error() -> None:
    with pytest.raises(ImageDecodeError, match="13 bytes"):
        decode_image(b"not a jpeg!!!", CFG)
    with pytest.raises(ImageDecodeError, match="empty"):
        decode_image(b"", CFG)
    with pytest.raises(ImageDecodeError):
        decode_image(_jpeg()[:200], CFG)


def test_pixel_limit_is_checked_from_the_header() -> None:
    data = _jpeg(400, 300)
    assert image_size(data) == (400, 300)
    with pytest.raises(ImageTooLargeError, match="400x300"):
        decode_image(data, CFG.replace(max_image_pixels=100_000))


def test_legacy_hostname_must_be_on_the_allow_list() -> None:
    cfg = CFG.replace(camera_allow_list=["cam1:8000"])
    assert legacy_camera_url("cam1:8000", cfg) == "http://cam1:8000"
    with pytest.raises(CameraNotAllowedError, match="evil.example"):
        legacy_camera_url("evil.example", cfg)
