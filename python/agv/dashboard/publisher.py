"""Publishes the robot loop into the dashboard's telemetry, as an observer of the mission.

Every tick: a control sample, the pose and the observation; the onboard frame with the
pipeline's overlay as JPEG at a bounded rate (15 fps of wall time while a page watches, 1 fps
otherwise). Every state change, the job, and for each delivery the edge server's drawing of
that very request (GET /v1/requests/{id}/visualization, its public HTTP API).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import cv2
import requests

from agv.dashboard.job_rows import report_row, robot_row
from agv.dashboard.telemetry import ControlSample, Telemetry
from agv.edge_client import Delivery, EdgeError, auth_headers, read_bounded
from agv.mission.job import MissionRunner
from agv.mission.observer import SeenFrame, TickRecord
from agv.mission.states import MissionState, Transition

FRAME_PERIOD_WATCHED_S = 1.0 / 15.0
FRAME_PERIOD_IDLE_S = 1.0
JPEG_QUALITY = 80
REMOTE_TIMEOUT_S = 15.0
MAX_REMOTE_PNG_BYTES = 16 << 20  # a drawing of the remote camera's view is a few MB at most
OBSERVATION_FIELDS = (
    "path_found", "error", "centroid_x_px", "coverage", "terminal", "end_ahead",
    "left_exit", "right_exit", "far_exit", "contrast",
)  # fmt: skip


class LivePublisher:
    """Observes one MissionRunner (a MissionObserver) and keeps a Telemetry up to date."""

    def __init__(
        self,
        telemetry: Telemetry,
        runner: MissionRunner,
        edge_url: str,
        true_pose: Callable[[], Any] | None = None,  # () -> the sim's pose (x_mm, ...)
        wall_s: Callable[[], float] = time.monotonic,
        api_token: str = "",
    ) -> None:
        self.telemetry = telemetry
        self._headers = auth_headers(api_token)  # the edge server's drawing needs the token too
        self.runner = runner
        self.edge_url = edge_url.rstrip("/")
        self.true_pose = true_pose
        self._wall_s = wall_s
        self._next_frame_s = 0.0
        self._job: dict[str, Any] = {}
        self._started: tuple[int, float] = (-1, 0.0)  # (job, clock at its first state change)
        self._fetches: list[threading.Thread] = []

    def attach(self) -> None:
        """Observe the runner's ticks, frames, state changes and deliveries."""
        self.runner.observe(self)

    def on_tick(self, record: TickRecord) -> None:
        """One control tick: control sample, observation and pose."""
        obs = record.observation
        summary = _observation_summary(obs)
        error = float(obs.error) if obs is not None and obs.path_found else float("nan")
        sample = ControlSample(record.t_s, error, record.command.left, record.command.right)
        self.telemetry.publish_control(sample, summary)
        estimate = (record.pose.x_mm, record.pose.y_mm, record.pose.heading_rad)
        if self.true_pose is None:
            self.telemetry.publish_pose(*estimate, source="estimated")
        else:
            truth = self.true_pose()
            self.telemetry.publish_pose(
                truth.x_mm, truth.y_mm, truth.heading_rad, source="true", estimate=estimate
            )

    def on_frame(self, frame: SeenFrame) -> None:
        """The frame the pipeline looked at: encoded with its overlay if the rate allows it."""
        now_s = self._wall_s()
        if now_s < self._next_frame_s:
            return
        watched = self.telemetry.watched()
        self._next_frame_s = now_s + (FRAME_PERIOD_WATCHED_S if watched else FRAME_PERIOD_IDLE_S)
        drawn = frame.overlay_bgr()
        ok, jpeg = cv2.imencode(".jpg", drawn, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if ok:
            self.telemetry.publish_frame(jpeg.tobytes())

    def on_state(self, transition: Transition) -> None:
        """A state change: its reason, and the job it belongs to."""
        self.telemetry.publish_state(transition.target.value, transition.reason, transition.t_s)
        if self._job.get("number") != transition.job:
            self._job = {"number": transition.job}
        if self._started[0] != transition.job:
            self._started = (transition.job, transition.t_s)
        if transition.target in (MissionState.DONE, MissionState.ABORTED):
            self.telemetry.publish_wheels_stopped()
            delivered = transition.target is MissionState.DONE
            self._job["outcome"] = "delivered" if delivered else transition.reason
            job_time_s = transition.t_s - self._started[1]
            self.telemetry.publish_job_result(
                robot_row(self._job, delivered, transition.reason, job_time_s)
            )
        self.telemetry.publish_job(self._job)

    def on_job_report(self, entry: dict[str, Any]) -> None:
        """A finished job's report.json entry (the simulation's, with the truth): its row."""
        self.telemetry.publish_job_result(report_row(entry))

    def on_job_start(self, index: int, human_k: int, area: Any) -> None:
        """A sim job begins: the truth of the area the human laid."""
        x_mm, y_mm = (float(v) for v in area.drop_point_mm)
        self._job = {
            "number": index,
            "truth_destination": human_k,
            "truth_drop_point_mm": [round(x_mm, 1), round(y_mm, 1)],
            "truth_radius_mm": round(float(area.radius_mm), 1),
        }
        self.telemetry.publish_job(self._job)

    def on_delivery(self, delivery: Delivery) -> None:
        """The edge server's answer: into the job, and fetch its drawing in the background."""
        self._job.update(
            destination=delivery.destination,
            drop_point_mm=[round(delivery.drop_point_x_mm, 1), round(delivery.drop_point_y_mm, 1)],
            radius_mm=round(delivery.radius_mm, 1),
            confidence=round(delivery.confidence, 3),
            request_id=delivery.request_id,
        )
        self.telemetry.publish_job(self._job)
        fetch = threading.Thread(
            target=self._fetch_remote, args=(delivery,), name="dashboard-remote", daemon=True
        )
        self._fetches.append(fetch)
        fetch.start()

    def _fetch_remote(self, delivery: Delivery) -> None:
        """GET the drawing of this request; if the log dropped it, draw the destination anew."""
        urls = [
            f"{self.edge_url}/v1/requests/{delivery.request_id}/visualization",
            f"{self.edge_url}/v1/delivery/visualization?destination={delivery.destination}",
        ]
        for url in urls:
            try:
                with requests.get(
                    url, headers=self._headers, timeout=REMOTE_TIMEOUT_S, stream=True
                ) as answer:
                    png = read_bounded(url, answer, MAX_REMOTE_PNG_BYTES)
            except (requests.RequestException, EdgeError):
                continue  # a drawing is for people only: try the next URL, the run goes on
            if answer.status_code == 200 and answer.headers.get("Content-Type") == "image/png":
                self.telemetry.publish_remote_image(png)
                return

    def close(self, timeout_s: float = 5.0) -> None:
        """Wait for the drawings still being fetched."""
        for fetch in self._fetches:
            fetch.join(timeout=timeout_s)


def _observation_summary(obs: Any) -> dict[str, Any]:
    """The observation's fields for the page (empty on a blind tick)."""
    if obs is None:
        return {}
    summary: dict[str, Any] = {}
    for name in OBSERVATION_FIELDS:
        value = getattr(obs, name)
        if isinstance(value, float):
            value = round(value, 4) if math.isfinite(value) else None
        summary[name] = value
    summary["junction"] = str(obs.junction).rsplit(".", 1)[-1]
    return summary
