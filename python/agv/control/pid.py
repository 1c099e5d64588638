"""The line follower's PID controller and wheel mixer: a thin front over agv._core.

The implementation is C++ (cpp/src/control/pid.cpp): the demo's discrete PID (Kp = 1, Ki = 0,
Kd = 1 per camera frame) made time-step aware, with output and integral limits.
Python callers: Pid(PidParameters(kp=..., ...)) raises ValueError for bad parameters;
pid.update(error, dt_s) -> float raises ValueError for a NaN or infinite error, and never for a
bad dt_s (that skips integration and derivative); pid.update_measured reports both as a PidStatus.
"""

from __future__ import annotations

import math

from agv._core import Pid, PidOutput, PidParameters, PidStatus, mix_wheels

__all__ = ["Pid", "PidOutput", "PidParameters", "PidStatus", "make_pid", "mix_wheels"]


def make_pid(
    kp: float = 1.0,
    ki: float = 0.0,
    kd: float = 1.0,
    nominal_dt_s: float = 1.0 / 30.0,
    output_limit: float = 1.0,
    integral_limit: float = 1.0,
    derivative_on_measurement: bool = False,
) -> Pid:
    """A PID with symmetric output limits [-output_limit, output_limit]; ValueError if invalid."""
    if not isinstance(output_limit, int | float) or isinstance(output_limit, bool):
        raise TypeError(f"output_limit = {output_limit!r} must be a number")
    if not math.isfinite(output_limit) or output_limit <= 0.0:
        raise ValueError(f"output_limit = {float(output_limit)!r} must be finite and > 0")
    return Pid(
        PidParameters(
            kp=kp,
            ki=ki,
            kd=kd,
            nominal_dt_s=nominal_dt_s,
            output_min=-output_limit,
            output_max=output_limit,
            integral_limit=integral_limit,
            derivative_on_measurement=derivative_on_measurement,
        )
    )
