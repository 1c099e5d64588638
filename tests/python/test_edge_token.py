"""The optional shared API token: when EdgeConfig.api_token (EDGE_API_TOKEN) is set, every route
but /healthz and /openapi.json needs it (Authorization: Bearer, or X-API-Token), else a JSON 401;
compared in constant time; never in a log, the request log, an error or a header. The robot's
client sends it when its configuration has it."""

from __future__ import annotations

import hmac
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
from edge_fixtures import render_scene, serve_app, shared_model

from agv.config import AgvConfig, apply_overrides, load_config
from agv.edge_client import EdgeClient, EdgeClientConfig, EdgeError
from agv.sim.faulty_camera import FaultyCamera, faulty_camera
from edge import create_app
from edge.config import EdgeConfig
from edge.config import load_config as load_edge_config

TOKEN = "s3cret-Edge-Token-7d41"
WRONG = "s3cret-Edge-Token-7d40"  # one character off


@pytest.fixture(scope="module")
def camera() -> Iterator[FaultyCamera]:
    with faulty_camera(render_scene(3).jpeg) as cam:
        yield cam


@pytest.fixture(scope="module")
def edge(camera: FaultyCamera) -> Iterator[str]:
    app = create_app(
        {
            "model": shared_model(),
            "camera_url": camera.url,
            "camera_allow_list": [camera.url.split("//")[1]],
            "api_token": TOKEN,
        }
    )
    with serve_app(app) as url:
        yield url


def get(edge: str, path: str, **headers: str) -> requests.Response:
    return requests.get(f"{edge}{path}", headers=headers, timeout=10)


def assert_401(response: requests.Response) -> None:
    assert response.status_code == 401, response.text
    assert response.headers["Content-Type"] == "application/json"
    assert response.headers["WWW-Authenticate"].startswith("Bearer")
    error = response.json()["error"]
    assert error["code"] == "unauthorized"
    assert error["request_id"] == response.headers["X-Request-ID"]


PROTECTED = [
    "/v1/delivery",
    "/v1/delivery/visualization",
    "/v1/requests",
    "/v1/requests/abc/visualization",
    "/AI_Service/compute_deliveryInformation?storageId=2",
    "/ui/",
    "/no/such/route",  # an unknown route is a 401 too: without the token nothing is revealed
]
BAD_CREDENTIALS = [
    {},
    {"Authorization": f"Bearer {WRONG}"},
    {"Authorization": "Bearer"},
    {"Authorization": f"Basic {TOKEN}"},
    {"Authorization": f"Bearer {TOKEN}x"},
    {"Authorization": f"Bearer x{TOKEN}"},
    {"Authorization": f"Bearer {TOKEN[:-1]}"},
    {"Authorization": "Bearer \u00e9t\u00e9".encode().decode("latin-1")},  # non-ASCII bytes
    {"X-API-Token": WRONG},
    {"X-API-Token": ""},
]


@pytest.mark.parametrize("path", PROTECTED)
def test_protected_routes_refuse_without_the_right_token(edge: str, path: str) -> None:
    for headers in BAD_CREDENTIALS:
        assert_401(get(edge, path, **headers))


def test_open_paths_need_no_token(edge: str) -> None:
    assert get(edge, "/healthz").status_code == 200
    assert get(edge, "/openapi.json").json()["components"]["securitySchemes"]


def test_the_token_opens_every_route(edge: str) -> None:
    for headers in ({"Authorization": f"Bearer {TOKEN}"}, {"X-API-Token": TOKEN}):
        delivery = get(edge, "/v1/delivery", **headers)
        assert delivery.status_code == 200, delivery.text
        rid = delivery.json()["request_id"]
        assert get(edge, "/v1/requests", **headers).json()["requests"][0]["request_id"] == rid
        drawing = get(edge, f"/v1/requests/{rid}/visualization", **headers)
        assert drawing.headers["Content-Type"] == "image/png"
        legacy = get(edge, "/AI_Service/compute_deliveryInformation?storageId=2", **headers)
        assert legacy.status_code == 200, legacy.text
        assert get(edge, "/no/such/route", **headers).status_code == 404
    lowercase_scheme = get(edge, "/v1/requests", Authorization=f"bearer {TOKEN}")
    assert lowercase_scheme.status_code == 200


def test_the_token_is_never_logged_shown_or_echoed(
    edge: str, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]
) -> None:
    caplog.set_level(logging.DEBUG)
    answers = [
        get(edge, "/v1/delivery", Authorization=f"Bearer {WRONG}"),
        get(edge, "/v1/delivery", **{"X-API-Token": WRONG}),
        get(edge, "/v1/delivery?destination=1", Authorization=f"Bearer {TOKEN}"),  # a 422
        get(edge, "/v1/delivery", Authorization=f"Bearer {TOKEN}"),
        get(edge, "/healthz", Authorization=f"Bearer {TOKEN}"),
    ]
    log = get(edge, "/v1/requests", Authorization=f"Bearer {TOKEN}")
    assert [a.status_code for a in answers] == [401, 401, 422, 200, 200]
    captured = capfd.readouterr()
    assert "GET /v1/delivery" in caplog.text + captured.err  # the request log did record them
    seen = [caplog.text, captured.out, captured.err, log.text] + [
        a.text + str(a.headers) for a in answers
    ]
    for secret in (TOKEN, WRONG):
        assert not any(secret in text for text in seen), secret


def test_tokens_are_compared_in_constant_time(edge: str, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[Any, Any]] = []
    real = hmac.compare_digest

    def spy(a: Any, b: Any) -> bool:
        calls.append((type(a), type(b)))
        return real(a, b)

    monkeypatch.setattr(hmac, "compare_digest", spy)
    assert get(edge, "/v1/requests", Authorization=f"Bearer {TOKEN}").status_code == 200
    assert_401(get(edge, "/v1/requests", Authorization=f"Bearer {WRONG}"))
    assert calls == [(bytes, bytes), (bytes, bytes)]


def test_edge_token_comes_from_the_environment_and_is_not_in_repr() -> None:
    cfg = load_edge_config(environ={"EDGE_API_TOKEN": TOKEN})
    assert cfg.api_token == TOKEN
    assert TOKEN not in repr(cfg)
    assert EdgeConfig().api_token == ""  # off by default


def test_robot_client_sends_the_token(edge: str) -> None:
    fast = EdgeClientConfig(connect_timeout_s=1.0, read_timeout_s=10.0, attempts=2)
    with pytest.raises(EdgeError) as refused:
        EdgeClient(edge, fast, sleep_s=lambda _: None).delivery()
    assert (refused.value.status, refused.value.code) == (401, "unauthorized")  # not retried
    got = EdgeClient(edge, EdgeClientConfig(api_token=TOKEN)).delivery()
    assert got.destination == 2
    assert TOKEN not in repr(EdgeClientConfig(api_token=TOKEN))


def test_agv_config_takes_the_token_from_env_file_or_override(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("EDGE_API_TOKEN", raising=False)
    assert AgvConfig().edge.api_token == ""
    monkeypatch.setenv("EDGE_API_TOKEN", TOKEN)
    assert AgvConfig().edge.api_token == TOKEN  # the same variable the edge server reads
    path = tmp_path / "agv.yaml"
    path.write_text("edge:\n  api_token: from-the-file\n")
    assert load_config(path).edge.api_token == "from-the-file"
    assert apply_overrides(AgvConfig(), ["edge.api_token=abc"]).edge.api_token == "abc"
