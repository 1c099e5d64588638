"""Hand-made hostile requests against the edge server: huge query strings, wrong methods,
non-image bodies, truncated and bomb-like images, other image formats, and a cameraHostname
aimed at loopback, link-local and private addresses. Every answer is a valid result or the JSON
error of docs/http-api.md (no 500, no traceback, no HTML), refusals of the camera host happen
before any connection, and the server still answers a good request afterwards."""

from __future__ import annotations

import contextlib
import io
import json
import re
import socket
import struct
import time
import zlib
from collections.abc import Iterator
from typing import Any

import cv2
import jsonschema
import numpy as np
import pytest
import requests
from edge_fixtures import render_scene, serve_app, shared_model
from flask import Flask
from flask.testing import FlaskClient
from harness.faulty_camera import FaultyCamera, faulty_camera
from PIL import Image

from edge import create_app
from edge.web.openapi import openapi_document

ERROR_SCHEMA = {
    "$ref": "#/components/schemas/Error",
    "components": openapi_document()["components"],
}
MAX_PIXELS = 4_000_000  # the app below: a 2000 x 2000 image is the largest it decodes


@pytest.fixture(scope="module")
def scene_jpeg() -> bytes:
    return render_scene(3).jpeg


@pytest.fixture(scope="module")
def camera(scene_jpeg: bytes) -> Iterator[FaultyCamera]:
    with faulty_camera(scene_jpeg) as cam:
        yield cam


def camera_host(camera: FaultyCamera) -> str:
    return camera.url.split("//")[1]


@pytest.fixture(scope="module")
def app(camera: FaultyCamera) -> Flask:
    return create_app(
        {
            "model": shared_model(),
            "camera_url": camera.url,
            "camera_allow_list": [camera_host(camera)],
            "camera_connect_timeout_s": 0.5,
            "camera_read_timeout_s": 1.0,
            "camera_total_timeout_s": 2.0,
            "max_image_pixels": MAX_PIXELS,
        }
    )


@pytest.fixture(scope="module")
def client(app: Flask) -> FlaskClient:
    return app.test_client()


@pytest.fixture(scope="module")
def edge(app: Flask) -> Iterator[str]:
    with serve_app(app) as url:
        yield url


def assert_clean(status: int, content_type: str, body: bytes, request_id: str | None) -> None:
    """A result or the API's JSON error; never a 500, a traceback or an HTML page."""
    text = body.decode("utf-8", "replace")
    assert status != 500 and "Traceback" not in text and "<html" not in text.lower(), text[:300]
    if status >= 400:
        assert content_type == "application/json", (status, content_type, text[:200])
        parsed = json.loads(body)
        jsonschema.validate(parsed, ERROR_SCHEMA)
        if request_id is not None:
            assert parsed["error"]["request_id"] == request_id


def check(response: Any, status: int, code: str) -> str:
    """The test-client response is the JSON error (status, code); returns its message."""
    assert_clean(
        response.status_code,
        response.mimetype,
        response.get_data(),
        response.headers.get("X-Request-ID"),
    )
    assert response.status_code == status, response.get_data(as_text=True)
    body = response.get_json()
    assert body["error"]["code"] == code, body
    return str(body["error"]["message"])


def check_http(response: requests.Response, status: int, code: str) -> str:
    """The same for an answer over real HTTP."""
    mimetype = response.headers.get("Content-Type", "").split(";")[0]
    assert_clean(response.status_code, mimetype, response.content, None)
    assert response.status_code == status, response.text
    assert response.json()["error"]["code"] == code, response.text
    return str(response.json()["error"]["message"])


# ---------------------------------------------------------------- images


