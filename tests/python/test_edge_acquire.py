"""Acquisition: fetching from a real camera server on loopback, and decoding, with typed errors."""

from __future__ import annotations

import socket
import time

import cv2
import numpy as np
import pytest
from edge_fixtures import camera_server, raw_server
from hypothesis import given, settings
from hypothesis import strategies as st

from edge.config import EdgeConfig
from edge.errors import (
    CameraImageTooLargeError,
    CameraNotAllowedError,
    CameraTimeoutError,
    CameraUnreachableError,
    ImageDecodeError,
    ImageTooLargeError,
)
from edge.serve.acquire import (
    capture_url,
    decode_image,
    fetch_image,
    image_header,
    image_size,
    legacy_camera_url,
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
    too_large = pytest.raises(CameraImageTooLargeError, match="declares 5000 bytes, over 1000")
    with camera_server([b"\xff" * 5000]) as url, too_large as e:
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


def _small(ext: str) -> bytes:
    img = np.random.default_rng(1).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    ok, buf = cv2.imencode(ext, img)
    assert ok
    return buf.tobytes()


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(
    base=st.sampled_from([_small(".jpg"), _small(".png")]),
    cut=st.integers(0, 4000),
    flips=st.lists(st.tuples(st.integers(0, 4000), st.integers(0, 255)), max_size=6),
)
def test_decode_of_mangled_images_only_raises_typed_errors(
    base: bytes, cut: int, flips: list[tuple[int, int]]
) -> None:
    """Truncated and byte-flipped JPEG/PNG: an image of the header's size or a 413/422 error,
    never another exception (OpenCV's included) and never more pixels than the bound."""
    data = bytearray(base[: max(cut, 1)] if cut < len(base) else base)
    for at, value in flips:
        if at < len(data):
            data[at] = value
    cfg = CFG.replace(max_image_pixels=2_000)
    try:
        image = decode_image(bytes(data), cfg)
    except (ImageDecodeError, ImageTooLargeError):
        return
    assert image.shape[0] * image.shape[1] <= 2_000


@settings(max_examples=200, derandomize=True, database=None, deadline=None)
@given(st.binary(max_size=64))
def test_image_header_of_any_bytes_is_a_size_or_a_decode_error(data: bytes) -> None:
    try:
        kind, w, h = image_header(b"\xff\xd8" + data)
    except ImageDecodeError as exc:
        assert "JPEG" in str(exc)
        return
    assert kind == "JPEG" and w > 0 and h > 0
