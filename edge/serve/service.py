"""The edge service: one per process, holds the configuration, the loaded model, the request
log and the last markers found; runs a whole request (acquire -> decode at a reduced scale ->
pipeline -> log record) and records it."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from edge.config import EdgeConfig
from edge.errors import EdgeError
from edge.serve.acquire import DecodedImage, capture_url, decode_photo, fetch_image
from edge.serve.reqlog import RequestRecord, open_request_log
from edge.serve.request_id import new_request_id
from edge.vision.model import WEIGHTS_PATH, MarkerUNet, load_model
from edge.vision.pipeline import DeliveryResult, compute_delivery
from edge.vision.warm_markers import WarmMarkers

LOG_IMAGE_WIDTH_PX = 960  # the logged copy is at most this wide
LOG_JPEG_QUALITY = 85


@dataclass
class Outcome:
    """A request that succeeded: its result, its id, its timings and the image it used."""

    request_id: str
    result: DeliveryResult
    timings_ms: dict[str, float]
    image_bgr: np.ndarray  # as decoded, at image_scale of the camera's size
    image_scale: float


def log_image(image_bgr: np.ndarray, image_scale: float) -> tuple[np.ndarray, float]:
    """The copy of a decoded photo for the log, at most LOG_IMAGE_WIDTH_PX wide, and its scale
    (px per camera px): reduced by a whole factor, which area-averages quickly."""
    h, w = image_bgr.shape[:2]
    n = -(-w // LOG_IMAGE_WIDTH_PX)
    if n == 1:
        return image_bgr, image_scale
    small = cv2.resize(image_bgr, (w // n, h // n), interpolation=cv2.INTER_AREA)
    return small, image_scale * (w // n) / w


class EdgeService:
    """Runs delivery requests with one model and one configuration; remembers the last
    markers found (per process) so that a fixed camera's next photo takes the warm path."""

    def __init__(self, cfg: EdgeConfig, model: MarkerUNet | None = None) -> None:
        self.cfg = cfg
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        if cfg.opencv_threads >= 0:
            cv2.setNumThreads(cfg.opencv_threads)  # process-wide, like torch's setting
        self.model = (
            model
            if model is not None
            else load_model(Path(cfg.weights_path) if cfg.weights_path else WEIGHTS_PATH)
        )
        self.log = open_request_log(cfg.request_log_path, cfg.request_log_size)
        self.warm: WarmMarkers | None = None  # replaced whole by each request (no lock needed)

    def camera_bytes(self, camera_url: str | None = None) -> Callable[[], bytes]:
        """A source that fetches one JPEG from the camera (the configured one by default)."""
        url = capture_url(camera_url or self.cfg.camera_url)
        return lambda: fetch_image(url, self.cfg)

    def run(
        self,
        source: Callable[[], bytes],
        destination: int | None = None,
        exclude: Iterable[int] = (),
        request_id: str | None = None,
        endpoint: str = "/v1/delivery",
    ) -> Outcome:
        """Acquire, decode and compute, and record the request in the log, all inside
        timings_ms["total_ms"]; a failed request is recorded too, then its EdgeError is raised.
        The log's copy of the timings is taken just before it is written (its log_ms and
        total_ms leave out that write; the answer's include it)."""
        rid = request_id or new_request_id()
        timings: dict[str, float] = {}
        decoded: DecodedImage | None = None
        result = None
        error: EdgeError | None = None
        t0 = time.perf_counter()
        try:
            data = source()
            t1 = time.perf_counter()
            timings["fetch_ms"] = (t1 - t0) * 1e3
            decoded = decode_photo(data, self.cfg)
            timings["decode_ms"] = (time.perf_counter() - t1) * 1e3
            result = compute_delivery(
                decoded.bgr,
                self.model,
                self.cfg,
                destination,
                exclude,
                image_scale=decoded.scale,
                full_size=decoded.full_size,
                warm=self.warm if self.cfg.warm_markers else None,
            )
            self.warm = result.warm
            timings.update(result.timings_ms)
        except EdgeError as exc:
            error = exc
        t_log = time.perf_counter()
        record = self._record(rid, endpoint, destination, exclude, decoded, result, error)
        timings["log_ms"] = (time.perf_counter() - t_log) * 1e3
        timings["total_ms"] = (time.perf_counter() - t0) * 1e3
        record.summary["timings_ms"] = {k: round(v, 2) for k, v in timings.items()}
        self.log.add(record)
        timings["log_ms"] = (time.perf_counter() - t_log) * 1e3
        timings["total_ms"] = (time.perf_counter() - t0) * 1e3
        timings = {k: round(v, 2) for k, v in timings.items()}
        if error is not None:
            raise error
        assert decoded is not None and result is not None  # no error: both were made
        return Outcome(rid, result, timings, decoded.bgr, decoded.scale)

    def _record(
        self,
        rid: str,
        endpoint: str,
        destination: int | None,
        exclude: Iterable[int],
        decoded: DecodedImage | None,
        result: DeliveryResult | None,
        error: EdgeError | None,
    ) -> RequestRecord:
        """The log record of a request: its summary (timings filled in by run) and a small
        copy of its image."""
        summary: dict[str, Any] = {
            "request_id": rid,
            "worker_pid": os.getpid(),  # which gunicorn worker served it (the log is shared)
            "time": datetime.now(UTC).isoformat(timespec="milliseconds"),
            "endpoint": endpoint,
            "query": {"destination": destination, "exclude": sorted(set(exclude))},
            "destination": result.chosen.destination if result else None,
            "drop_point_mm": result.chosen.as_json()["drop_point_mm"] if result else None,
            "radius_mm": round(result.chosen.drop.radius_mm, 2) if result else None,
            "confidence": result.chosen.confidence if result else None,
            "error": {"code": error.code, "message": error.message} if error else None,
            "timings_ms": {},
            "visualization": f"/v1/requests/{rid}/visualization" if decoded is not None else None,
        }
        jpeg, scale = None, 1.0
        if decoded is not None:
            small, scale = log_image(decoded.bgr, decoded.scale)
            ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, LOG_JPEG_QUALITY])
            jpeg = buf.tobytes() if ok else None
        return RequestRecord(rid, summary, jpeg, scale, result)
