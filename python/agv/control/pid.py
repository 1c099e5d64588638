"""The line follower's PID controller and wheel mixer: a thin front over agv._core.

The implementation is C++ (cpp/src/control/pid.cpp): the demo's discrete PID (Kp = 1, Ki = 0,
Kd = 1 per camera frame) made time-step aware, with output and integral limits.
Python callers: Pid(PidParameters(kp=..., ...)) raises ValueError for bad parameters (the keyword
defaults are the C++ struct's); pid.update(error, dt_s) -> float raises ValueError for a NaN or
infinite error, and never for a bad dt_s (that skips integration and derivative);
pid.update_measured reports both as a PidStatus.
"""

from __future__ import annotations

from agv._core import Pid, PidOutput, PidParameters, PidStatus, mix_wheels

__all__ = ["Pid", "PidOutput", "PidParameters", "PidStatus", "mix_wheels"]
