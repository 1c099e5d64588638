"""The sim backend over a real SimWorld, and the JETANK backend's clear errors without hardware."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv.config import AgvConfig, GstCameraConfig, apply_overrides
from agv.hardware.interface import HardwareError
from agv.hardware.jetank.backend import make_jetank_robot, open_motor_hat
from agv.hardware.jetank.camera import OpenCvCamera, gstreamer_pipeline
from agv.hardware.sim import make_sim_robot
from agv.mission.placement import ArmPlanner
from agv.sim.world import SimWorld


def sim_parts(seed: int = 0):
    world = SimWorld(None, seed=seed)
    config = AgvConfig()
    planner = ArmPlanner(config.arm, config.placement)
    return world, planner, make_sim_robot(world, planner.forward_mm)


def test_sim_clock_steps_the_world_and_wheels_drive_it() -> None:
    world, _, robot = sim_parts()
    x0 = world.pose.x_mm
    robot.wheels.set(0.5, 0.5)
    robot.clock.sleep_until(2.0)
    assert robot.clock.now_s() == pytest.approx(2.0)
    # 0.5 x 250 mm/s for 2 s, less the 0.08 s motor lag
    assert world.pose.x_mm - x0 == pytest.approx(125.0 * (2.0 - 0.08), rel=0.02)
    robot.wheels.stop()
    robot.clock.sleep_until(1.0)  # the past: nothing happens
    assert robot.clock.now_s() == pytest.approx(2.0)


def test_sim_camera_stamps_frames_with_the_sim_time() -> None:
    _, _, robot = sim_parts()
    robot.clock.sleep_until(0.5)
    frame = robot.camera.read()
    assert frame.image_bgr.shape == (300, 300, 3) and frame.image_bgr.dtype == np.uint8
    assert frame.timestamp_s == pytest.approx(0.5)
    assert robot.camera.read().sequence == frame.sequence + 1


def test_sim_arm_places_the_object_where_the_ik_put_the_gripper() -> None:
    world, planner, robot = sim_parts()
    world.set_pose(100.0, -200.0, math.pi / 2)  # facing +y: the robot's left is the cell's +x
    planner.pick(robot.arm)
    assert robot.arm.holding
    t0 = robot.clock.now_s()
    planner.place(robot.arm, 200.0, 30.0)
    assert robot.clock.now_s() > t0 + 1.0  # the trajectories took their time
    placed = world.objects[-1]
    assert placed.target_mm == pytest.approx((100.0 + 30.0, -200.0 + 200.0), abs=0.01)
    assert math.dist(placed.placed_mm, placed.target_mm) < 5.0  # the sim's release scatter


def test_gstreamer_pipeline_keeps_only_the_newest_buffer() -> None:
    pipeline = gstreamer_pipeline(GstCameraConfig(sensor_id=1))
    assert pipeline.startswith("nvarguscamerasrc sensor-id=1 ! ")
    assert "width=(int)300, height=(int)300, format=(string)BGRx" in pipeline
    assert pipeline.endswith("appsink name=sink max-buffers=1 drop=true sync=false")


class ClosedCapture:
    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return False


def test_camera_that_does_not_open_is_a_hardware_error() -> None:
    with pytest.raises(HardwareError, match="nvarguscamerasrc sensor-id=0"):
        OpenCvCamera(GstCameraConfig(), capture=ClosedCapture())


class SilentBus:
    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        raise OSError(121, "Remote I/O error")

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        raise OSError(121, "Remote I/O error")


def test_missing_motor_driver_is_named_by_its_address() -> None:
    with pytest.raises(HardwareError, match="0x60 on bus 1"):
        open_motor_hat(AgvConfig().jetank, bus=SilentBus())


def test_jetank_backend_without_hardware_fails_clearly() -> None:
    config = apply_overrides(AgvConfig(), ["jetank.i2c_bus=97"])
    with pytest.raises(HardwareError, match="I2C bus 97"):
        make_jetank_robot(config.jetank, config.arm)


class OpenRobot:
    """A robot whose hardware opened; records whether the run closed it again."""

    camera = None
    closed = False

    def close(self) -> None:
        self.closed = True


def test_jetank_run_closes_the_robot_when_setup_fails_after_it_opened(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Before: a failure between opening the robot and the job loop left motors and buses open."""
    from agv.hardware.jetank import backend
    from agv.wiring import run

    robot = OpenRobot()
    monkeypatch.setattr(backend, "make_jetank_robot", lambda _jetank, _arm, _say: robot)

    def no_runner(*_args: object) -> None:
        raise HardwareError("servo bus /dev/ttyTHS1 answered nothing")

    monkeypatch.setattr(run, "make_runner", no_runner)
    with pytest.raises(HardwareError, match="ttyTHS1"):
        run.run_jetank(AgvConfig(), "http://127.0.0.1:9", lambda _text: None)
    assert robot.closed
