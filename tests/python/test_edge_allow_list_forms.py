"""The camera allow-list compares normal forms (scheme and host case, the default port, a trailing
slash, IPv6 spellings) and resolves nothing: `localhost` is `localhost`, never 127.0.0.1. Its
refusal names the key and its variable, not the entries."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from typing import Any

import pytest
from edge_fixtures import camera_server, render_scene, shared_model

from edge import create_app
from edge.config import ConfigError, EdgeConfig
from edge.errors import CameraNotAllowedError
from edge.web.allow_list import allowed_camera_url, normalised


@pytest.fixture(autouse=True)
def no_lookups(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Any]]:
    """Every name lookup recorded and refused: the comparison must need none."""
    lookups: list[Any] = []

    def refuse(*args: Any, **_: Any) -> list[Any]:
        lookups.append(args)
        raise OSError("no lookups in this test")

    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    yield lookups
    assert lookups == []


def allowed(name: str, *entries: str) -> str:
    return allowed_camera_url(name, EdgeConfig(camera_allow_list=entries))


@pytest.mark.parametrize(
    ("entry", "name"),
    [
        ("127.0.0.1:18000", "127.0.0.1:18000"),
        ("127.0.0.1:18000", "127.0.0.1:18000/"),
        ("127.0.0.1:18000", "http://127.0.0.1:18000"),
        ("127.0.0.1:18000", "HTTP://127.0.0.1:18000/"),
        ("127.0.0.1:18000/", "127.0.0.1:18000"),
        ("http://127.0.0.1:18000", "127.0.0.1:18000"),
        ("cam", "cam:80"),
        ("cam:80", "http://CAM"),
        ("Cam.Example:8000", "cam.example:8000"),
        ("https://cam", "https://cam:443/"),
        ("localhost:18000", "LOCALHOST:18000"),
        ("[::1]:8000", "[0:0:0:0:0:0:0:1]:8000"),
        ("cam:8000/still", "cam:8000/still/"),
    ],
)
def test_spellings_of_one_camera_match(entry: str, name: str) -> None:
    assert allowed(name, entry) == (entry if "://" in entry else f"http://{entry}")


@pytest.mark.parametrize(
    ("entry", "name"),
    [
        ("127.0.0.1:18000", "localhost:18000"),  # nothing is resolved
        ("localhost:18000", "127.0.0.1:18000"),
        ("127.0.0.1:18000", "127.0.0.1:18001"),
        ("127.0.0.1:18000", "127.0.0.1"),  # port 80, not 18000
        ("127.0.0.1:18000", "https://127.0.0.1:18000"),
        ("127.0.0.1:18000", "127.0.0.1:018000"),
        ("127.0.0.1:18000", "127.1:18000"),
        ("127.0.0.1:18000", "127.0.0.1.:18000"),
        ("127.0.0.1:18000", "127.0.0.1:18000/capture"),
        ("127.0.0.1:18000", "127.0.0.1:18000?x=1"),
        ("127.0.0.1:18000", "127.0.0.1:18000 "),
        ("127.0.0.1:18000", "127.0.0.1%3A18000"),
        ("127.0.0.1:18000", "[::ffff:127.0.0.1]:18000"),
        ("127.0.0.1:18000", "evil@127.0.0.1:18000"),
        ("u:pw@cam:8000", "other:pw@cam:8000"),
        ("cam:8000", "cam:8000@evil:8000"),
    ],
)
def test_other_cameras_and_repaired_spellings_do_not(entry: str, name: str) -> None:
    with pytest.raises(CameraNotAllowedError):
        allowed(name, entry)


def test_credentials_may_be_left_out_and_the_fetch_uses_the_entrys() -> None:
    assert allowed("cam:8000", "u:pw@cam:8000") == "http://u:pw@cam:8000"
    assert allowed("u:pw@cam:8000", "u:pw@cam:8000") == "http://u:pw@cam:8000"


def test_the_refusal_names_the_key_and_the_variable_not_the_entries() -> None:
    with pytest.raises(CameraNotAllowedError) as caught:
        allowed("evil:80", "u:secret@cam1:8000", "10.1.2.3:8000")
    message = caught.value.message
    assert "camera_allow_list" in message and "EDGE_CAMERA_ALLOW_LIST" in message
    assert "cam1" not in message and "10.1.2.3" not in message and "secret" not in message


def test_normal_form_of_the_pieces() -> None:
    address = normalised("HTTPS://User:Pw@CAM.local/a/")
    assert address is not None
    assert (address.scheme, address.host, address.port, address.path) == (
        "https",
        "cam.local",
        443,
        "/a",
    )
    assert address.userinfo == "User:Pw"  # credentials keep their case
    assert normalised("cam:65536") is None and normalised("ftp://cam") is None


@pytest.mark.parametrize("entry", ["cam 1:8000", "cam:8000?x", "%41:80", "ftp://cam", ""])
def test_an_entry_that_is_no_camera_address_stops_the_server_at_start(entry: str) -> None:
    with pytest.raises(ConfigError, match=r"camera_allow_list\[1\]"):
        create_app({"model": shared_model(), "camera_allow_list": ["cam:8000", entry]})


def test_the_original_robots_request_with_a_trailing_slash_is_fetched(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """End to end: the allow-list says 127.0.0.1:PORT, the robot names 127.0.0.1:PORT/."""
    monkeypatch.undo()  # the camera server on loopback needs a real connect (no lookup is made)
    with camera_server([render_scene(3).jpeg]) as url:
        host = url.split("//")[1]
        app = create_app(
            {
                "model": shared_model(),
                "camera_url": "http://127.0.0.1:9",
                "camera_allow_list": [host],
            }
        )
        response = app.test_client().get(
            "/AI_Service/compute_deliveryInformation",
            query_string={"storageId": "3", "cameraHostname": f"HTTP://{host}/", "cameraId": "1"},
        )
    assert response.status_code == 200, response.get_data(as_text=True)
    assert set(response.get_json()) == {"xcoordinate", "ycoordinate", "radius-mm", "confidence"}
