"""The edge server's own page (/ui) through Flask's test client: it is where / leads, it shows the
configuration (escaped), its assets are served, its script reads only fields the API has, and it
adds no JSON endpoint that the OpenAPI document does not describe."""

from __future__ import annotations

import re
from typing import Any

import pytest
from edge_fixtures import render_scene, shared_model
from flask import Flask
from flask.testing import FlaskClient

from edge import create_app
from edge.web.openapi import openapi_document
from edge.web.ui import config_summary

CAMERA_URL = "http://cam.example:8000"
ALLOW_LIST = ["cam.example:8000", "10.0.0.5:8000"]
APP_JS = "/ui/static/app.js"


def make_app(**cfg: Any) -> Flask:
    settings = {"TESTING": True, "model": shared_model(), "camera_url": CAMERA_URL, **cfg}
    return create_app(settings)


def fetch(client: FlaskClient, path: str) -> tuple[int, str, str]:
    """Status, mimetype and text of a GET (the response closed: static files are open files)."""
    with client.get(path) as response:
        return response.status_code, response.mimetype or "", response.get_data(as_text=True)


@pytest.fixture(scope="module")
def client() -> FlaskClient:
    return make_app(camera_allow_list=ALLOW_LIST).test_client()


def test_the_server_root_leads_to_the_page(client: FlaskClient) -> None:
    response = client.get("/")
    assert response.status_code == 302
    assert response.headers["Location"] == "/ui/"


def test_the_page_shows_the_configuration(client: FlaskClient) -> None:
    response = client.get("/ui/")
    assert response.status_code == 200 and response.mimetype == "text/html"
    html = response.get_data(as_text=True)
    config = html[html.index('id="config"') :]
    assert CAMERA_URL in config and ", ".join(ALLOW_LIST) in config
    assert "unet_markers.pt" in config and "8 · 16 · 32 · 64" in config
    assert re.findall(r'<option value="(\d+)">', html) == ["1", "2", "3", "4"]


def test_the_page_escapes_configured_values() -> None:
    app = make_app(camera_url="http://cam:8000/<script>x</script>")
    html = app.test_client().get("/ui/").text
    assert "<script>x</script>" not in html
    assert "&lt;script&gt;x&lt;/script&gt;" in html


def test_the_configuration_summary_names_the_model_file() -> None:
    app = make_app(weights_path="/models/retrained_v2.pt", request_log_size=7)
    summary = config_summary(app.extensions["edge"])
    assert summary["model_file"] == "retrained_v2.pt"
    assert summary["request_log_size"] == 7 and summary["camera_allow_list"] == []
    assert "(last 7)" in app.test_client().get("/ui/").text


def test_the_page_does_not_show_camera_credentials() -> None:
    app = make_app(
        camera_url="http://cam:pw1@cam.example:8000",
        camera_allow_list=["user:pw2@cam2:8000", "http://u:pw3@cam3:8000"],
    )
    html = app.test_client().get("/ui/").text
    assert "pw1" not in html and "pw2" not in html and "pw3" not in html
    assert "***@cam2:8000" in html and "http://***@cam3:8000" in html


def test_the_page_assets_are_served(client: FlaskClient) -> None:
    html = client.get("/ui/").text
    assets = re.findall(r'(?:src|href)="(/ui/static/[^"]+)"', html)
    assert sorted(assets) == [APP_JS, "/ui/static/style.css"]
    served = {a: fetch(client, a)[:2] for a in assets}
    assert served == {APP_JS: (200, "text/javascript"), "/ui/static/style.css": (200, "text/css")}
    assert fetch(client, "/ui/static/missing.js")[0] == 404


def test_the_script_reads_only_fields_the_api_has(client: FlaskClient) -> None:
    answer = client.post("/v1/delivery", data=render_scene(5).jpeg, content_type="image/jpeg")
    assert answer.status_code == 200, answer.text
    summary = client.get("/v1/requests").get_json()["requests"][0]
    assert client.get("/v1/delivery?dest=2").status_code == 400  # refused: its own fields
    refused = client.get("/v1/requests").get_json()["requests"][0]
    script = fetch(client, APP_JS)[2]
    read_from_log = set(re.findall(r"\br\.([a-z_]+)", script))
    assert read_from_log and read_from_log <= set(summary) | set(refused)
    read_from_delivery = set(re.findall(r"\bbody\.([a-z_]+)", script)) - {"requests", "error"}
    assert read_from_delivery and read_from_delivery <= set(answer.get_json())
    assert summary["visualization"] == f"/v1/requests/{summary['request_id']}/visualization"


def test_the_page_adds_no_undocumented_json_endpoint(client: FlaskClient) -> None:
    documented = set(openapi_document()["paths"])
    served = {
        re.sub(r"<(?:\w+:)?(\w+)>", r"{\1}", rule.rule)
        for rule in client.application.url_map.iter_rules()
        if not rule.endpoint.endswith("static") and not rule.endpoint.startswith("ui.")
    }
    assert served == documented
