"""What clients send: a multipart form (`curl -F image=@photo.jpg`), the image types' aliases, no
type at all; the 415 for a type that is not an image, the 413 that names the limit; and query
parameters that are unknown, repeated or contradict each other, refused by name."""

from __future__ import annotations

import io
from typing import Any

import cv2
import numpy as np
import pytest
import requests
from edge_fixtures import render_scene, serve_app, shared_model
from flask import Flask
from flask.testing import FlaskClient
from werkzeug.datastructures import FileStorage
from werkzeug.test import encode_multipart

from edge import create_app


@pytest.fixture(scope="module")
def scene_jpeg() -> bytes:
    return render_scene(3).jpeg


@pytest.fixture(scope="module")
def app() -> Flask:
    return create_app({"model": shared_model(), "camera_url": "http://127.0.0.1:9"})


@pytest.fixture(scope="module")
def client(app: Flask) -> FlaskClient:
    return app.test_client()


def error_of(response: Any, status: int, code: str) -> str:
    """The JSON error's message, after checking its status and code."""
    assert response.status_code == status, response.get_data(as_text=True)
    assert response.get_json()["error"]["code"] == code
    return str(response.get_json()["error"]["message"])


def post_form(
    client: FlaskClient, fields: dict[str, tuple[bytes, str] | str], path: str = "/v1/delivery"
) -> Any:
    """Post a multipart form encoded in memory (the test client's own encoding spools a large
    body to a temporary file that it leaves for the garbage collector to close)."""
    values = {
        name: FileStorage(io.BytesIO(v[0]), filename=v[1], name=name) if isinstance(v, tuple) else v
        for name, v in fields.items()
    }
    boundary, body = encode_multipart(values)
    return client.post(path, data=body, content_type=f"multipart/form-data; boundary={boundary}")


def test_a_multipart_form_with_one_file_is_analysed(client: FlaskClient, scene_jpeg: bytes) -> None:
    response = post_form(client, {"image": (scene_jpeg, "photo.jpg")})
    assert response.status_code == 200, response.get_data(as_text=True)
    assert response.get_json()["destination"] == 2


def test_curl_dash_f_over_http_any_field_name(app: Flask, scene_jpeg: bytes) -> None:
    """requests' files= is what curl -F sends: a multipart body, the part typed by its name."""
    with serve_app(app) as url:
        answer = requests.post(
            f"{url}/v1/delivery",
            files={"photo": ("photo.jpg", scene_jpeg, "application/octet-stream")},
            timeout=30,
        )
        drawn = requests.post(
            f"{url}/v1/delivery/visualization",
            files={"image": ("photo.jpg", scene_jpeg)},
            timeout=30,
        )
    assert answer.status_code == 200, answer.text
    assert answer.json()["destination"] == 2
    assert drawn.status_code == 200 and drawn.content.startswith(b"\x89PNG")


@pytest.mark.parametrize("kind", ["image/jpg", "image/pjpeg", "application/octet-stream", None])
def test_the_image_types_aliases_and_no_type_are_taken(
    client: FlaskClient, scene_jpeg: bytes, kind: str | None
) -> None:
    response = client.post("/v1/delivery", data=scene_jpeg, content_type=kind)
    assert response.status_code == 200, response.get_data(as_text=True)


def test_the_bytes_decide_not_the_declared_type(client: FlaskClient, scene_jpeg: bytes) -> None:
    image = cv2.imdecode(np.frombuffer(scene_jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    png = cv2.imencode(".png", image)[1].tobytes()
    response = client.post("/v1/delivery", data=png, content_type="image/jpeg")
    assert response.status_code == 200, response.get_data(as_text=True)
    assert response.get_json()["destination"] == 2


@pytest.mark.parametrize(
    "kind", ["text/plain", "application/json", "application/x-www-form-urlencoded", "image/gif"]
)
def test_a_type_that_is_not_a_taken_image_type_is_415(client: FlaskClient, kind: str) -> None:
    message = error_of(
        client.post("/v1/delivery", data=b"GIF89a...", content_type=kind),
        415,
        "unsupported_media_type",
    )
    assert kind in message and "multipart/form-data" in message


def test_a_form_needs_exactly_one_file(client: FlaskClient, scene_jpeg: bytes) -> None:
    two = post_form(client, {"a": (scene_jpeg, "a.jpg"), "b": (scene_jpeg, "b.jpg")})
    message = error_of(two, 400, "bad_parameter")
    assert "exactly one file field" in message and "'a'" in message and "'b'" in message
    none = post_form(client, {"note": "hi"})
    assert "this one 0" in error_of(none, 400, "bad_parameter")
    response = post_form(client, {"image": (b"", "empty.jpg")})
    assert "empty" in error_of(response, 400, "bad_parameter")


def test_the_413_names_the_limit_for_a_body_and_for_a_form(scene_jpeg: bytes) -> None:
    small = create_app({"model": shared_model(), "max_image_bytes": 1000}).test_client()
    for response in (
        small.post("/v1/delivery", data=scene_jpeg, content_type="image/jpeg"),
        post_form(small, {"image": (scene_jpeg, "p.jpg")}),
    ):
        message = error_of(response, 413, "image_too_large")
        assert "1000 bytes" in message and "max_image_bytes" in message


@pytest.mark.parametrize(
    ("query", "named"),
    [
        ("dest=2", "'dest' (did you mean destination?)"),
        ("storageId=2", "'storageId' (storageId belongs to the original demo's"),
        ("destination=2&foo=1", "unknown query parameter 'foo'"),
        ("destination=2&destination=3", "destination is given 2 times"),
        ("exclude=1&exclude=3", "exclude is given 2 times; give it once (a list is comma-sep"),
        ("destination=2&exclude=2", "destination=2 is also in exclude='2'"),
        ("destination=3&exclude=1,3", "destination=3 is also in exclude='1,3'"),
    ],
)
@pytest.mark.parametrize("path", ["/v1/delivery", "/v1/delivery/visualization"])
def test_unknown_repeated_and_contradictory_parameters_are_400s_naming_them(
    client: FlaskClient, path: str, query: str, named: str
) -> None:
    message = error_of(client.get(f"{path}?{query}"), 400, "bad_parameter")
    assert named in message, message


def test_an_upload_with_an_unknown_parameter_is_refused_before_it_is_read(
    client: FlaskClient, scene_jpeg: bytes
) -> None:
    response = client.post("/v1/delivery?dest=2", data=scene_jpeg, content_type="image/jpeg")
    assert "'dest'" in error_of(response, 400, "bad_parameter")


@pytest.mark.parametrize(
    ("query", "named"),
    [
        ("storageId=3&destination=2", "unknown query parameter 'destination'"),
        ("storageId=3&storageId=2", "storageId is given 2 times"),
        ("storageid=3", "'storageid' (did you mean storageId?)"),
    ],
)
def test_the_legacy_endpoint_refuses_what_the_original_never_sent(
    client: FlaskClient, query: str, named: str
) -> None:
    response = client.get(f"/AI_Service/compute_deliveryInformation?{query}")
    assert named in error_of(response, 400, "bad_parameter")
