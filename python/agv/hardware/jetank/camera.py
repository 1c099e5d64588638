"""The JETANK's CSI camera through GStreamer (nvarguscamerasrc): read by PyGObject or by OpenCV.

The pipeline follows JetBot's (NVIDIA-AI-IOT/jetbot, jetbot/camera/opencv_gst_camera.py,
`_gst_str`): nvarguscamerasrc -> NVMM NV12 at the capture mode -> nvvidconv (scale) -> BGRx ->
videoconvert -> appsink. Ours adds a BGR caps filter and an appsink that keeps only the newest
buffer (max-buffers=1 drop=true sync=false), so frames never queue up behind the control loop.
OpenCV from PyPI is built without GStreamer, so `open_camera` reads the pipeline through
PyGObject (agv.hardware.jetank.gst) unless cv2.getBuildInformation() lists GStreamer.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agv.config import GstCameraConfig
from agv.hardware.interface import Camera, CameraFrame, HardwareError
from agv.hardware.jetank.gst import APPSINK, GstPipelineCamera


def gstreamer_pipeline(config: GstCameraConfig) -> str:
    """The CSI camera's GStreamer pipeline, BGR frames at the output size into APPSINK."""
    return (
        f"nvarguscamerasrc sensor-id={config.sensor_id} ! "
        f"video/x-raw(memory:NVMM), width=(int){config.capture_width_px}, "
        f"height=(int){config.capture_height_px}, format=(string)NV12, "
        f"framerate=(fraction){config.capture_fps}/1 ! "
        f"nvvidconv flip-method={config.flip_method} ! "
        f"video/x-raw, width=(int){config.output_width_px}, "
        f"height=(int){config.output_height_px}, format=(string)BGRx ! "
        f"videoconvert ! video/x-raw, format=(string)BGR ! {APPSINK}"
    )


def opencv_has_gstreamer(build_information: str) -> bool:
    """True when cv2.getBuildInformation()'s Video I/O section says `GStreamer: YES`."""
    found = re.search(r"^\s*GStreamer:\s*(\w+)", build_information, re.MULTILINE)
    return found is not None and found.group(1).upper() == "YES"


def open_camera(
    config: GstCameraConfig,
    now_s: Callable[[], float] = time.monotonic,
    build_information: str | None = None,
) -> tuple[Camera, str]:
    """The camera, read by OpenCV when its build has GStreamer, else by PyGObject; and a line
    saying which (build_information: cv2.getBuildInformation(), read when None)."""
    if build_information is None:
        import cv2

        build_information = cv2.getBuildInformation()
    pipeline = gstreamer_pipeline(config)
    size = f"{config.output_width_px}x{config.output_height_px}"
    source = f"nvarguscamerasrc sensor-id={config.sensor_id} at {config.capture_fps} fps, {size}"
    if opencv_has_gstreamer(build_information):
        camera: Camera = OpenCvCamera(config, now_s=now_s)
        return camera, f"camera: {source}, read by OpenCV's GStreamer backend"
    try:
        camera = GstPipelineCamera(pipeline, now_s=now_s)
    except HardwareError as error:
        if 'no element "nvarguscamerasrc"' not in str(error):
            raise
        raise HardwareError(
            'GStreamer has no element "nvarguscamerasrc" (JetPack\'s CSI camera source): '
            "is this the JETANK's Jetson?"
        ) from None
    return camera, f"camera: {source}, read by PyGObject (this OpenCV has no GStreamer)"


class OpenCvCamera:
    """Blocking reads from the pipeline through cv2.VideoCapture(..., cv2.CAP_GSTREAMER)."""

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
                f"sensor-id={config.sensor_id} failed (is this a Jetson with the CSI camera?)"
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
