"""Control of the tracked base: PID and wheel mixing (C++ core).

A typed front over agv._core; it imports nothing else of agv.
"""

from agv.control.pid import Pid, PidOutput, PidParameters, PidStatus, mix_wheels

__all__ = ["Pid", "PidOutput", "PidParameters", "PidStatus", "mix_wheels"]
