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
from harness.faulty_camera import FaultyCamera, faulty_camera

from agv.config import AgvConfig, apply_overrides, load_config
from agv.edge_client import EdgeClient, EdgeClientConfig, EdgeError
from edge import create_app
from edge.config import EdgeConfig
from edge.config import load_config as load_edge_config
from edge.web.guard import UI_COOKIE, ui_cookie_value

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
    "/AI_Service/compute_deliveryInformation?storageId=3",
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
        legacy = get(edge, "/AI_Service/compute_deliveryInformation?storageId=3", **headers)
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


def test_the_page_sends_a_browser_without_the_cookie_to_sign_in(edge: str) -> None:
    for path in ("/", "/ui/"):
        answer = requests.get(f"{edge}{path}", allow_redirects=False, timeout=10)
        assert answer.status_code == 302 and answer.headers["Location"].endswith("/ui/login")
    form = get(edge, "/ui/login")
    assert form.status_code == 200 and 'name="token"' in form.text and TOKEN not in form.text


def test_signing_in_sets_a_cookie_that_is_not_the_token_and_opens_page_and_api(edge: str) -> None:
    with requests.Session() as browser:
        answer = browser.post(
            f"{edge}/ui/login", data={"token": TOKEN}, allow_redirects=False, timeout=10
        )
        assert answer.status_code == 302 and answer.headers["Location"].endswith("/ui/")
        set_cookie = answer.headers["Set-Cookie"]
        assert "HttpOnly" in set_cookie and "SameSite=Strict" in set_cookie
        assert "Max-Age=43200" in set_cookie  # a working day, then sign in again
        assert TOKEN not in set_cookie
        assert browser.cookies[UI_COOKIE] == ui_cookie_value(TOKEN)
        page = browser.get(f"{edge}/ui/", timeout=10)
        assert page.status_code == 200 and "Last requests" in page.text
        assert browser.get(f"{edge}/v1/requests", timeout=10).status_code == 200


def test_a_wrong_sign_in_or_a_forged_cookie_opens_nothing(edge: str) -> None:
    browser = {"Accept": "text/html,application/xhtml+xml,*/*;q=0.8"}
    answer = requests.post(f"{edge}/ui/login", data={"token": WRONG}, headers=browser, timeout=10)
    assert answer.status_code == 401 and "Wrong token" in answer.text  # the form again
    assert answer.headers["Content-Type"].startswith("text/html")
    assert "Set-Cookie" not in answer.headers
    for forged in (ui_cookie_value(WRONG), TOKEN, ""):
        assert_401(requests.get(f"{edge}/v1/requests", cookies={UI_COOKIE: forged}, timeout=10))
    too_big = requests.post(
        f"{edge}/ui/login", data={"token": "x" * 5000}, headers=browser, timeout=10
    )
    assert too_big.status_code == 413 and "Set-Cookie" not in too_big.headers
    assert too_big.headers["Content-Type"].startswith("text/html")


def test_a_refused_sign_in_is_a_json_error_for_a_client_that_is_not_a_browser(edge: str) -> None:
    wrong = requests.post(f"{edge}/ui/login", data={"token": WRONG}, timeout=10)  # Accept: */*
    assert_401(wrong)
    assert "Set-Cookie" not in wrong.headers and WRONG not in wrong.text
    too_big = requests.post(f"{edge}/ui/login", data={"token": "x" * 5000}, timeout=10)
    assert too_big.status_code == 413 and "Set-Cookie" not in too_big.headers
    error = too_big.json()["error"]
    assert error["code"] == "image_too_large" and "4096 bytes" in error["message"]


def test_without_a_token_the_sign_in_page_leads_straight_to_the_page() -> None:
    app = create_app({"model": shared_model(), "camera_url": "http://127.0.0.1:9"})
    answer = app.test_client().get("/ui/login")
    assert answer.status_code == 302 and answer.headers["Location"].endswith("/ui/")
