"""The JETANK's CSI camera through GStreamer (nvarguscamerasrc) and OpenCV.

The pipeline follows JetBot's (NVIDIA-AI-IOT/jetbot, jetbot/camera/opencv_gst_camera.py,
`_gst_str`): nvarguscamerasrc -> NVMM NV12 at the capture mode -> nvvidconv (scale) -> BGRx ->
videoconvert -> appsink. Ours adds a BGR caps filter and an appsink that keeps only the newest
buffer (max-buffers=1 drop=true sync=false), so frames never queue up behind the control loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agv.config import GstCameraConfig
from agv.hardware.interface import CameraFrame, HardwareError


def gstreamer_pipeline(config: GstCameraConfig) -> str:
    """The GStreamer pipeline string for cv2.VideoCapture(..., cv2.CAP_GSTREAMER)."""
    return (
        f"nvarguscamerasrc sensor-id={config.sensor_id} ! "
        f"video/x-raw(memory:NVMM), width=(int){config.capture_width_px}, "
        f"height=(int){config.capture_height_px}, format=(string)NV12, "
        f"framerate=(fraction){config.capture_fps}/1 ! "
        f"nvvidconv flip-method={config.flip_method} ! "
        f"video/x-raw, width=(int){config.output_width_px}, "
        f"height=(int){config.output_height_px}, format=(string)BGRx ! "
        "videoconvert ! video/x-raw, format=(string)BGR ! "
        "appsink max-buffers=1 drop=true sync=false"
    )


class GstCamera:
    """Blocking reads from the GStreamer pipeline, stamped with the robot's clock."""

    def __init__(
        self,
        config: GstCameraConfig,
        capture: Any = None,
        now_s: Callable[[], float] = time.monotonic,
    ) -> None:
        if capture is None:
            import cv2

            capture = cv2.VideoCapture(gstreamer_pipeline(config), cv2.CAP_GSTREAMER)
        if not capture.isOpened():
            raise HardwareError(
                "onboard camera did not open: GStreamer pipeline with nvarguscamerasrc "
                f"sensor-id={config.sensor_id} failed (is this a Jetson with the CSI camera, "
                "and OpenCV built with GStreamer?)"
            )
        self._capture = capture
        self._sequence = 0
        self._now_s = now_s

    def read(self) -> CameraFrame:
        """The next frame from the sensor."""
        ok, image = self._capture.read()
        if not ok or image is None:
            raise HardwareError(f"onboard camera returned no frame after {self._sequence} frames")
        self._sequence += 1
        return CameraFrame(np.ascontiguousarray(image), self._now_s(), self._sequence)

    def close(self) -> None:
        """Release the pipeline."""
        self._capture.release()
