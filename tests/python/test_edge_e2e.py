"""The whole path on loopback, with the simulator's remote-camera scenes and their truth:
agv.camera's real camera server -> the edge server over HTTP (werkzeug) -> JSON, checked against
the drop points the simulator computed."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import requests
from edge_fixtures import shared_model
from werkzeug.serving import make_server

from agv.camera.server import serve_in_background
from agv.edge_client import EdgeClient, EdgeClientConfig
from agv.edge_client import EdgeError as ClientEdgeError
from agv.sim.remote_scene import RemoteScene, render_remote_scene
from edge import create_app
from edge.config import EdgeConfig
from edge.vision.markers import detect_markers
from edge.vision.pipeline import analyse_destination


class SceneSource:
    """A camera frame source that serves one rendered scene (switchable)."""

    def __init__(self, scene: RemoteScene) -> None:
        self.scene = scene
        self.full_width = scene.image_bgr.shape[1]

    def capture_jpeg(self, width: int | None, quality: int) -> bytes:
        return self.scene.jpeg

    def healthy(self) -> bool:
        return True


@pytest.fixture(scope="module")
def scenes() -> dict[str, RemoteScene]:
    return {
        "two": render_remote_scene(41, destinations_with_area=[2, 4]),
        "none": render_remote_scene(42, destinations_with_area=[], width=1640, height=1232),
    }


@pytest.fixture(scope="module")
def stack(scenes: dict[str, RemoteScene]) -> Iterator[dict[str, Any]]:
    source = SceneSource(scenes["two"])
    with serve_in_background(source) as camera:
        host = camera.url.split("//")[1]
        app = create_app(
            {"model": shared_model(), "camera_url": camera.url, "camera_allow_list": [host]}
        )
        server = make_server("127.0.0.1", 0, app, threaded=True)
        thread = threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True)
        thread.start()
        try:
            yield {
                "edge": f"http://127.0.0.1:{server.server_port}",
                "camera": host,
                "source": source,
            }
        finally:
            server.shutdown()
            thread.join(5)


def _error_mm(body: dict[str, Any], scene: RemoteScene, k: int) -> float:
    truth = scene.areas[k].drop_point_mm
    return float(
        np.hypot(body["drop_point_mm"]["x"] - truth[0], body["drop_point_mm"]["y"] - truth[1])
    )


def test_delivery_over_http_is_within_3_mm_of_truth(stack, scenes) -> None:
    scene = scenes["two"]
    r = requests.get(stack["edge"] + "/v1/delivery", timeout=30)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["destination"] == 2  # the lowest destination holding an area
    assert _error_mm(body, scene, 2) < 3.0
    assert body["radius_mm"] == pytest.approx(scene.areas[2].radius_mm, abs=1.5)
    assert [c["destination"] for c in body["candidates"]] == [2, 4]
    assert _error_mm(body["candidates"][1], scene, 4) < 3.0
    markers = np.array(body["markers_px"], dtype=float)
    assert np.linalg.norm(markers - scene.markers_px, axis=1).max() < 1.5
    assert body["image_size"] == [3280, 2464]


def test_exclude_and_destination_over_http(stack, scenes) -> None:
    r = requests.get(stack["edge"] + "/v1/delivery", params={"exclude": "1,2"}, timeout=30)
    assert r.json()["destination"] == 4
    assert _error_mm(r.json(), scenes["two"], 4) < 3.0
    r = requests.get(stack["edge"] + "/v1/delivery", params={"destination": 3}, timeout=30)
    assert r.status_code == 422 and r.json()["error"]["code"] == "no_drop_area"


def test_the_robots_client_and_the_legacy_endpoint(stack, scenes) -> None:
    client = EdgeClient(stack["edge"], EdgeClientConfig(read_timeout_s=30.0, attempts=1))
    delivery = client.delivery(exclude=[2])
    assert delivery.destination == 4
    truth = scenes["two"].areas[4].drop_point_mm
    assert np.hypot(delivery.drop_point_x_mm - truth[0], delivery.drop_point_y_mm - truth[1]) < 3
    legacy = requests.get(  # the original's storageId 3 is destination 2, in its own frame
        stack["edge"] + "/AI_Service/compute_deliveryInformation",
        params={"storageId": 3, "cameraHostname": stack["camera"], "cameraId": 0},
        timeout=30,
    ).json()
    truth2 = scenes["two"].areas[2].drop_point_mm
    x2, y2 = 1120.0 - legacy["xcoordinate"], 280.0 - legacy["ycoordinate"]
    assert np.hypot(x2 - truth2[0], y2 - truth2[1]) < 3


def test_empty_scene_is_no_drop_area_for_the_client(stack, scenes) -> None:
    stack["source"].scene = scenes["none"]
    try:
        client = EdgeClient(stack["edge"], EdgeClientConfig(read_timeout_s=30.0, attempts=1))
        with pytest.raises(ClientEdgeError) as info:
            client.delivery()
        assert (info.value.status, info.value.code) == (422, "no_drop_area")
    finally:
        stack["source"].scene = scenes["two"]


def test_stages_on_a_distorted_sim_scene(scenes) -> None:
    scene = scenes["two"]
    cfg = EdgeConfig()
    markers = detect_markers(scene.image_bgr, shared_model(), cfg)
    assert markers.found.all()
    assert np.linalg.norm(markers.markers_px - scene.markers_px, axis=1).max() < 1.5
    assert markers.residual_px < 1.0  # the lens fit absorbs the distortion
    assert markers.lens.k1 != 0.0
    for k in (1, 2, 3, 4):
        res = analyse_destination(scene.image_bgr, markers, k, cfg)
        if k not in scene.areas:
            assert res is None
            continue
        assert res is not None
        truth = scene.areas[k]
        err = np.hypot(
            res.drop.x_mm - truth.drop_point_mm[0], res.drop.y_mm - truth.drop_point_mm[1]
        )
        assert err < 3.0
        assert res.drop.radius_mm == pytest.approx(truth.radius_mm, abs=1.5)
