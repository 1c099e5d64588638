"""The JetBot/JETANK motor board: two DC motors, each driven by a pair of PCA9685 channels.

The Waveshare JetBot/JETANK board wires each motor's H-bridge inputs to PCA9685 channels
(left: IN_A = 1, IN_B = 0; right: IN_A = 2, IN_B = 3) at I2C address 0x60, PWM at 1600 Hz;
forward puts the duty on IN_A and 0 on IN_B, reverse the opposite, release sets both to 0
(NVIDIA-AI-IOT/jetbot, jetbot/motor.py, `_write_value` and `_release`, "Waveshare JetBot Board";
jetbot/robot.py uses motor channels 1 = left, 2 = right).
"""

from __future__ import annotations

from dataclasses import dataclass

from agv.hardware.jetank.pca9685 import PCA9685


@dataclass(frozen=True)
class MotorChannels:
    """The two PCA9685 channels of one motor, the sign that makes +1 drive forward and the trim
    that scales its commands (below 1 for the faster of the two tracks)."""

    in_a: int
    in_b: int
    sign: float = 1.0
    trim: float = 1.0


class MotorHat:
    """Track commands in [-1, 1] -> duty cycles on the PCA9685 channels of the two motors."""

    def __init__(self, pwm: PCA9685, left: MotorChannels, right: MotorChannels) -> None:
        self._pwm = pwm
        self._left = left
        self._right = right

    def set(self, left: float, right: float) -> None:
        """Command both tracks; values are clamped to [-1, 1]."""
        self._drive(self._left, left)
        self._drive(self._right, right)

    def stop(self) -> None:
        """Release both motors (both bridge inputs low: coast)."""
        for motor in (self._left, self._right):
            self._pwm.set_duty(motor.in_a, 0.0)
            self._pwm.set_duty(motor.in_b, 0.0)

    def _drive(self, motor: MotorChannels, value: float) -> None:
        if value != value:  # NaN must never reach the motors
            raise ValueError(f"motor command {value} is not a number")
        command = max(-1.0, min(1.0, motor.sign * value)) * motor.trim
        if command >= 0.0:
            self._pwm.set_duty(motor.in_b, 0.0)
            self._pwm.set_duty(motor.in_a, command)
        else:
            self._pwm.set_duty(motor.in_a, 0.0)
            self._pwm.set_duty(motor.in_b, -command)
