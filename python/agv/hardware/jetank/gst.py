"""Frames from a GStreamer pipeline read through PyGObject, the appsink keeping only the newest.

The pipeline ends in `appsink name=sink max-buffers=1 drop=true sync=false` (GStreamer's appsink
documentation: with max-buffers=1 and drop=true the oldest queued buffer is dropped for each new
one, so a slow reader always gets the latest); each read pulls one sample with
`try-pull-sample` and copies its BGR buffer into a numpy array. Errors posted on the pipeline's
bus (a source that cannot open, a camera that stops) become HardwareError with GStreamer's text.
"""

from __future__ import annotations

import contextlib
import ctypes
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agv.hardware.interface import CameraFrame, HardwareError

SINK_NAME = "sink"
APPSINK = f"appsink name={SINK_NAME} max-buffers=1 drop=true sync=false"


def import_gst() -> Any:
    """GStreamer's Python binding (gi.repository.Gst), initialised; HardwareError without it."""
    keep_gcc_unwinder()
    try:
        import gi

        gi.require_version("Gst", "1.0")
        from gi.repository import Gst
    except (ImportError, ValueError) as error:
        raise HardwareError(
            f"GStreamer's Python binding is missing ({error}): pip install PyGObject (needs "
            "libgirepository1.0-dev and libcairo2-dev) and apt install gir1.2-gstreamer-1.0"
        ) from error
    if not Gst.is_initialized():
        Gst.init(None)
    return Gst


def keep_gcc_unwinder() -> None:
    """Make libgcc_s's C++ unwinder global before GStreamer loads libunwind.

    libgstreamer links libunwind.so.8, whose _Unwind_* functions then bind in C++ extension
    modules imported afterwards (matplotlib's ft2font at the report's figures) while libstdc++
    throws with libgcc_s's: their first exception aborts the process. Loading libgcc_s with
    RTLD_GLOBAL first keeps those symbols bound to it."""
    with contextlib.suppress(OSError):  # no GNU runtime (e.g. musl): nothing to keep
        ctypes.CDLL("libgcc_s.so.1", mode=ctypes.RTLD_GLOBAL)


class GstPipelineCamera:
    """Blocking reads of the newest BGR frame of a pipeline that ends in APPSINK."""

    def __init__(
        self,
        description: str,
        now_s: Callable[[], float] = time.monotonic,
        start_timeout_s: float = 5.0,
        frame_timeout_s: float = 1.0,
    ) -> None:
        self._gst = gst = import_gst()
        try:
            self._pipeline = gst.parse_launch(description)
        except Exception as error:  # GLib.Error: no such element, bad syntax
            reason = getattr(error, "message", str(error))
            message = f"camera pipeline '{description}' cannot be built: {reason}"
            raise HardwareError(message) from None
        self._sink = self._pipeline.get_by_name(SINK_NAME)
        if self._sink is None:
            raise HardwareError(f"GStreamer pipeline '{description}' has no appsink named sink")
        self._description = description
        self._now_s = now_s
        self._frame_timeout_ns = int(frame_timeout_s * 1e9)
        self._sequence = 0
        self.source_time_s = float("nan")  # the last frame's presentation time in the stream
        self._start(start_timeout_s)

    def _start(self, timeout_s: float) -> None:
        """PLAYING, or HardwareError with the bus's error when the pipeline cannot get there."""
        gst = self._gst
        result = self._pipeline.set_state(gst.State.PLAYING)
        if result != gst.StateChangeReturn.FAILURE:
            result = self._pipeline.get_state(int(timeout_s * 1e9))[0]
        if result == gst.StateChangeReturn.FAILURE:
            reason = self._bus_error() or "state change to PLAYING failed"
            self.close()
            raise HardwareError(f"camera pipeline did not start: {reason}")

    def read(self) -> CameraFrame:
        """The newest frame (waits for one up to the frame timeout)."""
        sample = self._sink.emit("try-pull-sample", self._frame_timeout_ns)
        if sample is None:
            why = self._why()
            raise HardwareError(f"camera gave no frame after {self._sequence} frames: {why}")
        image, pts_ns = bgr_from_sample(self._gst, sample)
        self._sequence += 1
        if pts_ns is not None:
            self.source_time_s = pts_ns / 1e9
        return CameraFrame(image, self._now_s(), self._sequence)

    def close(self) -> None:
        """Stop the pipeline and free its resources."""
        self._pipeline.set_state(self._gst.State.NULL)

    def _why(self) -> str:
        """Why no sample came: the bus's error, the end of the stream, or a timeout."""
        error = self._bus_error()
        if error:
            return error
        if self._sink.get_property("eos"):
            return "the stream ended"
        return f"none within {self._frame_timeout_ns / 1e9:g} s"

    def _bus_error(self) -> str:
        """The first error message on the pipeline's bus, with the element that posted it."""
        message = self._pipeline.get_bus().pop_filtered(self._gst.MessageType.ERROR)
        if message is None:
            return ""
        error, _debug = message.parse_error()
        return f"{message.src.get_name()}: {error.message}"


def bgr_from_sample(gst: Any, sample: Any) -> tuple[np.ndarray, int | None]:
    """A sample's BGR image as its own (height, width, 3) uint8 array and the buffer's PTS.

    The bytes are copied out of the buffer (extract_dup): an array over mapped memory would
    outlive the mapping once the buffer goes back to GStreamer's pool."""
    structure = sample.get_caps().get_structure(0)
    width, height = structure.get_value("width"), structure.get_value("height")
    if structure.get_value("format") != "BGR":
        raise HardwareError(f"camera caps {structure.to_string()} are not BGR")
    buffer = sample.get_buffer()
    data = np.frombuffer(buffer.extract_dup(0, buffer.get_size()), dtype=np.uint8)
    stride = data.size // height  # packed RGB rows are padded to 4 bytes
    rows = data[: stride * height].reshape(height, stride)
    image = rows[:, : width * 3].reshape(height, width, 3).copy()
    pts = buffer.pts
    return image, (None if pts == gst.CLOCK_TIME_NONE else int(pts))
