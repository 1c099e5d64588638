"""The camera server over real HTTP on loopback: sim and file backends, health, bad parameters."""

import contextlib
import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import requests

from agv.camera import (
    BackendError,
    FileBackend,
    Picamera2Backend,
    create_server,
    make_backend,
    serve_in_background,
    start_sim_camera_server,
)
from agv.sim.world import SimWorld


@pytest.fixture(scope="module")
def sim_server():
    world = SimWorld(seed=21)
    world.lay_drop_area(2, 1)
    with serve_in_background(world) as server:
        yield server


def decode(content: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(content, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None, f"{len(content)} bytes are not an image"
    return image


def test_capture_returns_a_jpeg_of_the_requested_width(sim_server):
    r = requests.get(f"{sim_server.url}/capture", params={"width": 640}, timeout=10)
    assert r.status_code == 200 and r.headers["Content-Type"] == "image/jpeg"
    assert decode(r.content).shape == (round(2464 * 640 / 3280), 640, 3)


@pytest.mark.slow
def test_capture_is_full_resolution_by_default(sim_server):
    r = requests.get(f"{sim_server.url}/capture", timeout=30)
    assert r.status_code == 200 and decode(r.content).shape == (2464, 3280, 3)


def test_health(sim_server):
    r = requests.get(f"{sim_server.url}/healthz", timeout=5)
    assert r.status_code == 200 and r.json() == {"status": "ok", "full_width": 3280}


def test_binds_to_loopback(sim_server):
    assert sim_server.url.startswith("http://127.0.0.1:")


@pytest.mark.parametrize("width", ["abc", "0", "63", "3281", "-5", "12.5", "", "\u00b2"])
def test_bad_width_is_a_400_with_a_json_error(sim_server, width):
    r = requests.get(f"{sim_server.url}/capture", params={"width": width}, timeout=5)
    assert r.status_code == 400
    err = r.json()["error"]
    assert err["code"] == "bad_parameter" and repr(width) in err["message"]


def test_concurrent_requests_all_succeed(sim_server):
    results: list[int] = []

    def fetch() -> None:
        r = requests.get(f"{sim_server.url}/capture", params={"width": 320}, timeout=20)
        results.append(len(decode(r.content)) if r.status_code == 200 else -1)

    threads = [threading.Thread(target=fetch) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [240] * 6


def write_images(folder: Path) -> list[Path]:
    paths = []
    for i, shade in enumerate((40, 200)):
        img = np.full((120, 160, 3), shade, np.uint8)
        p = folder / f"frame{i}.{'jpg' if i == 0 else 'png'}"
        cv2.imwrite(str(p), img)
        paths.append(p)
    return paths


def test_file_backend_serves_one_image_unchanged(tmp_path):
    (jpg, _) = write_images(tmp_path)
    with serve_in_background(FileBackend(jpg)) as server:
        r = requests.get(f"{server.url}/capture", timeout=5)
        assert r.content == jpg.read_bytes()
        small = requests.get(f"{server.url}/capture?width=80", timeout=5)
        assert decode(small.content).shape == (60, 80, 3)
        assert requests.get(f"{server.url}/capture?width=161", timeout=5).status_code == 400


def test_file_backend_cycles_through_a_folder(tmp_path):
    write_images(tmp_path)
    with serve_in_background(FileBackend(tmp_path)) as server:
        means = [
            decode(requests.get(f"{server.url}/capture", timeout=5).content).mean()
            for _ in range(3)
        ]
    assert means[0] < 100 < means[1] and abs(means[2] - means[0]) < 5


def test_a_vanished_file_is_a_503_naming_it(tmp_path):
    for image in write_images(tmp_path):
        with serve_in_background(FileBackend(image)) as server:
            image.unlink()
            for query in ("", "?width=80"):
                r = requests.get(f"{server.url}/capture{query}", timeout=5)
                assert r.status_code == 503, query
                error = r.json()["error"]
                assert error["code"] == "camera_unavailable" and image.name in error["message"]
            assert requests.get(f"{server.url}/healthz", timeout=5).status_code == 503


def test_file_backend_errors_name_the_path(tmp_path):
    with pytest.raises(BackendError, match="does not exist"):
        FileBackend(tmp_path / "missing.jpg")
    with pytest.raises(BackendError, match="holds no"):
        FileBackend(tmp_path)
    with pytest.raises(BackendError, match="needs --image"):
        make_backend("file")
    with pytest.raises(BackendError, match="unknown backend 'gopro'"):
        make_backend("gopro")


def test_picamera2_absent_is_a_clear_error():
    with pytest.raises(BackendError, match="picamera2 package"):
        Picamera2Backend()


def _camera_command(*args: str) -> list[str]:
    """The command line of the camera server with the file backend and the given options."""
    return [sys.executable, "-m", "agv.camera", "--backend", "file", *args]


def test_command_line_reports_a_missing_image(tmp_path):
    proc = subprocess.run(
        _camera_command("--image", str(tmp_path / "nope.jpg")),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_start_sim_camera_server_serves_the_live_world():
    world = SimWorld(seed=4)
    with start_sim_camera_server(world) as server:
        empty = decode(requests.get(f"{server.url}/capture?width=400", timeout=10).content)
        area = world.lay_drop_area(4, 2)
        laid = decode(requests.get(f"{server.url}/capture?width=400", timeout=10).content)
    u, v = np.round(world.remote_camera(400).project(np.array(area.drop_point_mm))[0]).astype(int)
    assert laid[v, u].mean() < 70 < empty[v, u].mean()


def test_command_line_serves_a_file(tmp_path):
    import socket
    import time

    (jpg, _) = write_images(tmp_path)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        _camera_command("--image", str(jpg), "--port", str(port)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30.0
        while True:
            try:
                health = requests.get(f"http://127.0.0.1:{port}/healthz", timeout=1)
                break
            except requests.ConnectionError:
                assert time.monotonic() < deadline and proc.poll() is None
                time.sleep(0.1)
        assert health.json()["full_width"] == 160
        r = requests.get(f"http://127.0.0.1:{port}/capture", timeout=5)
        assert r.headers["Content-Type"] == "image/jpeg" and r.content == jpg.read_bytes()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_the_root_is_a_json_index_of_the_endpoints(sim_server):
    """Before: GET / was Flask's HTML 404 page."""
    r = requests.get(f"{sim_server.url}/", timeout=5)
    assert r.status_code == 200 and r.headers["Content-Type"] == "application/json"
    index = r.json()
    assert index["full_width"] == 3280
    assert {"GET /capture", "GET /capture?width=W", "GET /healthz"} <= set(index["endpoints"])
    assert "64" in index["endpoints"]["GET /capture?width=W"]


@pytest.mark.parametrize(
    ("method", "path", "status", "code"),
    [
        ("GET", "/nope", 404, "not_found"),
        ("GET", "/capture/", 404, "not_found"),
        ("POST", "/capture", 405, "method_not_allowed"),
        ("DELETE", "/healthz", 405, "method_not_allowed"),
    ],
)
def test_unknown_paths_and_methods_are_json_errors_with_a_request_id(
    sim_server, method, path, status, code
):
    """Before: Flask's HTML 404 and 405 pages, and no request id in any error."""
    r = requests.request(method, f"{sim_server.url}{path}", timeout=5)
    assert r.status_code == status and r.headers["Content-Type"] == "application/json"
    error = r.json()["error"]
    assert error["code"] == code and len(error["request_id"]) == 12
    assert error["request_id"] == r.headers["X-Request-ID"]
    if status == 404:
        assert repr(path) in error["message"] and "GET /" in error["message"]
    else:
        assert "GET" in r.headers["Allow"]


def test_every_answer_has_its_own_request_id(sim_server):
    bad = requests.get(f"{sim_server.url}/capture", params={"width": "abc"}, timeout=5)
    again = requests.get(f"{sim_server.url}/capture", params={"width": "abc"}, timeout=5)
    ids = [r.json()["error"]["request_id"] for r in (bad, again)]
    assert ids[0] != ids[1] and ids == [bad.headers["X-Request-ID"], again.headers["X-Request-ID"]]
    health = requests.get(f"{sim_server.url}/healthz", timeout=5)
    assert len(health.headers["X-Request-ID"]) == 12


def test_the_in_process_server_logs_failures_but_not_each_answer(caplog, tmp_path):
    """The robot loop's terminal gets no access line per photo; a failing request still shows.
    Before: every line was dropped, the failure's too (and its answer was an HTML 500)."""

    class Broken(FileBackend):
        def capture_jpeg(self, width, quality):
            raise RuntimeError("sensor on fire")

    (image, _) = write_images(tmp_path)
    with caplog.at_level("INFO", logger="agv.camera"), serve_in_background(Broken(image)) as server:
        assert requests.get(f"{server.url}/healthz", timeout=5).status_code == 200
        failed = requests.get(f"{server.url}/capture", timeout=5)
    assert failed.status_code == 500 and failed.json()["error"]["code"] == "internal_error"
    assert "sensor on fire" not in failed.text  # the details stay in the server's log
    lines = [record.getMessage() for record in caplog.records if record.name == "agv.camera"]
    assert not any("/healthz" in line for line in lines), lines
    assert any("/capture" in line and "500" in line for line in lines), lines
    tracebacks = [record.exc_text or "" for record in caplog.records]
    assert any("sensor on fire" in text for text in tracebacks)


# The bounds of the server, over raw sockets: the deadline per request, the limits of the
# request's head, the methods, the cap on open connections.


@pytest.fixture
def image_file(tmp_path: Path) -> Path:
    return write_images(tmp_path)[0]


def address(server) -> tuple[str, int]:
    host, port = server.url.removeprefix("http://").rsplit(":", 1)
    return host, int(port)


def read_until_closed(sock: socket.socket, limit_s: float = 5.0) -> bytes:
    """Everything the server sends until it closes the connection (at most limit_s)."""
    sock.settimeout(limit_s)
    data = b""
    while chunk := sock.recv(65536):
        data += chunk
    return data


def exchange(server, request: bytes) -> tuple[int, dict[str, str], bytes]:
    """Send raw bytes, read the answer until the server closes: status, headers, body."""
    with socket.create_connection(address(server), timeout=5) as sock:
        sock.sendall(request)
        data = read_until_closed(sock)
    head, _, body = data.partition(b"\r\n\r\n")
    status_line, *lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.split(": ", 1) for line in lines)
    return int(status_line.split()[1]), headers, body


def test_a_client_dripping_its_headers_is_cut_off_at_the_deadline(image_file):
    """Each byte comes well within the timeout, but the request as a whole does not."""
    with serve_in_background(FileBackend(image_file), timeout_s=0.6) as server:
        with socket.create_connection(address(server), timeout=5) as sock:
            start = time.monotonic()
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
            answer = b""
            with pytest.raises(OSError):  # the server closed: a reset, or a broken pipe
                for _ in range(100):  # 10 s of dripping, were it not cut off
                    sock.sendall(b"X")
                    time.sleep(0.1)
                    sock.setblocking(False)
                    with contextlib.suppress(BlockingIOError):
                        answer += sock.recv(1024)
                        if answer == b"":
                            raise ConnectionResetError("closed")
                    sock.setblocking(True)
            cut_after_s = time.monotonic() - start
        # meanwhile the server still answers others at once
        assert requests.get(f"{server.url}/healthz", timeout=5).status_code == 200
    assert 0.5 <= cut_after_s < 2.5, cut_after_s
    assert answer == b""  # no answer to half a request: the connection is just closed


def test_a_silent_connection_is_closed_after_the_timeout(image_file, caplog):
    with (
        caplog.at_level("WARNING", logger="agv.camera"),
        serve_in_background(FileBackend(image_file), timeout_s=0.4) as server,
        socket.create_connection(address(server), timeout=5) as sock,
    ):
        start = time.monotonic()
        assert read_until_closed(sock) == b""
        closed_after_s = time.monotonic() - start
    assert 0.3 <= closed_after_s < 2.0, closed_after_s
    assert any("timed out" in record.getMessage() for record in caplog.records)


def test_a_kept_alive_connection_serves_several_requests_and_idles_out_quietly(image_file, caplog):
    with (
        caplog.at_level("INFO", logger="agv.camera"),
        serve_in_background(FileBackend(image_file), timeout_s=0.4) as server,
        socket.create_connection(address(server), timeout=5) as sock,
    ):
        request = b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
        sock.sendall(request + request)
        data = read_until_closed(sock)
    assert data.count(b"HTTP/1.1 200 OK") == 2 and data.count(b'"status":"ok"') == 2
    assert caplog.records == []  # neither the answers nor the idle close are logged


def test_an_oversized_header_is_a_json_431(image_file):
    with serve_in_background(FileBackend(image_file)) as server:
        huge = b"X-Big: " + b"a" * 20000 + b"\r\n"
        status, headers, body = exchange(server, b"GET /healthz HTTP/1.1\r\n" + huge + b"\r\n")
        many = b"".join(b"X-%d: %d\r\n" % (i, i) for i in range(2000))
        status_many, _, body_many = exchange(server, b"GET / HTTP/1.1\r\n" + many + b"\r\n")
    assert status == status_many == 431 and headers["Content-Type"] == "application/json"
    error = json.loads(body)["error"]
    assert error["code"] == "request_header_fields_too_large" and "16384" in error["message"]
    assert error["request_id"] == headers["X-Request-ID"] and headers["Connection"] == "close"
    assert json.loads(body_many)["error"]["code"] == "request_header_fields_too_large"


def test_an_oversized_request_line_is_a_json_414(image_file):
    with serve_in_background(FileBackend(image_file)) as server:
        line = b"GET /capture?width=" + b"1" * 9000 + b" HTTP/1.1\r\n"
        status, headers, body = exchange(server, line + b"Host: x\r\n\r\n")
        just_under = b"GET /healthz?pad=" + b"p" * 8000 + b" HTTP/1.1\r\nHost: x\r\n"
        status_under, _, _ = exchange(server, just_under + b"Connection: close\r\n\r\n")
    assert status == 414 and json.loads(body)["error"]["code"] == "uri_too_long"
    assert "8192" in json.loads(body)["error"]["message"]
    assert status_under == 200


def test_a_garbled_request_line_is_a_json_400(image_file):
    with serve_in_background(FileBackend(image_file)) as server:
        status, headers, body = exchange(server, b"GET /healthz HTTP/1.1 extra\r\n\r\n")
    error = json.loads(body)["error"]
    assert status == 400 and error["code"] == "bad_request"
    assert error["request_id"] == headers["X-Request-ID"]


@pytest.mark.parametrize("method", ["POST", "PUT", "PATCH", "OPTIONS", "BREW"])
def test_only_get_and_head_are_served_others_are_a_json_405(image_file, method):
    with serve_in_background(FileBackend(image_file)) as server:
        request = f"{method} /capture HTTP/1.1\r\nHost: x\r\nContent-Length: 16\r\n\r\n"
        # the body is never read: it must not be taken for a second request on the connection
        status, headers, body = exchange(server, request.encode() + b"GET / HTTP/1.1\r\n\r\n")
    assert status == 405 and headers["Allow"] == "GET, HEAD"
    assert headers["Content-Type"] == "application/json" and headers["Connection"] == "close"
    error = json.loads(body)["error"]
    assert error["code"] == "method_not_allowed" and error["request_id"] == headers["X-Request-ID"]


def test_head_answers_the_headers_of_get_without_the_body(image_file):
    with serve_in_background(FileBackend(image_file)) as server:
        head = requests.head(f"{server.url}/capture", timeout=5)
        get = requests.get(f"{server.url}/capture", timeout=5)
    assert head.status_code == 200 and head.content == b""
    assert head.headers["Content-Length"] == get.headers["Content-Length"] == str(len(get.content))
    assert head.headers["Content-Type"] == "image/jpeg"
    assert head.headers["Cache-Control"] == "no-store"
    assert get.headers["Server"] == "agv-camera"  # no Python version given away


def test_connections_over_the_cap_are_closed_at_once(image_file):
    with serve_in_background(FileBackend(image_file), max_connections=2) as server:
        held = [socket.create_connection(address(server), timeout=5) for _ in range(2)]
        try:
            time.sleep(0.2)  # both accepted, each holding its thread
            with socket.create_connection(address(server), timeout=5) as extra:
                start = time.monotonic()
                assert read_until_closed(extra) == b""
                assert time.monotonic() - start < 1.0
        finally:
            for sock in held:
                sock.close()
        deadline = time.monotonic() + 5
        while True:  # the slots come back once the held connections end
            try:
                assert requests.get(f"{server.url}/healthz", timeout=2).status_code == 200
                break
            except requests.ConnectionError:
                assert time.monotonic() < deadline
                time.sleep(0.05)


def test_the_server_refuses_bad_settings(image_file):
    with pytest.raises(ValueError, match="timeout_s=0"):
        create_server(FileBackend(image_file), port=0, timeout_s=0)
    with pytest.raises(ValueError, match="jpeg_quality=101"):
        create_server(FileBackend(image_file), port=0, jpeg_quality=101)
    with pytest.raises(ValueError, match="max_connections=0"):
        create_server(FileBackend(image_file), port=0, max_connections=0)


def test_command_line_refuses_a_bad_timeout_and_a_taken_port(image_file, capsys):
    from agv.camera.__main__ import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--backend", "file", "--image", str(image_file), "--timeout", "0"])
    assert exit_info.value.code == 2 and "--timeout 0.0 must be > 0" in capsys.readouterr().err
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["--backend", "file", "--image", str(image_file), "--port", str(port)])
    assert code == 2 and f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err
