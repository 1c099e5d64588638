"""Line following: the C++ PID on the pipeline's error and the C++ wheel mixer."""

from __future__ import annotations

from agv.config import ControlConfig, VehicleConfig
from agv.control import Pid, PidParameters, mix_wheels
from agv.mission.ticks import WheelCommand


class LineFollower:
    """Steering u = gain x PID(error); tracks = mix(base speed, u), clamped to [-1, 1]."""

    def __init__(self, control: ControlConfig, vehicle: VehicleConfig) -> None:
        self._pid = Pid(
            PidParameters(
                kp=control.kp, ki=control.ki, kd=control.kd, nominal_dt_s=1.0 / control.rate_hz
            )
        )
        self._gain = control.steer_gain_cmd
        self._limit = control.steer_limit_cmd
        self._top_speed_mm_s = vehicle.top_speed_mm_s
        self._track_width_mm = vehicle.track_width_mm

    def command(
        self,
        error: float,
        speed_mm_s: float,
        dt_s: float,
        reference_error: float = 0.0,
        curvature_per_mm: float = 0.0,
    ) -> WheelCommand:
        """Track commands that steer toward the line (error > 0: the line is to the right).

        On a curve the PID acts on the error minus the one the tape itself shows from on it
        (reference_error), and the turn rate the curve needs, speed x curvature, is fed forward.
        """
        u = self._gain * self._pid.update(error - reference_error, dt_s)
        # tracks differing by b * curvature * track_width turn at speed x curvature (u = half)
        base = speed_mm_s / self._top_speed_mm_s
        u += 0.5 * base * curvature_per_mm * self._track_width_mm
        u = max(-self._limit, min(self._limit, u))
        left, right = mix_wheels(base, u, 1.0)
        return WheelCommand(left, right)

    @property
    def gains(self) -> tuple[float, float, float]:
        """The PID's gains in force: kp, ki, kd."""
        params = self._pid.parameters
        return params.kp, params.ki, params.kd

    def set_gains(self, kp: float, ki: float, kd: float) -> None:
        """New PID gains from the next update on (a fresh PID: its history restarts)."""
        params = self._pid.parameters  # a copy: the other parameters stay
        params.kp, params.ki, params.kd = kp, ki, kd
        self._pid = Pid(params)

    def straight(self, speed_mm_s: float, look: bool = True) -> WheelCommand:
        """Both tracks at the same speed (blind segments over junctions and terminals)."""
        base = speed_mm_s / self._top_speed_mm_s
        return WheelCommand(base, base, look)

    def reset(self) -> None:
        """Forget the PID's history (after a turn, a search or a stop)."""
        self._pid.reset()


def rotation_command(rate_rad_s: float, vehicle: VehicleConfig, look: bool = True) -> WheelCommand:
    """Track commands that turn in place at rate_rad_s (positive: heading grows, a right turn)."""
    side = rate_rad_s * vehicle.track_width_mm / (2.0 * vehicle.top_speed_mm_s)
    side = max(-1.0, min(1.0, side))
    return WheelCommand(side, -side, look)
