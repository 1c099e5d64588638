"""The edge server's HTTP API on loopback: responses match the OpenAPI document, every error case
is JSON with the documented status, and the request log serves its drawings."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from typing import Any

import cv2
import jsonschema
import numpy as np
import pytest
from edge_fixtures import camera_server, render_scene, shared_model
from flask import Flask
from flask.testing import FlaskClient
from openapi_spec_validator import validate
from shapely.geometry import box

from edge import create_app
from edge.vision.droppoint import drop_point
from edge.web.openapi import openapi_document


@pytest.fixture(scope="module")
def scene_jpeg() -> bytes:
    return render_scene(3).jpeg


@pytest.fixture(scope="module")
def camera(scene_jpeg: bytes) -> Iterator[str]:
    with camera_server([scene_jpeg]) as url:
        yield url


def make_app(camera_url: str, **cfg: Any) -> Flask:
    settings = {
        "TESTING": True,
        "model": shared_model(),
        "camera_url": camera_url,
        "camera_read_timeout_s": 2.0,
        "camera_total_timeout_s": 3.0,
        **cfg,
    }
    return create_app(settings)


@pytest.fixture(scope="module")
def client(camera: str) -> FlaskClient:
    return make_app(camera, camera_allow_list=[camera.split("//")[1]]).test_client()


def schema(name: str) -> dict[str, Any]:
    doc = openapi_document()
    return {"$ref": f"#/components/schemas/{name}", "components": doc["components"]}


def check(body: Any, name: str) -> None:
    jsonschema.validate(body, schema(name))


def assert_error(response: Any, status: int, code: str) -> dict[str, Any]:
    assert response.status_code == status, response.get_data(as_text=True)
    assert response.mimetype == "application/json"
    body = response.get_json()
    check(body, "Error")
    assert body["error"]["code"] == code
    assert body["error"]["request_id"] == response.headers["X-Request-ID"]
    return body


def test_openapi_document_is_valid(client: FlaskClient) -> None:
    doc = client.get("/openapi.json").get_json()
    validate(doc)
    assert "/v1/delivery" in doc["paths"]


def test_healthz(client: FlaskClient) -> None:
    assert client.get("/healthz").status_code == 200


def test_delivery_from_the_camera_matches_truth_and_schema(client: FlaskClient) -> None:
    response = client.get("/v1/delivery")
    assert response.status_code == 200
    body = response.get_json()
    check(body, "Delivery")
    truth = drop_point(render_scene(3).areas[2].intersection(box(280, 0, 560, 280)))
    assert body["destination"] == 2
    err = np.hypot(body["drop_point_mm"]["x"] - truth.x_mm, body["drop_point_mm"]["y"] - truth.y_mm)
    assert err < 3.0
    assert body["radius_mm"] == pytest.approx(truth.radius_mm, abs=2.0)
    assert 0 < body["confidence"] <= 1
    assert [c["destination"] for c in body["candidates"]] == [2]
    assert all(p is not None for p in body["markers_px"])
    assert body["image_size"] == [1640, 1232]
    assert {"fetch_ms", "decode_ms", "markers_ms", "total_ms"} <= set(body["timings_ms"])


def test_upload_jpeg_and_png(client: FlaskClient, scene_jpeg: bytes) -> None:
    r = client.post("/v1/delivery", data=scene_jpeg, content_type="image/jpeg")
    assert r.status_code == 200
    check(r.get_json(), "Delivery")
    decoded = cv2.imdecode(np.frombuffer(scene_jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert decoded is not None
    ok, png = cv2.imencode(".png", decoded)
    assert ok
    r2 = client.post("/v1/delivery?destination=2", data=png.tobytes(), content_type="image/png")
    assert r2.status_code == 200
    assert r2.get_json()["drop_point_mm"]["x"] == pytest.approx(
        r.get_json()["drop_point_mm"]["x"], abs=1.0
    )


def test_legacy_endpoint(client: FlaskClient, camera: str) -> None:
    # the original's storageId 3 is destination 2, the one that holds the scene's drop area
    r = client.get("/AI_Service/compute_deliveryInformation?storageId=3&cameraId=0")
    assert r.status_code == 200
    body = r.get_json()
    check(body, "Legacy")
    r2 = client.get(
        "/AI_Service/compute_deliveryInformation?storageId=3&cameraHostname="
        + camera.split("//")[1]
    )
    assert r2.status_code == 200
    assert r2.get_json()["xcoordinate"] == pytest.approx(body["xcoordinate"], abs=0.01)


@pytest.mark.parametrize(
    ("query", "status", "code"),
    [
        ("destination=two", 400, "bad_parameter"),
        ("destination=", 400, "bad_parameter"),  # the document says integer: empty is not one
        ("exclude=1,x", 400, "bad_parameter"),
        ("destination=" + "9" * 40, 404, "unknown_destination"),  # an integer, just no such one
        ("destination=0", 404, "unknown_destination"),
        ("destination=5", 404, "unknown_destination"),
        ("exclude=9", 404, "unknown_destination"),
        ("destination=1", 422, "no_drop_area"),
        ("exclude=2", 422, "no_drop_area"),
    ],
)
def test_delivery_parameter_errors(client: FlaskClient, query: str, status: int, code: str) -> None:
    assert_error(client.get(f"/v1/delivery?{query}"), status, code)


def test_legacy_parameter_errors(client: FlaskClient) -> None:
    assert_error(client.get("/AI_Service/compute_deliveryInformation"), 400, "bad_parameter")
    assert_error(
        client.get("/AI_Service/compute_deliveryInformation?storageId=a"), 400, "bad_parameter"
    )
    assert_error(
        client.get("/AI_Service/compute_deliveryInformation?storageId=7"),
        404,
        "unknown_destination",
    )


def test_upload_errors(client: FlaskClient) -> None:
    assert_error(
        client.post("/v1/delivery", data=b"xx", content_type="text/plain"),
        415,
        "unsupported_media_type",
    )
    assert_error(
        client.post("/v1/delivery", data=b"", content_type="image/jpeg"), 400, "bad_parameter"
    )
    assert_error(
        client.post("/v1/delivery", data=b"garbage" * 10, content_type="image/jpeg"),
        422,
        "image_undecodable",
    )


def test_image_without_markers_is_422(client: FlaskClient) -> None:
    plain = render_scene(1, markers=False, size=(820, 616)).jpeg
    body = assert_error(
        client.post("/v1/delivery", data=plain, content_type="image/jpeg"), 422, "markers_not_found"
    )
    assert "markers" in body["error"]["message"]


def test_area_too_small_is_422(camera: str, scene_jpeg: bytes) -> None:
    app = make_app(camera, object_radius_mm=200.0)
    r = app.test_client().post("/v1/delivery", data=scene_jpeg, content_type="image/jpeg")
    body = assert_error(r, 422, "area_too_small")
    assert "200.0 mm" in body["error"]["message"]


def test_oversized_upload_is_413(camera: str, scene_jpeg: bytes) -> None:
    app = make_app(camera, max_image_bytes=10_000)
    r = app.test_client().post("/v1/delivery", data=scene_jpeg, content_type="image/jpeg")
    assert_error(r, 413, "image_too_large")


def test_camera_unreachable_is_502() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app = make_app(f"http://127.0.0.1:{port}")
    assert_error(app.test_client().get("/v1/delivery"), 502, "camera_unreachable")


def test_camera_too_slow_is_504(scene_jpeg: bytes) -> None:
    with camera_server([scene_jpeg], delay_s=1.0) as url:
        app = make_app(url, camera_read_timeout_s=0.3)
        assert_error(app.test_client().get("/v1/delivery"), 504, "camera_timeout")


def test_unknown_route_and_method_are_json(client: FlaskClient) -> None:
    assert_error(client.get("/nope"), 404, "not_found")
    assert_error(client.delete("/v1/delivery"), 405, "method_not_allowed")


def test_visualization_is_a_png(client: FlaskClient) -> None:
    r = client.get("/v1/delivery/visualization")
    assert r.status_code == 200
    assert r.mimetype == "image/png"
    img = cv2.imdecode(np.frombuffer(r.data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.shape[1] > img.shape[0]
    failed = client.get("/v1/delivery/visualization?destination=1")
    body = assert_error(failed, 422, "no_drop_area")
    drawing = client.get(f"/v1/requests/{body['error']['request_id']}/visualization")
    assert drawing.status_code == 200 and drawing.mimetype == "image/png"


def test_request_log_lists_requests_and_their_drawings(camera: str, scene_jpeg: bytes) -> None:
    client = make_app(camera, request_log_size=2).test_client()
    ids = [
        client.post("/v1/delivery", data=scene_jpeg, content_type="image/jpeg").get_json()[
            "request_id"
        ]
        for _ in range(2)
    ]
    failed = client.get("/v1/delivery?destination=1")
    listing = client.get("/v1/requests").get_json()
    check(listing, "Requests")
    held = [r["request_id"] for r in listing["requests"]]
    assert held == [failed.headers["X-Request-ID"], ids[1]]  # newest first, capacity 2
    assert listing["requests"][0]["error"]["code"] == "no_drop_area"
    assert listing["requests"][1]["drop_point_mm"] is not None
    png = client.get(f"/v1/requests/{ids[1]}/visualization")
    assert png.status_code == 200 and png.data[:4] == b"\x89PNG"
    assert_error(client.get(f"/v1/requests/{ids[0]}/visualization"), 404, "unknown_request")


def test_missing_weights_is_a_clear_start_up_error(tmp_path: Any) -> None:
    from edge.errors import ModelLoadError

    with pytest.raises(ModelLoadError, match="not found"):
        create_app({"weights_path": str(tmp_path / "none.pt")})
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ModelLoadError, match="unreadable"):
        create_app({"weights_path": str(bad)})


def test_server_threads_fetch_from_the_camera_at_the_same_time(
    camera: str, scene_jpeg: bytes
) -> None:
    """Each fetch has its own connection (no shared, thread-unsafe session): parallel request
    threads all get the whole frame."""
    svc = make_app(camera).extensions["edge"]
    seen: list[bytes] = []
    workers = [threading.Thread(target=lambda: seen.append(svc.camera_bytes()())) for _ in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert seen == [scene_jpeg] * 4
