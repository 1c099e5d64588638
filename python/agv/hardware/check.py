"""`python -m agv.hardware.check`: each JETANK part alone, before a run: motors, servos, camera.

Motors: a short pulse of each track forward, then in reverse (watch each turn both ways).
Servos: each one pinged, moved to a safe pose (the arm stowed as for line following, gripper
open, camera tilt at its centre count) and read back. Camera: one frame saved to a file.
A part that is missing gets one line saying what was tried; the exit code is 0 only when every
part checked is fine. The configuration is the robot loop's (--config FILE, --set KEY=VALUE).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agv.config import AgvConfig, ConfigError, apply_overrides, load_config
from agv.hardware.interface import Camera, HardwareError
from agv.hardware.jetank.motor_hat import MotorHat
from arm.geometry import ArmConfig, ServoChannel
from arm.scservo import ScsBus, ScsError
from arm.servo_mapping import angle_to_count

PARTS = ("motors", "servos", "camera")
POSITION_TOLERANCE_COUNTS = 8  # about 1.7 degrees: a servo that got there


@dataclass
class Openers:
    """How each part is opened (the JETANK's own by default; tests pass fake buses)."""

    motors: Callable[[AgvConfig], MotorHat] = field(default=lambda c: _open_motors(c))
    servos: Callable[[AgvConfig], ScsBus] = field(default=lambda c: _open_servos(c))
    camera: Callable[[AgvConfig], tuple[Camera, str]] = field(default=lambda c: _open_camera(c))


@dataclass(frozen=True)
class CheckOptions:
    """What the check does: the parts, the motor pulse, where the frame goes."""

    parts: tuple[str, ...] = PARTS
    duty: float = 0.3
    pulse_s: float = 0.3
    servo_time_ms: int = 1000
    frame_path: Path = Path("hardware-check.jpg")


def check_motors(hat: MotorHat, options: CheckOptions, sleep_s: Callable[[float], None]) -> str:
    """Each track forward then in reverse for pulse_s, one at a time; stopped whatever happens."""
    try:
        for name, direction in (("left", 1.0), ("left", -1.0), ("right", 1.0), ("right", -1.0)):
            command = options.duty * direction
            hat.set(command if name == "left" else 0.0, command if name == "right" else 0.0)
            sleep_s(options.pulse_s)
            hat.stop()
            sleep_s(options.pulse_s)
    finally:
        hat.stop()
    return (
        f"left then right track forward and in reverse at {options.duty:.2f} for "
        f"{options.pulse_s:g} s each (each should turn both ways)"
    )


def safe_pose(arm: ArmConfig) -> list[tuple[str, ServoChannel, float]]:
    """(joint, servo, angle) of the safe pose: stowed arm, open gripper, camera tilt centred."""
    yaw, shoulder, elbow = arm.stow_rad
    return [
        ("yaw", arm.yaw_servo, yaw),
        ("shoulder", arm.shoulder_servo, shoulder),
        ("elbow", arm.elbow_servo, elbow),
        ("gripper", arm.gripper_servo, arm.gripper_open_rad),
        ("camera tilt", arm.camera_servo, arm.camera_servo.angle_at_center_rad),
    ]


def check_servos(
    bus: ScsBus, arm: ArmConfig, options: CheckOptions, sleep_s: Callable[[float], None]
) -> tuple[list[str], list[str]]:
    """Ping every servo, move the ones that answer to the safe pose, read them back:
    (lines of the servos that got there, lines of those that did not)."""
    pose = safe_pose(arm)
    answering: list[tuple[str, ServoChannel, float, int]] = []
    missing: list[str] = []
    for joint, channel, angle_rad in pose:
        try:
            bus.ping(channel.servo_id)
            answering.append((joint, channel, angle_rad, angle_to_count(channel, angle_rad)))
        except (ScsError, ValueError) as error:
            missing.append(f"servo {channel.servo_id} ({joint}): {error}")
    for _joint, channel, _angle, count in answering:
        bus.write_position(channel.servo_id, count, time_ms=options.servo_time_ms)
    sleep_s(options.servo_time_ms / 1000.0 + 0.2)
    good: list[str] = []
    for joint, channel, angle_rad, count in answering:
        line = _read_back(bus, joint, channel, angle_rad, count)
        (good if line.endswith("ok") else missing).append(line)
    return good, missing


def _read_back(bus: ScsBus, joint: str, channel: ServoChannel, angle_rad: float, count: int) -> str:
    """One servo's line: where it was sent and where it is."""
    sent = (
        f"servo {channel.servo_id} ({joint}) to {math.degrees(angle_rad):.1f} deg (count {count})"
    )
    try:
        present = bus.read_position(channel.servo_id)
    except ScsError as error:
        return f"{sent}: no position read back: {error}"
    verdict = "ok" if abs(present - count) <= POSITION_TOLERANCE_COUNTS else "NOT there"
    return f"{sent}: at count {present}, {verdict}"


def check_camera(camera: Camera, how: str, options: CheckOptions) -> str:
    """One frame read and saved to options.frame_path."""
    import cv2

    try:
        frame = camera.read()
    finally:
        camera.close()
    height, width = frame.image_bgr.shape[:2]
    if not cv2.imwrite(str(options.frame_path), frame.image_bgr):
        raise HardwareError(f"could not write the frame to {options.frame_path}")
    how = how.removeprefix("camera: ")  # the part's name starts the line already
    return f"{how}; one {width}x{height} frame saved to {options.frame_path}"


def run_checks(
    config: AgvConfig,
    options: CheckOptions,
    say: Callable[[str], None],
    openers: Openers | None = None,
    sleep_s: Callable[[float], None] = time.sleep,
) -> int:
    """Check each part in options.parts, one line (or one per servo) each; the parts that failed."""
    openers = openers or Openers()
    failed = 0
    for part in options.parts:
        try:
            lines = _check_part(part, config, options, openers, sleep_s)
        except (HardwareError, ScsError, OSError) as error:
            say(f"{part}: refused: {error}")
            failed += 1
            continue
        for line in lines[0]:
            say(f"{part}: {line}")
        for line in lines[1]:
            say(f"{part}: FAILED: {line}")
        failed += bool(lines[1])
    return failed


def _check_part(
    part: str,
    config: AgvConfig,
    options: CheckOptions,
    openers: Openers,
    sleep_s: Callable[[float], None],
) -> tuple[list[str], list[str]]:
    """(good lines, bad lines) of one part."""
    if part == "motors":
        return [check_motors(openers.motors(config), options, sleep_s)], []
    if part == "servos":
        return check_servos(openers.servos(config), config.arm, options, sleep_s)
    camera, how = openers.camera(config)
    return [check_camera(camera, how, options)], []


def _open_motors(config: AgvConfig) -> MotorHat:
    from agv.hardware.jetank.backend import open_motor_hat

    return open_motor_hat(config.jetank)


def _open_servos(config: AgvConfig) -> ScsBus:
    from agv.hardware.jetank.backend import open_servo_arm

    arm: Any = open_servo_arm(config.jetank, config.arm)
    return arm.bus


def _open_camera(config: AgvConfig) -> tuple[Camera, str]:
    from agv.hardware.jetank.camera import open_camera

    return open_camera(config.jetank.camera)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(prog="python -m agv.hardware.check", description=__doc__)
    p.add_argument("--config", metavar="FILE", help="the robot loop's YAML or TOML file")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], help="override")
    p.add_argument("--only", metavar="PART", action="append", choices=PARTS, help="repeatable")
    p.add_argument("--duty", type=float, default=0.3, help="motor pulse duty in (0, 1]")
    p.add_argument("--pulse-s", type=float, default=0.3, help="motor pulse length, s (<= 2)")
    p.add_argument("--frame", default="hardware-check.jpg", help="where the camera frame goes")
    return p.parse_args(argv)


def main(
    argv: Sequence[str] | None = None,
    openers: Openers | None = None,
    sleep_s: Callable[[float], None] = time.sleep,
) -> int:
    """0 when every part checked is fine, 1 when one is not, 2 on a bad command line."""
    args = parse_args(argv)
    if not (0.0 < args.duty <= 1.0 and 0.0 < args.pulse_s <= 2.0):
        print(f"agv.hardware.check: --duty {args.duty} must be in (0, 1] and --pulse-s "
              f"{args.pulse_s} in (0, 2]", file=sys.stderr)  # fmt: skip
        return 2
    try:
        config = load_config(args.config) if args.config else AgvConfig()
        config = apply_overrides(config, args.set)
    except ConfigError as error:
        print(f"agv.hardware.check: bad configuration: {error}", file=sys.stderr)
        return 2
    parts = tuple(p for p in PARTS if p in (args.only or PARTS))
    options = CheckOptions(parts, args.duty, args.pulse_s, frame_path=Path(args.frame))
    failed = run_checks(config, options, lambda line: print(line, flush=True), openers, sleep_s)
    print(f"hardware check: {len(parts) - failed} of {len(parts)} parts ok")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
