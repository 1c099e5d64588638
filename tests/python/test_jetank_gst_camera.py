"""The JETANK camera read through GStreamer itself (PyGObject), for real: videotestsrc stands in
for nvarguscamerasrc, the rest of the path (caps, appsink keeping the newest buffer, the copy into
numpy, errors from the bus) is the one the robot runs."""

from __future__ import annotations

import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from agv.config import GstCameraConfig
from agv.hardware.interface import HardwareError
from agv.hardware.jetank import camera as jetank_camera
from agv.hardware.jetank.camera import open_camera, opencv_has_gstreamer
from agv.hardware.jetank.gst import APPSINK, GstPipelineCamera

BGR = "videoconvert ! video/x-raw,format=BGR ! " + APPSINK


def live_source(width: int = 320, height: int = 240, fps: int = 30, extra: str = "") -> str:
    """A live test source at the given size and rate, solid blue (ARGB 0xff0000ff)."""
    return (
        "videotestsrc is-live=true pattern=solid-color foreground-color=0xff0000ff ! "
        f"video/x-raw,width={width},height={height},framerate={fps}/1 ! {extra}{BGR}"
    )


@pytest.mark.parametrize(("width", "height", "fps"), [(320, 240, 30), (300, 300, 15)])
def test_frames_arrive_at_the_requested_size_and_rate(width: int, height: int, fps: int) -> None:
    camera = GstPipelineCamera(live_source(width, height, fps))
    try:
        camera.read()  # the first frame may have waited in the appsink
        started_s = time.monotonic()
        frames, times_s = [], []
        for _ in range(10):
            frames.append(camera.read())
            times_s.append(camera.source_time_s)
        wall_s = time.monotonic() - started_s
    finally:
        camera.close()
    image = frames[-1].image_bgr
    assert image.shape == (height, width, 3) and image.dtype == np.uint8
    assert image.flags["C_CONTIGUOUS"]
    assert (image == (255, 0, 0)).all()  # blue, in BGR order
    assert np.diff(times_s) == pytest.approx(np.full(9, 1.0 / fps), abs=1e-6)
    # a live source, paced by its clock: 10 frames span 9 periods, one may have been waiting
    assert 8.0 / fps <= wall_s < 10.0 / fps + 0.5
    assert [f.sequence for f in frames] == list(range(2, 12))


def test_a_slow_reader_gets_the_newest_frame_not_a_queue() -> None:
    camera = GstPipelineCamera(live_source(fps=30))
    try:
        camera.read()
        first_s = camera.source_time_s
        time.sleep(0.5)  # 15 frames arrive meanwhile; the appsink keeps the last one only
        camera.read()
        after_pause_s = camera.source_time_s
        camera.read()
        next_s = camera.source_time_s
    finally:
        camera.close()
    assert after_pause_s - first_s >= 0.45
    assert next_s - after_pause_s == pytest.approx(1.0 / 30.0, abs=1e-6)  # no backlog behind it


def test_a_source_that_fails_while_streaming_is_a_hardware_error_naming_it() -> None:
    camera = GstPipelineCamera(live_source(extra="identity name=fault error-after=5 ! "))
    try:
        with pytest.raises(HardwareError, match=r"after [1-5] frames: fault: Failed after"):
            for _ in range(10):
                camera.read()
    finally:
        camera.close()


def test_a_source_that_cannot_open_fails_at_start() -> None:
    description = "filesrc name=sensor location=/no/such/camera ! rawvideoparse ! " + BGR
    with pytest.raises(HardwareError, match="did not start: sensor: Resource not found"):
        GstPipelineCamera(description)


def test_the_end_of_the_stream_and_a_silent_source_are_told_apart() -> None:
    ended = GstPipelineCamera("videotestsrc num-buffers=3 ! " + BGR, frame_timeout_s=0.2)
    try:
        with pytest.raises(HardwareError, match="the stream ended"):
            for _ in range(5):
                ended.read()
    finally:
        ended.close()
    silent = GstPipelineCamera(live_source(fps=1), frame_timeout_s=0.2)
    try:
        silent.read()
        with pytest.raises(HardwareError, match="after 1 frames: none within 0.2 s"):
            silent.read()
    finally:
        silent.close()


def test_a_pipeline_without_the_named_appsink_is_refused() -> None:
    with pytest.raises(HardwareError, match="no appsink named sink"):
        GstPipelineCamera("videotestsrc ! fakesink")


def test_opencv_from_pypi_has_no_gstreamer_so_the_camera_reads_through_pygobject(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert not opencv_has_gstreamer(cv2.getBuildInformation())
    monkeypatch.setattr(jetank_camera, "gstreamer_pipeline", lambda _c: live_source(300, 300))
    camera, line = open_camera(GstCameraConfig())
    try:
        assert camera.read().image_bgr.shape == (300, 300, 3)
    finally:
        camera.close()
    assert isinstance(camera, GstPipelineCamera)
    assert line == (
        "camera: nvarguscamerasrc sensor-id=0 at 30 fps, 300x300, read by PyGObject "
        "(this OpenCV has no GStreamer)"
    )


def test_the_csi_pipeline_off_a_jetson_names_the_missing_source() -> None:
    missing = r'^GStreamer has no element "nvarguscamerasrc" .*JETANK\'s Jetson\?$'
    with pytest.raises(HardwareError, match=missing):
        open_camera(GstCameraConfig(), build_information="  GStreamer:   NO\n")


@pytest.mark.parametrize(
    ("line", "has"),
    [
        ("    GStreamer:                   YES (1.16.3)", True),
        ("    GStreamer:                   NO", False),
        ("    FFMPEG:                      YES", False),
    ],
)
def test_opencv_build_information_is_read_for_gstreamer(line: str, has: bool) -> None:
    text = f"  Video I/O:\n    DC1394:                      NO\n{line}\n"
    assert opencv_has_gstreamer(text) is has


def test_opencv_with_gstreamer_reads_through_videocapture() -> None:
    with pytest.raises(HardwareError, match="onboard camera did not open"):
        open_camera(GstCameraConfig(), build_information="    GStreamer:   YES (1.20.3)\n")


# Before: GStreamer's libunwind took over _Unwind_Resume for C++ modules imported later, so the
# report's figures (matplotlib's ft2font raising its first C++ exception) aborted the robot run.
UNWINDER_CHILD = """
import agv._core
from agv.hardware.jetank.gst import APPSINK, GstPipelineCamera
camera = GstPipelineCamera("videotestsrc num-buffers=5 ! videoconvert ! video/x-raw,format=BGR ! "
                           + APPSINK)
camera.read()
camera.close()
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot
print("figures can be drawn")
"""


def test_cxx_exceptions_of_modules_imported_after_gstreamer_still_unwind() -> None:
    done = subprocess.run(  # without the fix it aborted in 7 runs out of 7
        [sys.executable, "-c", UNWINDER_CHILD], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "figures can be drawn"
