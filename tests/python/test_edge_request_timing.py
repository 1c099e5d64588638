"""The request's timings: every stage is in timings_ms, total_ms covers them all and the request
log's record (its small JPEG included) is written inside total_ms, before the answer returns."""

from __future__ import annotations

import time

import pytest
from edge_fixtures import SyntheticScene, render_scene, shared_model

from edge.config import EdgeConfig
from edge.errors import EdgeError
from edge.serve.reqlog import RequestRecord
from edge.serve.service import LOG_IMAGE_WIDTH_PX, EdgeService, log_image

TOP_LEVEL = ("fetch_ms", "decode_ms", "markers_ms", "orientation_ms", "destinations_ms", "log_ms")
PER_DESTINATION = ("topview_ms", "segment_ms", "drop_point_ms")


@pytest.fixture(scope="module")
def scene() -> SyntheticScene:
    return render_scene(7)


class TimedLog:
    """A request log that notes when each record is added."""

    def __init__(self, log: object) -> None:
        self.inner = log
        self.added_at: list[float] = []

    def add(self, record: RequestRecord) -> None:
        self.inner.add(record)  # type: ignore[attr-defined]
        self.added_at.append(time.perf_counter())

    def get(self, request_id: str) -> RequestRecord | None:
        return self.inner.get(request_id)  # type: ignore[attr-defined]


@pytest.mark.parametrize("warm", [False, True])
def test_total_covers_every_stage_and_the_log_write(scene: SyntheticScene, warm: bool) -> None:
    cfg = EdgeConfig(decode_min_side_px=800, destination_threads=1)  # decoded at half size
    service = EdgeService(cfg, shared_model())
    if warm:
        service.run(lambda: scene.jpeg)
    log = TimedLog(service.log)
    service.log = log  # type: ignore[assignment]
    started: list[float] = []

    def source() -> bytes:
        started.append(time.perf_counter())
        return scene.jpeg

    out = service.run(source)
    returned = time.perf_counter()
    t = out.timings_ms
    assert set(TOP_LEVEL + PER_DESTINATION + ("total_ms",)) <= set(t)
    assert ("warm_ms" in t) == warm and ("unet_ms" in t) == (not warm)
    assert sum(t[k] for k in TOP_LEVEL) <= t["total_ms"] + 0.05  # rounding of each stage
    assert sum(t[k] for k in PER_DESTINATION) <= t["destinations_ms"] + 0.05
    assert t["markers_ms"] + 0.05 >= t.get("warm_ms", 0) + t.get("unet_ms", 0)
    # the log was written inside the measured span, and nothing ran after it but returning
    (added,) = log.added_at
    assert added - started[0] <= t["total_ms"] / 1e3 + 1e-4
    assert returned - started[0] >= t["total_ms"] / 1e3
    record = service.log.get(out.request_id)
    assert record is not None and record.image_jpeg is not None
    logged = record.summary["timings_ms"]
    assert set(logged) == set(t) and logged["total_ms"] <= t["total_ms"]
    assert record.scale == pytest.approx(0.5)  # the half-size decode, logged as it is


def test_a_failed_request_is_timed_and_logged_too() -> None:
    service = EdgeService(EdgeConfig(), shared_model())
    with pytest.raises(EdgeError) as err:
        service.run(lambda: b"not an image", request_id="bad-1")
    record = service.log.get("bad-1")
    assert record is not None and record.summary["error"]["code"] == err.value.code
    assert {"fetch_ms", "log_ms", "total_ms"} <= set(record.summary["timings_ms"])


def test_log_image_is_a_whole_factor_smaller(scene: SyntheticScene) -> None:
    small, scale = log_image(scene.image_bgr, 1.0)  # 1640 px wide
    assert small.shape[1] == 820 and scale == 0.5
    small, scale = log_image(scene.image_bgr[:, :900], 0.5)  # narrow enough already
    assert small.shape[1] == 900 and scale == 0.5
    wide = scene.image_bgr[:, :1640].repeat(2, axis=1)  # 3280 px
    small, scale = log_image(wide, 1.0)
    assert small.shape[1] == 820 <= LOG_IMAGE_WIDTH_PX and scale == 0.25
