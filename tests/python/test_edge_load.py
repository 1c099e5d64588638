"""The edge server as it runs in production (gunicorn, two workers, the README's config file)
under a short load from 8 clients, and the requests gunicorn refuses before the app sees them.

The 60 s load test with latency percentiles is tools/bench_reliability.py; this one checks that
nothing fails, no worker restarts and the memory does not run away, in about 20 s.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import requests
from harness.loadgen import (
    Served,
    camera_command,
    free_port,
    gunicorn_command,
    run_load,
    sequential_latency_ms,
    served,
)

from agv.sim.remote_scene import render_remote_scene
from edge.serve.gunicorn_errors import json_error_bytes

pytestmark = pytest.mark.slow
WORKERS = 2
TOKEN = "load-token-5c2e"  # the production server runs with a token: it must work under load
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def edge_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    folder: Path = tmp_path_factory.mktemp("scenes")
    for i in range(2):  # two scenes, served in turn, with the area in different destinations
        scene = render_remote_scene(300 + i, destinations_with_area=[1 + 2 * i])
        (folder / f"scene_{i}.jpg").write_bytes(scene.jpeg)
    camera_port, edge_port = free_port(), free_port()
    with served(camera_command(camera_port, folder), camera_port) as camera:
        env = {"EDGE_CAMERA_URL": camera.url, "EDGE_API_TOKEN": TOKEN}
        with served(gunicorn_command(edge_port, WORKERS), edge_port, env, WORKERS) as edge:
            yield edge


def raw_exchange(url: str, request: bytes) -> tuple[int, str, dict[str, Any]]:
    """Send raw bytes, read the whole answer: (status, content type, JSON body)."""
    host, port = url.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=10) as sock:
        sock.sendall(request)
        answer = b""
        while chunk := sock.recv(65536):
            answer += chunk
    head, _, body = answer.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
    return int(lines[0].split()[1]), headers.get("Content-Type", ""), json.loads(body)


def test_eight_clients_get_only_good_answers_and_workers_stay_flat(edge_server: Served) -> None:
    url = edge_server.url + "/v1/delivery"
    sequential_latency_ms(url, 2 * WORKERS, headers=AUTH)  # every worker has answered once
    pids_before = sorted(edge_server.worker_rss_mb())
    rss_before = sum(edge_server.worker_rss_mb().values())
    report = run_load(url, clients=8, duration_s=8.0, headers=AUTH)
    rss_after = sum(edge_server.worker_rss_mb().values())
    assert report.errors == 0, report.outcomes()
    assert len(report.samples) >= 8  # every client was answered at least once
    assert sorted(edge_server.worker_rss_mb()) == pids_before  # no worker died or restarted
    assert len(pids_before) == WORKERS
    assert rss_after < 1.3 * rss_before, (rss_before, rss_after)
    assert edge_server.log_text().count("marker model loaded") == WORKERS  # once per worker


def test_a_request_line_over_gunicorns_limit_is_a_json_414(edge_server: Served) -> None:
    query = "exclude=" + "1," * 3000
    status, content_type, body = raw_exchange(
        edge_server.url, f"GET /v1/delivery?{query} HTTP/1.1\r\nHost: x\r\n\r\n".encode()
    )
    assert (status, content_type) == (414, "application/json")
    assert body["error"]["code"] == "request_line_too_long"


def test_too_many_header_fields_and_a_bad_method_are_json_errors(edge_server: Served) -> None:
    headers = "".join(f"X-H{i}: v\r\n" for i in range(80))
    status, content_type, body = raw_exchange(
        edge_server.url, f"GET /healthz HTTP/1.1\r\nHost: x\r\n{headers}\r\n".encode()
    )
    assert (status, content_type) == (431, "application/json")
    assert body["error"]["code"] == "headers_too_large"  # the development server's code too
    status, content_type, body = raw_exchange(
        edge_server.url, b"G\x01T /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
    )
    assert (status, content_type) == (400, "application/json")
    assert set(body["error"]) == {"code", "message", "request_id"}


def test_the_apps_own_refusals_come_through_gunicorn(edge_server: Served) -> None:
    query = "exclude=" + "1," * 1500  # over the app's 2048 bytes, under gunicorn's 4094
    status, content_type, body = raw_exchange(
        edge_server.url, f"GET /v1/delivery?{query} HTTP/1.1\r\nHost: x\r\n{_auth()}\r\n".encode()
    )
    assert (status, content_type, body["error"]["code"]) == (
        414,
        "application/json",
        "query_too_long",
    )
    status, _, body = raw_exchange(
        edge_server.url, b"GET /v1/delivery HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
    )
    assert (status, body["error"]["code"]) == (401, "unauthorized")


def test_every_worker_lists_and_draws_every_request(edge_server: Served) -> None:
    """The request log is shared by the workers: whichever worker answers /v1/requests lists the
    requests of both, and draws any of them (the robot's dashboard fetches its own by id)."""
    url = edge_server.url
    with ThreadPoolExecutor(max_workers=4) as pool:  # concurrent, so both workers serve
        answers = list(
            pool.map(
                lambda _: requests.get(url + "/v1/delivery", headers=AUTH, timeout=30), range(8)
            )
        )
    assert [a.status_code for a in answers] == [200] * 8
    ids = {a.json()["request_id"] for a in answers}
    listings = [requests.get(url + "/v1/requests", headers=AUTH, timeout=10) for _ in range(6)]
    for listing in listings:
        held = {r["request_id"]: r for r in listing.json()["requests"]}
        assert ids <= set(held)
    pids = {held[i]["worker_pid"] for i in ids}
    assert pids <= set(edge_server.worker_rss_mb()) and len(pids) == WORKERS
    for rid in ids:
        drawing = requests.get(f"{url}/v1/requests/{rid}/visualization", headers=AUTH, timeout=10)
        assert drawing.status_code == 200, drawing.text
        assert drawing.content.startswith(b"\x89PNG")


def _auth() -> str:
    return "".join(f"{k}: {v}\r\n" for k, v in AUTH.items()) + "Connection: close\r\n"


def test_the_server_still_answers_and_never_logged_the_token(edge_server: Served) -> None:
    assert sequential_latency_ms(edge_server.url + "/v1/delivery", 1, headers=AUTH)[0] > 0
    log = edge_server.log_text()
    assert "marker model loaded" in log and TOKEN not in log


def test_json_error_bytes_is_a_whole_http_answer() -> None:
    raw = json_error_bytes(414, "URI Too Long", "line of 9000 bytes")
    head, _, body = raw.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 414 URI Too Long\r\n")
    assert f"Content-Length: {len(body)}".encode() in head
    error = json.loads(body)["error"]
    assert error["code"] == "request_line_too_long"
    assert error["message"] == "URI Too Long: line of 9000 bytes"
