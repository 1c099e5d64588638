"""`python -m agv.hardware.check` against the fake buses (a PCA9685 behind a fake I2C bus, Feetech
servos behind a fake serial port, both speaking the real bytes) and the GStreamer camera on
videotestsrc; and its one-line refusals when a part is missing."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest

from agv.config import AgvConfig
from agv.hardware.check import Openers, main, safe_pose
from agv.hardware.jetank.backend import open_motor_hat
from agv.hardware.jetank.fake_i2c import FakeI2CBus
from agv.hardware.jetank.gst import APPSINK, GstPipelineCamera
from arm.fake_serial import FakeSerialPort
from arm.scservo import ScsBus
from arm.servo_mapping import angle_to_count

LIVE = (
    "videotestsrc is-live=true ! video/x-raw,width=300,height=300,framerate=30/1 ! "
    f"videoconvert ! video/x-raw,format=BGR ! {APPSINK}"
)
CHANNELS = (1, 0, 2, 3)  # left IN_A, left IN_B, right IN_A, right IN_B (Waveshare's board)


class FakeRobot:
    """The three parts behind fakes, and what the motors did at every pause of the check."""

    def __init__(self, i2c: FakeI2CBus | None = None, port: FakeSerialPort | None = None) -> None:
        self.i2c = i2c or FakeI2CBus()
        self.port = port or FakeSerialPort()
        self.pulses: list[tuple[float, ...]] = []
        self.camera_pipeline = LIVE

    def openers(self) -> Openers:
        return Openers(
            motors=lambda c: open_motor_hat(c.jetank, bus=self.i2c),
            servos=lambda _c: ScsBus(self.port),
            camera=lambda _c: (GstPipelineCamera(self.camera_pipeline), "camera: videotestsrc"),
        )

    def record(self, _seconds: float) -> None:
        if 0x60 in self.i2c.chips:
            self.pulses.append(tuple(round(self.i2c.duty(0x60, ch), 3) for ch in CHANNELS))


def run(robot: FakeRobot, tmp_path: Path, capsys: pytest.CaptureFixture[str], *args: str):
    """main() on the fake robot (its pauses recorded, not slept): exit code and output lines."""
    frame = ["--frame", str(tmp_path / "frame.jpg")]
    code = main([*frame, *args], robot.openers(), sleep_s=robot.record)
    return code, capsys.readouterr().out.splitlines()


def test_every_part_checked_on_the_fake_buses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot = FakeRobot()
    code, lines = run(robot, tmp_path, capsys)
    assert code == 0
    assert lines[0].startswith("motors: left then right track forward and in reverse at 0.30")
    assert robot.pulses[:8] == [
        (0.3, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0),  # left forward: IN_A
        (0.0, 0.3, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0),  # left reverse: IN_B
        (0.0, 0.0, 0.3, 0.0), (0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.3), (0.0, 0.0, 0.0, 0.0),
    ]  # fmt: skip
    arm = AgvConfig().arm
    for joint, channel, angle_rad in safe_pose(arm):
        count = angle_to_count(channel, angle_rad)
        assert robot.port.position(channel.servo_id) == count
        assert f"servos: servo {channel.servo_id} ({joint}) to " in "\n".join(lines)
    assert sum(line.endswith(", ok") for line in lines if line.startswith("servos:")) == 5
    assert lines[6] == f"camera: videotestsrc; one 300x300 frame saved to {tmp_path}/frame.jpg"
    image = cv2.imread(str(tmp_path / "frame.jpg"))
    assert image is not None and image.shape == (300, 300, 3)
    assert lines[-1] == "hardware check: 3 of 3 parts ok"


def test_the_safe_pose_is_the_line_following_stow_with_the_gripper_open() -> None:
    arm = AgvConfig().arm
    pose = {joint: (channel.servo_id, angle) for joint, channel, angle in safe_pose(arm)}
    assert pose["yaw"] == (1, arm.stow_rad[0]) and pose["elbow"] == (3, arm.stow_rad[2])
    assert pose["gripper"] == (4, arm.gripper_open_rad) and pose["camera tilt"] == (5, 0.0)


def test_missing_parts_are_refused_in_one_line_each(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port = FakeSerialPort()
    port.muted.add(3)
    robot = FakeRobot(i2c=FakeI2CBus(addresses=()), port=port)
    robot.camera_pipeline = "filesrc name=sensor location=/no/camera ! rawvideoparse ! " + APPSINK
    code, lines = run(robot, tmp_path, capsys)
    assert code == 1
    assert lines[0] == (
        "motors: refused: no motor driver (PCA9685) answers at I2C address 0x60 on bus 1: "
        "[Errno 121] Remote I/O error"
    )
    servo_lines = [line for line in lines if line.startswith("servos:")]
    assert len(servo_lines) == 5
    assert [line for line in servo_lines if "FAILED" in line] == [
        line for line in servo_lines if line.startswith("servos: FAILED: servo 3 (elbow): ")
    ]
    assert len([line for line in servo_lines if line.endswith(", ok")]) == 4
    assert robot.port.position(3) == 512  # never moved
    assert (
        lines[-2] == "camera: refused: camera pipeline did not start: sensor: Resource not found."
    )
    assert lines[-1] == "hardware check: 0 of 3 parts ok"
    assert robot.pulses == []  # no motor was driven


def test_only_the_parts_asked_for(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    robot = FakeRobot()
    code, lines = run(robot, tmp_path, capsys, "--only", "motors")
    assert code == 0 and len(lines) == 2 and lines[-1] == "hardware check: 1 of 1 parts ok"
    assert not (tmp_path / "frame.jpg").exists()


@pytest.mark.parametrize("args", [["--duty", "1.5"], ["--pulse-s", "0"], ["--set", "nope.x=1"]])
def test_a_bad_command_line_is_refused_before_anything_moves(
    args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    robot = FakeRobot()
    assert main(args, robot.openers()) == 2
    assert capsys.readouterr().err.startswith("agv.hardware.check: ")
    assert robot.i2c.writes == []


def test_off_the_robot_every_part_says_what_is_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["--frame", str(tmp_path / "f.jpg"), "--set", "jetank.servo_port=/dev/no-tty"])
    lines = capsys.readouterr().out.splitlines()
    assert code == 1 and len(lines) == 4
    assert lines[0].startswith("motors: refused: cannot open I2C bus 1 (/dev/i2c-1)")
    assert lines[1].startswith("servos: refused: cannot open the servo bus /dev/no-tty")
    assert lines[2] == (
        'camera: refused: GStreamer has no element "nvarguscamerasrc" (JetPack\'s CSI camera '
        "source): is this the JETANK's Jetson?"
    )


def test_a_camera_frame_that_cannot_be_written_is_a_refusal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, lines = run(FakeRobot(), tmp_path / "missing-folder", capsys, "--only", "camera")
    assert code == 1
    assert (
        lines[0]
        == f"camera: refused: could not write the frame to {tmp_path}/missing-folder/frame.jpg"
    )
