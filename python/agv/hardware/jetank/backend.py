"""The `jetank` backend: motor HAT over I2C (smbus2), arm over the SCServo bus, CSI camera.

Everything that needs hardware is imported and opened here only, so `--robot sim` never
touches it; each missing piece raises HardwareError with what was tried and how to fix it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agv.config import JetankConfig
from agv.hardware.interface import HardwareError, Robot
from agv.hardware.jetank.camera import open_camera
from agv.hardware.jetank.motor_hat import MotorChannels, MotorHat
from agv.hardware.jetank.pca9685 import MODE1, PCA9685
from agv.hardware.wall_clock import WallClock
from arm.geometry import ArmConfig


def open_motor_hat(cfg: JetankConfig, bus: Any = None) -> MotorHat:
    """The motor HAT on I2C bus cfg.i2c_bus, reset and stopped."""
    if bus is None:
        try:
            from smbus2 import SMBus

            bus = SMBus(cfg.i2c_bus)
        except (ImportError, OSError) as error:
            raise HardwareError(
                f"cannot open I2C bus {cfg.i2c_bus} (/dev/i2c-{cfg.i2c_bus}) for the motor HAT: "
                f"{error}; is this the JETANK, and is the user in the i2c group?"
            ) from error
    try:
        bus.read_byte_data(cfg.motor_i2c_address, MODE1)
    except OSError as error:
        raise HardwareError(
            f"no motor driver (PCA9685) answers at I2C address {cfg.motor_i2c_address:#04x} on bus "
            f"{cfg.i2c_bus}: {error}"
        ) from error
    pwm = PCA9685(bus, cfg.motor_i2c_address)
    pwm.reset(cfg.motor_pwm_frequency_hz)
    hat = MotorHat(
        pwm,
        MotorChannels(cfg.left_in_a_channel, cfg.left_in_b_channel, cfg.left_sign, cfg.left_trim),
        MotorChannels(
            cfg.right_in_a_channel, cfg.right_in_b_channel, cfg.right_sign, cfg.right_trim
        ),
    )
    hat.stop()
    return hat


def open_servo_arm(cfg: JetankConfig, arm: ArmConfig) -> Any:
    """The arm's servos on the serial bus (Feetech SCServo protocol, arm.scservo)."""
    from arm.scservo import ScsBus
    from arm.servo_arm import ServoArm

    try:
        import serial

        port = serial.Serial(cfg.servo_port, cfg.servo_baud, timeout=0.05)
    except (ImportError, OSError, ValueError) as error:
        raise HardwareError(
            f"cannot open the servo bus {cfg.servo_port} at {cfg.servo_baud} baud: {error}"
        ) from error
    return ServoArm(ScsBus(port), arm)


def make_jetank_robot(
    cfg: JetankConfig,
    arm_config: ArmConfig,
    announce: Callable[[str], None] = lambda _line: None,
) -> Robot:
    """The four parts of the JETANK, opened and checked; HardwareError when one is missing.
    announce gets one line saying how the camera is read."""
    wheels = open_motor_hat(cfg)
    arm = open_servo_arm(cfg, arm_config)
    clock = WallClock()
    try:
        camera, how = open_camera(cfg.camera, now_s=clock.now_s)
    except HardwareError:
        wheels.stop()
        raise
    announce(how)
    return Robot(wheels=wheels, camera=camera, arm=arm, clock=clock, name="jetank")
