"""The systemd units in deploy/systemd: systemd itself accepts them (systemd-analyze verify, with
the venv's python standing in for /opt/agv/.venv/bin/python), they restart on failure and stop
with SIGTERM, and their command lines are ones the robot loop and the camera server accept."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

UNITS = Path(__file__).resolve().parents[2] / "deploy" / "systemd"
VENV_PYTHON = "/opt/agv/.venv/bin/python"


Unit = dict[str, dict[str, list[str]]]


def read_unit(name: str) -> Unit:
    """A unit file as {section: {key: [values, in order]}} (systemd's syntax: `key=value`,
    `#` comments, a `\\` at the end of a line continues it, a key may repeat)."""
    unit: Unit = {}
    section: dict[str, list[str]] = {}
    for line in (UNITS / name).read_text().replace("\\\n", " ").splitlines():
        line = line.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("["):
            section = unit.setdefault(line.strip("[]"), {})
            continue
        key, sep, value = line.partition("=")
        assert sep, f"{name}: '{line}' is not key=value"
        section.setdefault(key.strip(), []).append(value.strip())
    return unit


def one(unit: Unit, section: str, key: str) -> str:
    """The single value of a key."""
    values = unit[section][key]
    assert len(values) == 1, f"[{section}] {key} is set {len(values)} times"
    return values[0]


def command_line(unit: Unit) -> list[str]:
    """ExecStart with the unit's own Environment= values put in for ${NAME}."""
    environment = dict(
        item.split("=", 1)
        for value in unit["Service"].get("Environment", [])
        for item in shlex.split(value)
    )
    environment |= {"AGV_EDGE_URL": "http://edge.local:8080"}  # what /etc/agv/robot.env sets
    text = re.sub(
        r"\$\{(\w+)\}", lambda m: environment[m.group(1)], one(unit, "Service", "ExecStart")
    )
    return shlex.split(text)


@pytest.mark.parametrize("name", ["agv-robot.service", "agv-camera.service"])
def test_systemd_accepts_the_unit(name: str, tmp_path: Path) -> None:
    analyze = shutil.which("systemd-analyze")
    assert analyze, "systemd-analyze (Debian's systemd package) is needed to verify the units"
    unit = tmp_path / name
    unit.write_text((UNITS / name).read_text().replace(VENV_PYTHON, sys.executable))
    done = subprocess.run(
        [analyze, "verify", str(unit)],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "SYSTEMD_LOG_LEVEL": "warning"},
    )
    # systemd-analyze also reports on units the host has installed itself: only ours counts
    ours = [line for line in done.stderr.splitlines() if name in line]
    assert ours == [] and done.returncode == 0, "\n".join(ours)


@pytest.mark.parametrize("name", ["agv-robot.service", "agv-camera.service"])
def test_the_unit_restarts_on_failure_and_stops_with_sigterm(name: str) -> None:
    unit = read_unit(name)
    assert one(unit, "Service", "Restart") == "on-failure"
    assert one(unit, "Service", "KillSignal") == "SIGTERM"
    assert 0 < int(one(unit, "Service", "TimeoutStopSec")) <= 30
    assert one(unit, "Service", "ExecStart").startswith(VENV_PYTHON + " -m agv")
    assert one(unit, "Install", "WantedBy") == "multi-user.target"


def test_the_robot_unit_does_not_drive_again_after_a_failed_job() -> None:
    unit = read_unit("agv-robot.service")
    assert one(unit, "Service", "RestartPreventExitStatus") == "1"  # a person looks first
    assert one(unit, "Service", "SuccessExitStatus") == "143"  # the exit after SIGTERM
    assert one(unit, "Service", "KillMode") == "mixed"  # SIGTERM to the loop: it stops the wheels
    groups = one(unit, "Service", "SupplementaryGroups").split()
    assert set(groups) == {"i2c", "dialout", "video"}


def test_the_robot_unit_runs_a_command_line_the_robot_loop_accepts() -> None:
    from agv.__main__ import parse_args

    argv = command_line(read_unit("agv-robot.service"))
    assert argv[:3] == [VENV_PYTHON, "-m", "agv"]
    args = parse_args(argv[3:])
    assert (args.robot, args.edge, args.jobs) == ("jetank", "http://edge.local:8080", 4)
    assert (args.config, args.out) == ("/etc/agv/robot.yaml", "/var/lib/agv/report")


def test_the_camera_unit_runs_a_command_line_the_camera_server_accepts(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from agv.camera.__main__ import main

    argv = command_line(read_unit("agv-camera.service"))
    assert argv[:3] == [VENV_PYTHON, "-m", "agv.camera"]
    assert argv[3:] == ["--backend", "picamera2", "--host", "0.0.0.0", "--port", "8000"]
    assert main(argv[3:]) == 2  # parsed; then no picamera2 on this machine
    assert "picamera2" in capsys.readouterr().err


# The robot loop on the fake JETANK (fake buses, the GStreamer camera on videotestsrc), waiting
# for an edge server that does not answer, when systemd stops the unit: SIGTERM.
SIGTERM_CHILD = """
import os, sys
import serial, smbus2
from agv.hardware.jetank import camera
from agv.hardware.jetank.fake_i2c import FakeI2CBus
from arm.fake_serial import FakeSerialPort
real_exists = os.path.exists
os.path.exists = lambda path: str(path) in ("/dev/i2c-1", "/dev/ttyTHS1") or real_exists(path)
bus = FakeI2CBus()
smbus2.SMBus = lambda number: bus
serial.Serial = lambda *args, **kwargs: FakeSerialPort()
camera.gstreamer_pipeline = lambda config: (
    "videotestsrc is-live=true ! video/x-raw,width=300,height=300,framerate=30/1 ! "
    "videoconvert ! video/x-raw,format=BGR ! appsink name=sink max-buffers=1 drop=true sync=false"
)
from agv.__main__ import main
code = main(["--robot", "jetank", "--edge", "http://127.0.0.1:9", "--jobs", "1", "--out",
             sys.argv[1], "--set", "edge_wait.total_s=60"])
print("DUTIES", [bus.duty(0x60, channel) for channel in range(4)], flush=True)
sys.exit(code)
"""


@pytest.mark.slow  # about 6 s: the robot loop starts on the fake JETANK, then is stopped
def test_sigterm_stops_the_robot_loop_with_the_status_the_unit_counts_as_clean(
    tmp_path: Path,
) -> None:
    import signal
    import time

    child = subprocess.Popen(
        [sys.executable, "-c", SIGTERM_CHILD, str(tmp_path / "report")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None
    lines = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # the loop is up once it asks the edge server
        line = child.stdout.readline()
        lines.append(line)
        if line.startswith("job 1: asking the edge server") or not line:
            break
    time.sleep(1.0)
    child.send_signal(signal.SIGTERM)
    out, err = child.communicate(timeout=10)  # TimeoutStopSec=10
    lines += out.splitlines()
    unit = read_unit("agv-robot.service")
    assert str(child.returncode) == one(unit, "Service", "SuccessExitStatus"), err[-2000:]
    assert any(line.startswith("agv: terminated (SIGTERM)") for line in lines)
    assert "DUTIES [0.0, 0.0, 0.0, 0.0]" in lines  # both motors released