def encoded(ext: str, w: int = 64, h: int = 48) -> bytes:
    ok, buf = cv2.imencode(ext, np.full((h, w, 3), 128, np.uint8))
    assert ok
    return buf.tobytes()


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_bomb(w: int, h: int) -> bytes:
    """A complete, valid 1-bit PNG of w x h black pixels: small file, enormous image."""
    squeeze = zlib.compressobj(9)
    row = b"\x00" * (1 + (w + 7) // 8)
    idat = b"".join(squeeze.compress(row) for _ in range(h)) + squeeze.flush()
    ihdr = struct.pack(">IIBBBBB", w, h, 1, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + png_chunk(b"IHDR", ihdr)
        + png_chunk(b"IDAT", idat)
        + png_chunk(b"IEND", b"")
    )


def jpeg_claiming(w: int, h: int) -> bytes:
    """A small JPEG whose start-of-frame says w x h."""
    data = bytearray(encoded(".jpg"))
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", h, w)
    return bytes(data)


def gif_bytes() -> bytes:
    out = io.BytesIO()
    Image.new("RGB", (64, 48), (128, 128, 128)).save(out, "GIF")
    return out.getvalue()


def with_dims(data: bytes, offset: int, fmt: str, w: int, h: int) -> bytes:
    """The bytes with a width/height pair overwritten at offset (struct format fmt)."""
    patched = bytearray(data)
    struct.pack_into(fmt, patched, offset, w, h)
    return bytes(patched)


def webp_vp8x(w: int, h: int) -> bytes:
    """An extended-WebP header announcing a w x h canvas."""
    body = b"VP8X" + struct.pack("<I", 10) + b"\x00" * 4 + (w - 1).to_bytes(3, "little")
    body += (h - 1).to_bytes(3, "little")
    return b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WEBP" + body


# ---------------------------------------------------------------- query strings and methods


@pytest.mark.parametrize("size", [2049, 3 << 10, 60 << 10])
def test_huge_query_string_is_a_json_414_over_http(edge: str, size: int) -> None:
    query = "exclude=" + "1," * (size // 2)
    response = requests.get(f"{edge}/v1/delivery?{query[:size]}", timeout=10)
    message = check_http(response, 414, "query_too_long")
    assert f"{size} bytes" in message and "2048" in message


def test_query_string_at_the_bound_is_served(client: FlaskClient) -> None:
    query = "destination=2&exclude=" + "3," * 1000
    query = query[:2048].rstrip(",")
    assert len(query) <= 2048
    assert client.get(f"/v1/delivery?{query}").status_code == 200


def test_request_line_past_the_http_server_limit_is_json_too(edge: str) -> None:
    """Over 64 KiB http.server refuses the line itself, before the app: still a JSON error."""
    response = requests.get(f"{edge}/v1/delivery?x={'a' * (70 << 10)}", timeout=10)
    check_http(response, 414, "request_line_too_long")  # gunicorn's code for the same refusal


def test_garbage_request_line_is_a_json_400(edge: str) -> None:
    host, port = edge.split("//")[1].split(":")
    with socket.create_connection((host, int(port)), timeout=5) as sock:
        sock.sendall(b"GET /v1/delivery junk HTTP/1.1\r\n\r\n")
        answer = sock.makefile("rb").read()
    head, _, body = answer.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.0 400") or head.startswith(b"HTTP/1.1 400"), head
    assert b"Content-Type: application/json" in head
    assert_clean(400, "application/json", body, None)


def _routes() -> list[tuple[str, set[str]]]:
    paths = openapi_document()["paths"]
    return [
        (p.replace("{request_id}", "abc"), {m.upper() for m in item}) for p, item in paths.items()
    ]


@pytest.mark.parametrize(("path", "allowed"), _routes())
def test_wrong_methods_on_every_route_are_json_405(
    client: FlaskClient, path: str, allowed: set[str]
) -> None:
    for method in sorted({"GET", "POST", "PUT", "DELETE", "PATCH", "TRACE", "FOO"} - allowed):
        response = client.open(path, method=method)
        check(response, 405, "method_not_allowed")
        assert allowed <= set(response.headers["Allow"].split(", ")), response.headers


def test_wrong_methods_on_every_rule_of_the_app_are_json_405(
    app: Flask, client: FlaskClient
) -> None:
    """Every route the app serves, not only those in the document (/, /ui/, /ui/login and
    the static files too)."""
    rules = list(app.url_map.iter_rules())
    assert {r.rule for r in rules} >= {"/", "/ui/", "/ui/login", "/ui/static/<path:filename>"}
    for rule in rules:
        path = re.sub(r"<[^>]+>", "x", rule.rule)
        allowed = set(rule.methods or ())
        for method in sorted({"GET", "POST", "PUT", "DELETE", "PATCH", "TRACE", "FOO"} - allowed):
            response = client.open(path, method=method)
            check(response, 405, "method_not_allowed")
            assert allowed - {"OPTIONS"} <= set(response.headers["Allow"].split(", ")), rule


# ---------------------------------------------------------------- bodies


@pytest.mark.parametrize(
    ("body", "named"),
    [
        (b"hello, I am text", "unknown data"),
        (b'{"image": "base64..."}', "JSON"),
        (b"<!doctype html><html><body>hi</body></html>", "text/HTML"),
        (b"\x00" * 5000, "unknown data"),
        (np.random.default_rng(0).bytes(3000), "unknown data"),
    ],
)
def test_non_image_body_is_422_naming_what_it_got(
    client: FlaskClient, body: bytes, named: str
) -> None:
    response = client.post("/v1/delivery", data=body, content_type="image/jpeg")
    assert named in check(response, 422, "image_undecodable")


@pytest.mark.parametrize(
    "content_type", ["text/plain", "application/json", "application/x-www-form-urlencoded"]
)
def test_upload_of_a_type_that_is_not_an_image_is_415(
    client: FlaskClient, content_type: str
) -> None:
    response = client.post("/v1/delivery", data=b"x" * 100, content_type=content_type)
    message = check(response, 415, "unsupported_media_type")
    assert content_type in message and "curl -F image=@photo.jpg" in message


def test_multipart_form_without_a_boundary_or_a_file_is_400(client: FlaskClient) -> None:
    response = client.post("/v1/delivery", data=b"x" * 100, content_type="multipart/form-data")
    assert "exactly one file field" in check(response, 400, "bad_parameter")


@pytest.mark.parametrize("ext", [".jpg", ".png"])
@pytest.mark.parametrize("fraction", [0.05, 0.5, 0.99])
def test_truncated_image_is_422(
    client: FlaskClient, scene_jpeg: bytes, ext: str, fraction: float
) -> None:
    image = cv2.imdecode(np.frombuffer(scene_jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    full = scene_jpeg if ext == ".jpg" else cv2.imencode(ext, image[:300, :400])[1].tobytes()
    cut = full[: int(len(full) * fraction)]
    mime = "image/jpeg" if ext == ".jpg" else "image/png"
    check(client.post("/v1/delivery", data=cut, content_type=mime), 422, "image_undecodable")


def test_png_decompression_bomb_is_413_from_its_header(client: FlaskClient) -> None:
    bomb = png_bomb(30_000, 30_000)  # 900 Mpx (2.7 GB as BGR) in about 110 kB
    assert len(bomb) < 200_000
    started = time.monotonic()
    response = client.post("/v1/delivery", data=bomb, content_type="image/png")
    assert "30000x30000" in check(response, 413, "image_too_large")
    assert time.monotonic() - started < 0.5  # refused from the header, never inflated


@pytest.mark.parametrize("mime", ["image/jpeg", "image/png"])
def test_jpeg_claiming_60000_square_is_413_from_its_header(client: FlaskClient, mime: str) -> None:
    response = client.post("/v1/delivery", data=jpeg_claiming(60_000, 60_000), content_type=mime)
    assert "60000x60000" in check(response, 413, "image_too_large")


def progressive_jpeg(image: np.ndarray, extra_scans: int = 0) -> bytes:
    """A progressive JPEG of the image; extra_scans copies of its smallest scan added before
    the end (each makes the decoder pass over every block again)."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    assert ok
    data = buf.tobytes()
    starts = [i for i in range(len(data) - 1) if data[i : i + 2] == b"\xff\xda"]
    ends = [*starts[1:], len(data) - 2]
    scan = min((data[s:e] for s, e in zip(starts, ends, strict=True)), key=len)
    return data[:-2] + scan * extra_scans + data[-2:]


def test_jpeg_scan_bomb_is_413_undecoded(client: FlaskClient, scene_jpeg: bytes) -> None:
    """A small progressive JPEG with thousands of scans: each scan is a pass of the decoder
    over the whole image (10000 scans of a 2000 x 2000 image took 24 s of CPU in a 164 kB file;
    under gunicorn its worker is killed at the timeout). Before: decoded (here a 422 for the
    gray image's missing markers, after seconds of work)."""
    bomb = progressive_jpeg(np.full((480, 640, 3), 128, np.uint8), extra_scans=500)
    assert len(bomb) < 60_000
    response = client.post("/v1/delivery", data=bomb, content_type="image/jpeg")
    message = check(response, 413, "image_too_large")
    assert "scans" in message and "not decoded" in message
    # an ordinary progressive JPEG (about 10 scans) is still read
    image = cv2.imdecode(np.frombuffer(scene_jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    response = client.post("/v1/delivery", data=progressive_jpeg(image), content_type="image/jpeg")
    assert response.status_code == 200, response.get_data(as_text=True)
    assert response.get_json()["destination"] == 2


@pytest.mark.parametrize(
    ("data", "said"),
    [
        (b"\x89PNX\r\n\x1a\n" + encoded(".png")[8:], "unknown data"),  # wrong signature
        (encoded(".png")[:12] + b"IHDX" + encoded(".png")[16:], "no readable size"),
        (encoded(".png")[:29] + b"\x00\x00\x00\x00" + encoded(".png")[33:], "not decodable"),
        (encoded(".png")[:16] + b"\x00" * 8 + encoded(".png")[24:], "no readable size"),
    ],
    ids=["signature", "ihdr-type", "ihdr-crc", "zero-size"],
)
def test_png_with_a_wrong_header_is_422(client: FlaskClient, data: bytes, said: str) -> None:
    response = client.post("/v1/delivery", data=data, content_type="image/png")
    assert said in check(response, 422, "image_undecodable")


@pytest.mark.parametrize(
    ("data", "named"),
    [
        (encoded(".bmp"), "BMP"),
        (with_dims(encoded(".bmp"), 18, "<ii", 60_000, 60_000), "BMP"),
        (encoded(".tiff"), "TIFF"),
        (encoded(".webp"), "WebP"),
        (webp_vp8x(60_000, 60_000), "WebP"),
        (gif_bytes(), "GIF"),
        (with_dims(gif_bytes(), 6, "<HH", 60_000, 60_000), "GIF"),
        (encoded(".jp2"), "JPEG 2000"),
        (encoded(".ppm"), "PNM"),
    ],
    ids=["bmp", "bmp-huge", "tiff", "webp", "webp-huge", "gif", "gif-huge", "jp2", "ppm"],
)
def test_other_formats_are_not_decoded(client: FlaskClient, data: bytes, named: str) -> None:
    """Before, an unknown format had size (0, 0), passed the pixel bound and was decoded."""
    response = client.post("/v1/delivery", data=data, content_type="image/jpeg")
    message = check(response, 422, "image_undecodable")
    assert named in message and "not a JPEG or PNG" in message


@pytest.mark.parametrize("ext", [".jpg", ".png"])
@pytest.mark.parametrize(("w", "h"), [(5000, 1), (40000, 2), (4000, 200), (1, 5000)])
def test_a_sliver_of_an_image_is_422_not_a_500(
    client: FlaskClient, ext: str, w: int, h: int
) -> None:
    """Sides over 16:1 cannot show the cell. Before: a 5000 x 1 image passed every bound and
    its copy for the request log (960 px wide) had 0 rows: an OpenCV assertion, a 500."""
    mime = "image/png" if ext == ".png" else "image/jpeg"
    for path in ("/v1/delivery", "/v1/delivery/visualization"):
        response = client.post(path, data=encoded(ext, w, h), content_type=mime)
        assert f"{w}x{h}" in check(response, 422, "image_undecodable")
    # a small image of a camera's shape is read (and has no markers)
    response = client.post("/v1/delivery", data=encoded(ext, 64, 48), content_type=mime)
    check(response, 422, "markers_not_found")


def test_bmp_over_the_pixel_bound_is_refused_undecoded(client: FlaskClient) -> None:
    """A real 2500 x 2000 BMP (5 Mpx > 4 Mpx): its size cannot be bounded from a JPEG/PNG
    header, so it is refused, not decoded."""
    ok, bmp = cv2.imencode(".bmp", np.full((2000, 2500, 3), 90, np.uint8))
    assert ok
    response = client.post("/v1/delivery", data=bmp.tobytes(), content_type="image/png")
    assert "BMP" in check(response, 422, "image_undecodable")


def test_lying_content_length_over_the_limit_is_413_before_the_body(edge: str) -> None:
    host, port = edge.split("//")[1].split(":")
    with socket.create_connection((host, int(port)), timeout=5) as sock:
        sock.sendall(
            b"POST /v1/delivery HTTP/1.1\r\nHost: x\r\nContent-Type: image/jpeg\r\n"
            b"Content-Length: 999999999\r\n\r\n\xff\xd8"
        )
        head = sock.recv(65536)
    assert head.startswith(b"HTTP/1.1 413"), head[:200]
    assert b"application/json" in head


def test_chunked_upload_past_the_limit_is_413(edge: str, scene_jpeg: bytes) -> None:
    """No Content-Length to refuse from: the body is cut at max_image_bytes as it streams."""

    def body() -> Iterator[bytes]:
        yield scene_jpeg
        for _ in range(500):  # 32 MB more, past the default 25 MB bound
            yield b"\x00" * (64 << 10)

    response = requests.post(
        f"{edge}/v1/delivery", data=body(), headers={"Content-Type": "image/jpeg"}, timeout=30
    )
    check_http(response, 413, "image_too_large")


class BrokenChunks(io.RawIOBase):
    """A request body as gunicorn reads it when the client's chunked encoding is malformed:
    the read raises gunicorn's parse error (seen live: "zz" as a chunk size)."""

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        from gunicorn.http.errors import InvalidChunkSize

        raise InvalidChunkSize(b"zz")


@pytest.mark.parametrize(
    ("path", "content_type"),
    [("/v1/delivery", "image/jpeg"), ("/v1/delivery/visualization", "image/png")],
)
def test_malformed_chunked_body_under_gunicorn_is_a_json_400(
    client: FlaskClient, path: str, content_type: str
) -> None:
    """Before: gunicorn's InvalidChunkSize escaped the body read and was a 500 internal_error."""
    response = client.post(
        path,
        content_type=content_type,
        headers={"Transfer-Encoding": "chunked"},
        environ_overrides={"wsgi.input": BrokenChunks(), "wsgi.input_terminated": True},
    )
    assert "InvalidChunkSize" in check(response, 400, "bad_request")


def test_visualization_whose_log_record_is_already_gone_is_drawn_not_a_500(
    app: Flask, client: FlaskClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """More requests than the request log holds finish between this one's run and its
    drawing (threaded server): its record is gone. Before: a bare EdgeError, a 500."""
    log = app.extensions["edge"].log
    monkeypatch.setattr(log, "get", lambda _rid: None)
    response = client.get("/v1/delivery/visualization")
    assert response.status_code == 200, response.get_data(as_text=True)
    assert response.mimetype == "image/png"
    drawing = cv2.imdecode(np.frombuffer(response.get_data(), np.uint8), cv2.IMREAD_COLOR)
    assert drawing is not None and drawing.shape[1] >= 960


def test_an_unexpected_error_is_a_json_500_that_keeps_its_text_in_the_log(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The last resort: the API's JSON error, no traceback, and the exception's own text
    (here a path and an address) only in the server log. Before: echoed to the client."""
    app = create_app({"model": shared_model(), "camera_url": "http://127.0.0.1:9"})

    @app.get("/boom")
    def boom() -> str:
        raise RuntimeError("cannot open /srv/edge/secret.yaml for cam:pw@10.1.1.1")

    response = app.test_client().get("/boom")
    assert response.status_code == 500 and response.mimetype == "application/json"
    body = response.get_data(as_text=True)
    jsonschema.validate(response.get_json(), ERROR_SCHEMA)
    message = response.get_json()["error"]["message"]
    assert "RuntimeError" in message and "secret" not in body and "Traceback" not in body
    assert "secret.yaml" in caplog.text and response.headers["X-Request-ID"] in caplog.text


# ---------------------------------------------------------------- the legacy cameraHostname


def _loopback_variants(port: int, port6: int, allowed: str) -> list[str]:
    return [
        f"127.0.0.1:{port}",
        f"localhost:{port}",
        f"127.1:{port}",
        f"127.000.000.001:{port}",
        f"2130706433:{port}",  # 127.0.0.1 in decimal
        f"0x7f000001:{port}",  # ... in hex
        f"0177.0.0.1:{port}",  # ... in octal
        f"0.0.0.0:{port}",
        f"[::1]:{port6}",
        f"[::ffff:127.0.0.1]:{port}",
        f"http://127.0.0.1:{port}",
        f"{allowed}@127.0.0.1:{port}",  # userinfo: the allowed name, then the real host
        f"http://{allowed}@127.0.0.1:{port}",
        f"user:pw@127.0.0.1:{port}",
        f"127.0.0.1:{port}#{allowed}",
        f"127.0.0.1:{port}/?{allowed}",
        f"127.0.0.1:{port}\r\nX-Injected: 1",
    ]


def _allowed_lookalikes(allowed: str) -> list[str]:
    """Not exactly the allowed entry, though they would reach the same camera."""
    host, port = allowed.split(":")
    return [
        f"{allowed} ",
        f" {allowed}",
        f"http://{allowed}/capture?x=1",
        f"{host}.:{port}",  # trailing-dot spelling
        f"localhost:{port}",
        f"127.1:{port}",
        f"{allowed}@{allowed}",
        f"{host}:0{port}",
    ]


UNROUTABLE = [
    "169.254.169.254",
    "169.254.169.254:80",
    "http://169.254.169.254/latest/meta-data/",
    "[fe80::1]:80",
    "metadata.google.internal",
    "10.0.0.1:8000",
    "10.255.255.1",
    "192.168.1.1:80",
    "172.16.0.1",
    "[fd00::1]:8000",
    "",
    "%00",
]


def legacy(client: FlaskClient, hostname: str) -> Any:
    return client.get(
        "/AI_Service/compute_deliveryInformation",
        query_string={"storageId": "3", "cameraHostname": hostname},  # destination 2
    )


def test_legacy_hostname_not_allowed_is_never_fetched(
    client: FlaskClient, camera: FaultyCamera, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Loopback in every spelling, userinfo tricks, private and link-local addresses and
    near-misses of the allowed entry: 400 camera_not_allowed, and no connection is even tried
    (trap sockets record none; the allowed camera itself gets no request)."""
    allowed = camera_host(camera)
    connects: list[Any] = []
    real_connect = socket.socket.connect

    def spy(sock: socket.socket, address: Any) -> None:  # every TCP connect of this process
        connects.append(address)
        real_connect(sock, address)

    monkeypatch.setattr(socket.socket, "connect", spy)
    hits_before = sum(camera.hits.values())
    with socket.socket() as trap, socket.socket(socket.AF_INET6) as trap6:
        for t, host in ((trap, "127.0.0.1"), (trap6, "::1")):
            t.bind((host, 0))
            t.listen(16)
            t.settimeout(0.2)
        port, port6 = trap.getsockname()[1], trap6.getsockname()[1]
        names = _loopback_variants(port, port6, allowed) + _allowed_lookalikes(allowed)
        for name in names + UNROUTABLE:
            response = legacy(client, name)
            if name == "":
                assert response.status_code == 200  # no cameraHostname: the configured camera
                continue
            message = check(response, 400, "camera_not_allowed")
            assert "camera_allow_list" in message  # the key, not the entries:
            assert allowed not in message.replace(name, "")
        accepted = []
        for t in (trap, trap6):
            with contextlib.suppress(TimeoutError):
                accepted.append(t.accept())
    assert accepted == []
    # the one connection: to the configured camera, for the request without a cameraHostname
    assert connects == [(allowed.split(":")[0], int(allowed.split(":")[1]))]
    assert sum(camera.hits.values()) == hits_before + 1


def test_legacy_hostname_spellings_beyond_the_first_list_are_refused_unconnected(
    client: FlaskClient, camera: FaultyCamera, monkeypatch: pytest.MonkeyPatch
) -> None:
    """More spellings: the allowed entry percent-encoded or with a tab, an IPv6 zone id,
    IPv4-compatible and NAT64 forms of loopback, names that resolve to loopback, other schemes
    and a port past 65535. The allow-list compares normal forms without resolving anything:
    400, and not even a lookup."""
    allowed = camera_host(camera)
    host, port = allowed.split(":")
    lookups: list[Any] = []
    connects: list[Any] = []

    def no_lookup(*args: Any, **_: Any) -> list[Any]:
        lookups.append(args)
        return []

    monkeypatch.setattr(socket, "getaddrinfo", no_lookup)
    monkeypatch.setattr(socket.socket, "connect", lambda _s, address: connects.append(address))
    names = [
        f"LOCALHOST:{port}",
        allowed.replace(":", "%3A"),
        allowed.replace(".", "%2E"),
        f"[fe80::1%25eth0]:{port}",
        f"[::127.0.0.1]:{port}",
        f"[64:ff9b::7f00:1]:{port}",
        f"127.0.0.1.nip.io:{port}",
        f"localtest.me:{port}",
        f"{host}:{int(port) + 65536}",
        f"file:///etc/passwd#{allowed}",
        f"gopher://{allowed}/",
        f"https://{allowed}",
        f"//{allowed}",
        f"{allowed}\t",
    ]
    for name in names:
        check(legacy(client, name), 400, "camera_not_allowed")
    assert lookups == [] and connects == []


def test_legacy_allowed_hostname_is_fetched(client: FlaskClient, camera: FaultyCamera) -> None:
    before = camera.hits["good"]
    response = legacy(client, camera_host(camera))
    assert response.status_code == 200, response.get_data(as_text=True)
    assert set(response.get_json()) == {"xcoordinate", "ycoordinate", "radius-mm", "confidence"}
    assert camera.hits["good"] == before + 1


def test_legacy_refusal_names_the_key_not_the_entries(camera: FaultyCamera) -> None:
    """The refusal names the allow-list's key and variable, and none of its entries (before:
    the whole list went to any client that asked for another host)."""
    app = create_app(
        {
            "model": shared_model(),
            "camera_url": camera.url,
            "camera_allow_list": [camera_host(camera), "cam:pw-9f2e@10.9.9.9:8000"],
        }
    )
    message = check(legacy(app.test_client(), "evil:80"), 400, "camera_not_allowed")
    assert "pw-9f2e" not in message and "10.9.9.9" not in message, message
    assert camera_host(camera) not in message
    assert "camera_allow_list" in message and "EDGE_CAMERA_ALLOW_LIST" in message


# ---------------------------------------------------------------- and afterwards


def test_after_all_that_the_server_answers_a_good_request(edge: str, scene_jpeg: bytes) -> None:
    """Last in the file: the same server that took every request above is fine."""
    for response in (
        requests.get(f"{edge}/v1/delivery", timeout=10),
        requests.post(
            f"{edge}/v1/delivery",
            data=scene_jpeg,
            headers={"Content-Type": "image/jpeg"},
            timeout=10,
        ),
    ):
        assert response.status_code == 200, response.text
        assert response.json()["destination"] == 2
    assert requests.get(f"{edge}/healthz", timeout=5).json()["status"] == "ok"
