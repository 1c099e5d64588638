"""The original demo's endpoint answers the original robot as the original server did: its
storage numbering, its frame and a confidence in percent. The robot notebook's own client code
runs against the real edge app and a camera on loopback, and would drop at the right shape."""

from __future__ import annotations

import json
import urllib.request
from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np
import pytest
import requests
from edge_fixtures import (
    SyntheticScene,
    camera_server,
    default_area,
    render_scene,
    serve_app,
    shared_model,
)
from shapely import affinity
from shapely.geometry import Point

from edge import create_app
from edge.config import EdgeConfig
from edge.errors import UnknownDestinationError
from edge.vision.droppoint import DropPoint
from edge.web.legacy import destination_of_storage, seed_answer, seed_point_mm

AREAS = {1: default_area(1), 3: affinity.rotate(default_area(3), 40)}


def get_coordinates_from_server(
    server_hostname: str, camera_hostname: str, storage_id: int, failures: list[str]
) -> tuple[float, float]:
    """The robot's call, re-typed from `get_coordinates_from_server` in the original demo's
    selection_robot/selection_robot.ipynb (ICONgroupCWC/Demo.Percom23). Changes: the failure is
    recorded in `failures` instead of printed, and urlopen gets a timeout."""
    try:
        url_ = f"http://{server_hostname}/AI_Service/compute_deliveryInformation?storageId={storage_id}&cameraHostname={camera_hostname}&cameraId=1"  # noqa: E501
        url_response = urllib.request.urlopen(url_, timeout=60)
        string = url_response.read().decode("utf-8")
        json_obj = json.loads(string)
        x = json_obj["xcoordinate"]
        y = json_obj["ycoordinate"]
        return x, y
    except Exception as exc:  # the notebook: a bare except, then print and (0, 0)
        failures.append(repr(exc))
        return 0, 0


def robot_target(x_model: float, y_model: float, storage_id: int) -> tuple[float, float]:
    """The notebook's `move_to_coordinate`: the point relative to the square's near-edge
    middle, across (x_robot) and into the square (y_robot)."""
    y_robot = 280 - y_model
    x_robot = x_model - (storage_id - 1) * 280 - 140
    return x_robot, y_robot


@pytest.fixture(scope="module")
def scene() -> SyntheticScene:
    return render_scene(7, areas=AREAS)


@pytest.fixture(scope="module")
def servers(scene: SyntheticScene) -> Iterator[dict[str, str]]:
    turned = np.ascontiguousarray(scene.image_bgr[::-1, ::-1])  # the camera on the other side
    ok, buf = cv2.imencode(".jpg", turned, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    with camera_server([scene.jpeg]) as cam, camera_server([buf.tobytes()]) as cam_turned:
        hosts = {"upright": cam.split("//")[1], "turned": cam_turned.split("//")[1]}
        app = create_app(
            {
                "model": shared_model(),
                "camera_url": cam,
                "camera_allow_list": list(hosts.values()),
            }
        )
        with serve_app(app) as edge:
            yield {"edge": edge, "edge_host": edge.split("//")[1], **hosts}


def our_drop(servers: dict[str, str], destination: int) -> dict[str, Any]:
    r = requests.get(
        servers["edge"] + "/v1/delivery", params={"destination": destination}, timeout=60
    )
    assert r.status_code == 200, r.text
    return r.json()


def test_the_storage_numbering_and_frame_are_the_originals() -> None:
    cfg = EdgeConfig()
    assert [destination_of_storage(s, cfg) for s in (1, 2, 3, 4)] == [4, 3, 2, 1]
    assert seed_point_mm(100.0, 50.0, cfg) == (1020.0, 230.0)
    for s in (0, 5, -1):
        with pytest.raises(UnknownDestinationError, match=f"storageId {s} does not exist"):
            destination_of_storage(s, cfg)
    answer = seed_answer(DropPoint(427.426, 143.444, 82.389, 4.4), 0.98765, cfg)
    assert answer == {
        "xcoordinate": 692.57,
        "ycoordinate": 136.56,
        "radius-mm": 82.39,
        "confidence": 98.77,
    }


def test_the_mapping_follows_the_configured_layout() -> None:
    cfg = EdgeConfig().replace(marker_spacing_mm=300.0, marker_columns=4, destinations=3)
    assert [destination_of_storage(s, cfg) for s in (1, 2, 3)] == [3, 2, 1]
    assert seed_point_mm(100.0, 50.0, cfg) == (800.0, 250.0)
    with pytest.raises(
        UnknownDestinationError, match=r"storageId 4 does not exist \(valid: 1..3\)"
    ):
        destination_of_storage(4, cfg)


@pytest.mark.parametrize("camera", ["upright", "turned"])
def test_the_robot_notebook_drops_at_the_right_shape(
    servers: dict[str, str], scene: SyntheticScene, camera: str
) -> None:
    failures: list[str] = []
    # the turned camera's photo is another JPEG of the same cell: the same answer within 1 mm;
    # the upright one is the same photo, but the next request re-checks the last markers (the
    # warm path, a hundredth of a pixel off), which can move a sub-pixel outline's drop point
    # by a tenth of a millimetre; a mistake in the mapping would be tens of millimetres off
    tol_mm = 0.3 if camera == "upright" else 1.0
    for storage_id in (4, 3, 2, 1):  # the notebook counts storage_id down from 4
        x, y = get_coordinates_from_server(
            servers["edge_host"], servers[camera], storage_id, failures
        )
        k = 5 - storage_id
        if k not in AREAS:  # no drop area: our 422, which the notebook turns into (0, 0)
            assert (x, y) == (0, 0) and "422" in failures.pop()
            continue
        assert not failures, failures
        ours = our_drop(servers, k)["drop_point_mm"]  # the upright camera's, in the cell frame
        # mapped back through the original's convention: our drop point
        assert np.hypot(1120.0 - x - ours["x"], 280.0 - y - ours["y"]) <= tol_mm
        # the robot's own arithmetic lands inside its square, inside the shape, with room
        x_robot, y_robot = robot_target(x, y, storage_id)
        assert abs(x_robot) < 140 and 0 < y_robot < 280
        cell = Point(140 + 280 * (k - 1) - x_robot, y_robot)
        assert AREAS[k].contains(cell) and AREAS[k].exterior.distance(cell) > 20.0


def test_the_confidence_is_in_percent(servers: dict[str, str]) -> None:
    legacy = requests.get(
        servers["edge"] + "/AI_Service/compute_deliveryInformation",
        params={"storageId": "2", "cameraHostname": servers["upright"], "cameraId": "1"},
        timeout=60,
    )
    assert legacy.status_code == 200, legacy.text
    ours = our_drop(servers, 3)
    assert legacy.json()["confidence"] == pytest.approx(100 * ours["confidence"], abs=0.01)
    assert legacy.json()["confidence"] > 1.0  # a fraction would be a bug here
    assert legacy.json()["radius-mm"] == pytest.approx(ours["radius_mm"], abs=0.01)
