"""The edge server's page in headless Chromium: the real server on loopback with a camera that
serves rendered scenes; requests made over HTTP and from the page itself (Request now, upload)
appear as rows with the right destinations and drop points, and a row shows its drawing."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import requests
from edge_fixtures import camera_server, default_area, render_scene, shared_model
from PIL import Image
from playwright.sync_api import Browser, Page, sync_playwright
from werkzeug.serving import make_server

from edge import create_app

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
ARTIFACT = ROOT / "tests" / "artifacts" / "edge-ui.png"
# The README's docs/images/edge_ui.png is a copy of this (tests never write tracked files).
DOCS_IMAGE = ROOT / "tests" / "artifacts" / "edge-ui-small.png"
DOCS_IMAGE_MAX_BYTES = 250_000
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WAIT_MS = 20_000
PageAndErrors = tuple[Page, list[str]]  # the page and what its console reported as errors


@dataclass
class EdgeStack:
    """The edge server's address and the bodies of the requests the test made over HTTP."""

    url: str
    bodies: list[dict[str, Any]]


@pytest.fixture(scope="module")
def stack() -> Iterator[EdgeStack]:
    frames = [
        render_scene(11, areas={2: default_area(2)}).jpeg,
        render_scene(12, areas={3: default_area(3)}).jpeg,
        render_scene(13, areas={}).jpeg,  # no drop area: a 422 row with a drawing
    ]
    with camera_server(frames) as camera:
        app = create_app({"model": shared_model(), "camera_url": camera})
        server = make_server("127.0.0.1", 0, app, threaded=True)
        thread = threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True)
        thread.start()
        url = f"http://127.0.0.1:{server.server_port}"
        try:
            bodies = [requests.get(url + "/v1/delivery", timeout=30).json() for _ in frames]
            yield EdgeStack(url, bodies)
        finally:
            server.shutdown()
            thread.join(5)


@pytest.fixture(scope="module")
def page(stack: EdgeStack) -> Iterator[PageAndErrors]:
    with sync_playwright() as playwright:
        browser: Browser = playwright.chromium.launch(
            executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS
        )
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(stack.url + "/")
        yield page, errors
        browser.close()


def _rows(page: Page) -> list[list[str]]:
    """The request table's cells, row by row."""
    cells: list[list[str]] = page.eval_on_selector_all(
        "#requests tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))"
    )
    return cells


def _save_small_png(source: Path, target: Path) -> None:
    """A 256-colour copy of a screenshot (small enough for the README)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with Image.open(source) as shot:
        small = shot.convert("RGB").quantize(256, dither=Image.Dither.FLOYDSTEINBERG)
        small.save(target, optimize=True)


def _wait_rows(page: Page, count: int) -> None:
    """Until the table holds `count` rows."""
    script = f"document.querySelectorAll('#requests tbody tr').length === {count}"
    page.wait_for_function(script, timeout=WAIT_MS)


def _wait_drawing(page: Page) -> None:
    """Until the selected request's drawing is shown and decoded."""
    page.wait_for_function(
        "(() => { const i = document.getElementById('view');"
        " return !i.hidden && i.complete && i.naturalWidth > 0; })()",
        timeout=WAIT_MS,
    )


def _drop_text(body: dict[str, Any]) -> str:
    d = body["drop_point_mm"]
    return f"{d['x']:.1f}, {d['y']:.1f}"


def test_the_page_lists_the_requests_newest_first(stack: EdgeStack, page: PageAndErrors) -> None:
    p, errors = page
    assert p.url == stack.url + "/ui/"
    _wait_rows(p, 3)
    rows = _rows(p)
    ids = [b.get("request_id") or b["error"]["request_id"] for b in stack.bodies]
    assert [r[1] for r in rows] == ids[::-1]
    assert rows[0][2] == "–" and rows[0][6] == "no_drop_area"
    assert p.get_attribute("tr.selected", "data-id") == ids[-1]  # the newest is shown
    for row, body, k in zip(rows[1:], stack.bodies[1::-1], (3, 2), strict=True):
        assert body["destination"] == k
        assert row[2] == f"D{k}" and row[3] == _drop_text(body) and row[6] == "ok"
        assert row[4] == f"{body['radius_mm']:.1f}" and row[5] == f"{body['confidence']:.2f}"
        assert int(row[7]) == round(body["timings_ms"]["total_ms"])
    assert p.inner_text("#health") == "HEALTHY"
    assert "unet_markers.pt" in p.inner_text("#config")
    assert errors == []


