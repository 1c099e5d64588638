"""The edge service: one per process, holds the configuration, the loaded model and the request
log; runs a whole request (acquire -> decode -> pipeline) and records it."""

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
from edge.serve.acquire import capture_url, decode_image, fetch_image
from edge.serve.reqlog import RequestRecord, open_request_log
from edge.serve.request_id import new_request_id
from edge.vision.model import WEIGHTS_PATH, MarkerUNet, load_model
from edge.vision.pipeline import DeliveryResult, compute_delivery

LOG_IMAGE_WIDTH_PX = 960


@dataclass
class Outcome:
    """A request that succeeded: its result, its id, its timings and the image it used."""

    request_id: str
    result: DeliveryResult
    timings_ms: dict[str, float]
    image_full_bgr: np.ndarray


class EdgeService:
    """Runs delivery requests with one model and one configuration."""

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
        """Acquire, decode and compute, and record the request in the log; a failed request is
        recorded too, then its EdgeError is raised."""
        rid = request_id or new_request_id()
        timings: dict[str, float] = {}
        image = None
        result = None
        error: EdgeError | None = None
        t0 = time.perf_counter()
        try:
            data = source()
            t1 = time.perf_counter()
            timings["fetch_ms"] = (t1 - t0) * 1e3
            image = decode_image(data, self.cfg)
            timings["decode_ms"] = (time.perf_counter() - t1) * 1e3
            result = compute_delivery(image, self.model, self.cfg, destination, exclude)
            timings.update(result.timings_ms)
        except EdgeError as exc:
            error = exc
        timings["total_ms"] = (time.perf_counter() - t0) * 1e3
        timings = {k: round(v, 2) for k, v in timings.items()}
        self._record(rid, endpoint, destination, exclude, image, result, error, timings)
        if error is not None:
            raise error
        assert image is not None and result is not None  # no error: both were made
        return Outcome(rid, result, timings, image)

    def _record(
        self,
        rid: str,
        endpoint: str,
        destination: int | None,
        exclude: Iterable[int],
        image: np.ndarray | None,
        result: DeliveryResult | None,
        error: EdgeError | None,
        timings: dict[str, float],
    ) -> None:
        """Store the request's summary and a small copy of its image in the log."""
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
            "timings_ms": timings,
            "visualization": f"/v1/requests/{rid}/visualization" if image is not None else None,
        }
        jpeg, scale = None, 1.0
        if image is not None:
            scale = min(1.0, LOG_IMAGE_WIDTH_PX / image.shape[1])
            small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 85])
            jpeg = buf.tobytes() if ok else None
        self.log.add(RequestRecord(rid, summary, jpeg, scale, result))
