"""The camera misbehaving, over real HTTP: the edge server on loopback, its camera a faulty
camera server on loopback (harness.faulty_camera). Each fault gets its own 502/504 JSON error
within the configured total timeout, and the next good request succeeds."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import requests
from edge_fixtures import raw_server, render_scene, serve_app, shared_model
from harness.faulty_camera import FaultyCamera, faulty_camera

from edge import create_app

CONNECT_S, READ_S, TOTAL_S = 0.5, 0.6, 1.5
MARGIN_S = 0.5  # thread scheduling, the JSON answer, loopback


@pytest.fixture(scope="module")
def scene_jpeg() -> bytes:
    return render_scene(3).jpeg


@pytest.fixture(scope="module")
def camera(scene_jpeg: bytes) -> Iterator[FaultyCamera]:
    # 1 byte every 0.25 s: each receive well inside the 0.6 s read timeout (2.4x, so that a
    # late wake-up of the camera's thread on a loaded CI machine does not turn the drip into a
    # stall: at 0.4 s it was 1.5x), the image never whole
    with faulty_camera(scene_jpeg, drip_interval_s=0.25, huge_bytes=64 << 20) as cam:
        yield cam


def edge_app(camera_url: str, **cfg: Any) -> Any:
    return create_app(
        {
            "model": shared_model(),
            "camera_url": camera_url,
            "camera_connect_timeout_s": CONNECT_S,
            "camera_read_timeout_s": READ_S,
            "camera_total_timeout_s": TOTAL_S,
            "max_image_bytes": 4_000_000,
            **cfg,
        }
    )


@pytest.fixture(scope="module")
def edge(camera: FaultyCamera) -> Iterator[str]:
    with serve_app(edge_app(camera.url)) as url:
        yield url


def get_delivery(edge: str) -> tuple[requests.Response, float]:
    started = time.monotonic()
    response = requests.get(f"{edge}/v1/delivery", timeout=30)
    return response, time.monotonic() - started


def assert_json_error(response: requests.Response, status: int, code: str) -> str:
    assert response.status_code == status, response.text
    assert response.headers["Content-Type"] == "application/json"
    error = response.json()["error"]
    assert error["code"] == code, error
    assert error["request_id"] == response.headers["X-Request-ID"]
    return str(error["message"])


@pytest.mark.parametrize(
    ("mode", "status", "code", "said"),
    [
        ("drip", 504, "camera_timeout", f"took over {TOTAL_S} s"),
        ("stall", 504, "camera_timeout", f"nothing for {READ_S} s"),
        ("close_mid_body", 502, "camera_incomplete", "closed the connection after"),
        ("html", 502, "camera_not_an_image", "'text/html'"),
        ("huge", 502, "camera_image_too_large", "over 4000000 bytes"),
        ("error_500", 502, "camera_unreachable", "HTTP 500"),
    ],
)
def test_camera_fault_is_its_error_in_time_then_good_again(
    camera: FaultyCamera, edge: str, mode: str, status: int, code: str, said: str
) -> None:
    camera.mode = mode
    response, elapsed_s = get_delivery(edge)
    message = assert_json_error(response, status, code)
    assert said in message
    assert elapsed_s < TOTAL_S + MARGIN_S, f"{mode}: {elapsed_s:.2f} s"
    assert camera.hits[mode] >= 1
    camera.mode = "good"
    good, _ = get_delivery(edge)
    assert good.status_code == 200, good.text
    assert good.json()["destination"] == 2


def test_camera_dripping_its_headers_is_cut_at_the_total_deadline() -> None:
    """Not only the body: the status line and headers are read under the deadline too."""

    def drip_head(conn: socket.socket) -> None:
        conn.recv(4096)
        for byte in b"HTTP/1.1 200 OK\r\nContent-Type: image/jpeg\r\nX-Pad: " + b"a" * 200:
            try:
                conn.sendall(bytes([byte]))
            except OSError:
                return
            time.sleep(0.1)

    with raw_server(drip_head) as camera_url, serve_app(edge_app(camera_url)) as edge:
        response, elapsed_s = get_delivery(edge)
    assert_json_error(response, 504, "camera_timeout")
    assert elapsed_s < TOTAL_S + MARGIN_S


def test_camera_redirect_is_not_followed() -> None:
    """A camera answering 302 to another address cannot make the edge server fetch it."""
    hits: list[bytes] = []
    with socket.socket() as trap:
        trap.bind(("127.0.0.1", 0))
        trap.listen(1)
        trap.settimeout(0.3)
        target = f"http://127.0.0.1:{trap.getsockname()[1]}/latest/meta-data/"

        def redirect(conn: socket.socket) -> None:
            conn.recv(4096)
            conn.sendall(
                f"HTTP/1.1 302 Found\r\nLocation: {target}\r\nContent-Length: 0\r\n\r\n".encode()
            )

        with raw_server(redirect) as camera_url, serve_app(edge_app(camera_url)) as edge:
            response, _ = get_delivery(edge)
        try:
            conn, _ = trap.accept()
            hits.append(conn.recv(100))
        except TimeoutError:
            pass
    message = assert_json_error(response, 502, "camera_unreachable")
    assert "302" in message and "redirects are not followed" in message
    assert hits == []


def test_camera_answer_with_a_content_encoding_is_refused() -> None:
    """A gzip-encoded answer is not read as an image (nor inflated: no decompression bomb)."""

    def gzipped(conn: socket.socket) -> None:
        conn.recv(4096)
        conn.sendall(
            b"HTTP/1.1 200 OK\r\nContent-Type: image/jpeg\r\nContent-Encoding: gzip\r\n"
            b"Content-Length: 4\r\n\r\n\x1f\x8b\x08\x00"
        )

    with raw_server(gzipped) as camera_url, serve_app(edge_app(camera_url)) as edge:
        response, _ = get_delivery(edge)
    assert "'gzip'" in assert_json_error(response, 502, "camera_not_an_image")


def test_faulty_camera_health_is_ok_in_every_mode(camera: FaultyCamera) -> None:
    """The fault is in the image, not in the liveness check (what a real broken camera does)."""
    try:
        for mode in FaultyCamera.MODES:
            camera.mode = mode
            health = requests.get(f"{camera.url}/healthz", timeout=2)
            assert (health.status_code, health.text) == (200, "ok")
    finally:
        camera.mode = "good"
    assert requests.get(f"{camera.url}/nope", timeout=2).status_code == 404


def test_faulty_camera_refuses_an_unknown_mode(camera: FaultyCamera) -> None:
    with pytest.raises(ValueError, match="'sleepy'"):
        camera.mode = "sleepy"
    assert camera.mode in FaultyCamera.MODES


def test_camera_name_lookup_that_hangs_is_cut_at_the_connect_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A dead DNS server: the lookup of the camera's name never answers. It is bounded like
    the connect (before: socket.create_connection's lookup had no timeout; 4 s here, and a
    real resolver retries for tens of seconds)."""
    release = threading.Event()
    real = socket.getaddrinfo

    def dead_dns(host: Any, *args: Any, **kwargs: Any) -> Any:
        if host == "camera.invalid":
            release.wait(4.0)
        return real(host, *args, **kwargs)

    monkeypatch.setattr(socket, "getaddrinfo", dead_dns)
    client = edge_app("http://camera.invalid:8000").test_client()
    try:
        started = time.monotonic()
        response = client.get("/v1/delivery")
        elapsed_s = time.monotonic() - started
    finally:
        release.set()
    assert response.status_code == 504, response.get_data(as_text=True)
    assert response.get_json()["error"]["code"] == "camera_timeout"
    assert elapsed_s < TOTAL_S + 1.0  # the lookup gets CONNECT_S (0.5 s); before: 4 s
