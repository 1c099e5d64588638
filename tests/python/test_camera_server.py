"""The camera server over real HTTP on loopback: sim and file backends, health, bad parameters."""

import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
import requests

from agv.camera import (
    BackendError,
    FileBackend,
    Picamera2Backend,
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
    with caplog.at_level("INFO", logger="werkzeug"), serve_in_background(Broken(image)) as server:
        assert requests.get(f"{server.url}/healthz", timeout=5).status_code == 200
        failed = requests.get(f"{server.url}/capture", timeout=5)
    assert failed.status_code == 500 and failed.json()["error"]["code"] == "internal_error"
    assert "sensor on fire" not in failed.text  # the details stay in the server's log
    lines = [record.getMessage() for record in caplog.records if record.name == "werkzeug"]
    assert not any("/healthz" in line for line in lines), lines
    assert any("/capture" in line and "500" in line for line in lines), lines