def test_clicking_a_row_shows_its_drawing(stack: EdgeStack, page: PageAndErrors) -> None:
    p, errors = page
    chosen = stack.bodies[0]
    p.click(f"#requests tbody tr[data-id='{chosen['request_id']}']")
    _wait_drawing(p)
    src = p.get_attribute("#view", "src")
    assert src == f"/v1/requests/{chosen['request_id']}/visualization"
    png = requests.get(stack.url + src, timeout=10)
    drawing = cv2.imdecode(np.frombuffer(png.content, np.uint8), cv2.IMREAD_COLOR)
    assert drawing is not None, png.headers
    assert p.evaluate("document.getElementById('view').naturalWidth") == drawing.shape[1] > 960
    assert p.get_attribute("tr.selected", "data-id") == chosen["request_id"]
    assert f"x {chosen['drop_point_mm']['x']:.2f} mm" in p.inner_text("#details")
    logged = requests.get(stack.url + "/v1/requests", timeout=10).json()["requests"]
    pid = next(r["worker_pid"] for r in logged if r["request_id"] == chosen["request_id"])
    assert f"process {pid}" in p.inner_text("#details")  # which server process served it
    assert errors == []


def test_upload_and_request_now_add_rows(
    stack: EdgeStack, page: PageAndErrors, tmp_path: Path
) -> None:
    p, errors = page
    photo = tmp_path / "mine.jpg"
    cv2.imwrite(str(photo), render_scene(14, areas={4: default_area(4)}).image_bgr)
    p.set_input_files("#photo", str(photo))
    p.click("#btn-upload")
    _wait_rows(p, 4)
    assert p.inner_text("#try-result").startswith("D4 · drop (")
    newest = _rows(p)[0]
    assert newest[2] == "D4" and newest[6] == "ok"
    assert p.get_attribute("tr.selected", "data-id") == newest[1]  # the new request is shown
    p.click("#btn-request")  # the camera's next frame: the first scene again (destination 2)
    _wait_rows(p, 5)
    newest = _rows(p)[0]
    assert newest[2] == "D2" and newest[3] == _drop_text(stack.bodies[0])
    _wait_drawing(p)
    ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
    p.screenshot(path=str(ARTIFACT))
    _save_small_png(ARTIFACT, DOCS_IMAGE)
    assert 0 < DOCS_IMAGE.stat().st_size < DOCS_IMAGE_MAX_BYTES
    assert errors == []


def test_a_refused_request_says_why(page: PageAndErrors) -> None:
    p, errors = page
    p.fill("#try input[name=exclude]", "1,x")
    p.click("#btn-request")
    p.wait_for_function(
        "document.getElementById('try-result').className === 'result err'", timeout=WAIT_MS
    )
    assert p.inner_text("#try-result") == (
        "bad_parameter: exclude='1,x' is not a comma-separated list of integers"
    )
    _wait_rows(p, 6)  # refused before it ran, and listed: an operator sees the refusal
    newest = _rows(p)[0]
    assert newest[2] == "–" and newest[6] == "bad_parameter"
    p.click(f"#requests tbody tr[data-id='{newest[1]}']")
    p.wait_for_function(
        "document.getElementById('details').innerText.includes('→ 400')", timeout=WAIT_MS
    )
    details = p.inner_text("#details")
    assert "GET /v1/delivery?exclude=1%2Cx → 400" in details
    assert "exclude='1,x' is not a comma-separated list of integers" in details
    assert p.is_hidden("#view")  # no image: no drawing
    assert [e for e in errors if "status of 400" not in e] == []  # Chromium logs the 400 itself
