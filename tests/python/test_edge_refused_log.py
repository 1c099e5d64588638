"""Requests refused before the pipeline ran are in the request log too (an operator sees a robot
being refused), with their status and what they sent; a 401 and the page's own polling are not.
And one error code per status, whichever HTTP server answers."""

from __future__ import annotations

import json
import socket
from typing import Any

import pytest
from edge_fixtures import render_scene, serve_app, shared_model
from flask import Flask
from flask.testing import FlaskClient

from edge import create_app
from edge.errors import HTTP_ERROR_CODES
from edge.serve.gunicorn_errors import json_error_bytes


@pytest.fixture
def app() -> Flask:
    return create_app(
        {
            "model": shared_model(),
            "camera_url": "http://127.0.0.1:9",
            "camera_allow_list": ["cam:8000"],
            "max_query_bytes": 64,
        }
    )


@pytest.fixture
def client(app: Flask) -> FlaskClient:
    return app.test_client()


def logged(client: FlaskClient) -> list[dict[str, Any]]:
    return list(client.get("/v1/requests").get_json()["requests"])


@pytest.mark.parametrize(
    ("path", "status", "code"),
    [
        ("/AI_Service/compute_deliveryInformation?storageId=3&cameraHostname=evil:80", 400,
         "camera_not_allowed"),
        ("/v1/delivery?dest=2", 400, "bad_parameter"),
        ("/v1/delivery?destination=2&exclude=2", 400, "bad_parameter"),
        ("/v1/delivery?destination=9", 404, "unknown_destination"),
        ("/v1/nothing-here", 404, "not_found"),
        ("/v1/delivery?exclude=" + "1," * 40, 414, "query_too_long"),
    ],
)  # fmt: skip
def test_a_refusal_is_listed_with_its_status_code_and_query(
    client: FlaskClient, path: str, status: int, code: str
) -> None:
    response = client.get(path)
    assert response.status_code == status
    (entry,) = logged(client)
    assert entry["request_id"] == response.headers["X-Request-ID"]
    assert (entry["status"], entry["error"]["code"], entry["method"]) == (status, code, "GET")
    assert entry["endpoint"] == path.split("?")[0]
    assert entry["query_string"] == path.partition("?")[2][:300]
    assert entry["error"]["message"] == response.get_json()["error"]["message"]
    assert entry["visualization"] is None and entry["destination"] is None


def test_an_upload_of_the_wrong_type_is_listed(client: FlaskClient) -> None:
    client.post("/v1/delivery", data=b"hello", content_type="text/plain")
    (entry,) = logged(client)
    assert (entry["status"], entry["error"]["code"], entry["method"]) == (
        415,
        "unsupported_media_type",
        "POST",
    )


def test_a_pipeline_failure_is_listed_once_with_its_drawing(client: FlaskClient) -> None:
    plain = render_scene(1, markers=False, size=(820, 616)).jpeg
    response = client.post("/v1/delivery", data=plain, content_type="image/jpeg")
    assert response.status_code == 422
    (entry,) = logged(client)
    assert entry["error"]["code"] == "markers_not_found" and "status" not in entry
    assert entry["visualization"] is not None


def test_unauthorized_and_the_page_polls_are_not_listed() -> None:
    app = create_app({"model": shared_model(), "api_token": "t0k", "camera_url": "http://x:9"})
    client = app.test_client()
    assert client.get("/v1/delivery?dest=2").status_code == 401  # no token: not logged
    auth = {"Authorization": "Bearer t0k"}
    for path in ("/ui/static/missing.js", "/v1/requests/nope/visualization", "/healthz"):
        client.get(path, headers=auth)
    assert client.get("/v1/requests", headers=auth).get_json()["requests"] == []
    client.get("/v1/delivery?dest=2", headers=auth)  # with the token: logged
    listed = client.get("/v1/requests", headers=auth).get_json()["requests"]
    assert [e["error"]["code"] for e in listed] == ["bad_parameter"]


def test_the_page_shows_a_refused_request(client: FlaskClient) -> None:
    """The page's script reads the refused entry's own fields (the browser test draws it)."""
    with client.get("/ui/static/app.js") as response:
        script = response.get_data(as_text=True)
    assert "r.query_string !== undefined" in script and "r.status" in script


def test_431_has_one_code_for_the_development_server_and_gunicorn(app: Flask) -> None:
    headers = "".join(f"X-H{i}: v\r\n" for i in range(120)).encode()
    with serve_app(app) as url:
        host, port = url.split("//")[1].split(":")
        with socket.create_connection((host, int(port)), timeout=5) as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n" + headers + b"\r\n")
            answer = sock.makefile("rb").read()
    head, _, body = answer.partition(b"\r\n\r\n")
    assert b" 431 " in head.split(b"\r\n")[0], head
    dev_code = json.loads(body)["error"]["code"]
    gunicorn_body = json_error_bytes(431, "Request Header Fields Too Large", "").split(b"\r\n\r\n")[
        1
    ]
    assert dev_code == json.loads(gunicorn_body)["error"]["code"] == "headers_too_large"
    assert HTTP_ERROR_CODES[431] == "headers_too_large"
