"""`python -m agv --vda5050 URL --serial NAME`: the simulated robot as a VDA 5050 AGV in its own
process, with its broker password from a file: ONLINE at start, an order with pick and drop
carried out, OFFLINE and exit code 143 on SIGTERM; bad options refused in one line, exit 2."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from harness.scripted_master import ScriptedMaster, action, status

from agv.map import default_map_path, load_map
from agv.vda5050.broker import Broker, free_port

CELL = load_map(default_map_path())


def agv(*args: str) -> list[str]:
    return [sys.executable, "-m", "agv", *args]


@pytest.mark.slow
def test_the_robot_process_serves_orders_and_goes_offline_on_sigterm(tmp_path: Path) -> None:
    with Broker(["agv-7"]) as access:
        secret = tmp_path / "agv-7.password"
        secret.write_text(access.passwords["agv-7"] + "\n")
        master = ScriptedMaster(access, CELL, "agv-7")
        robot = subprocess.Popen(
            agv("--vda5050", access.url, "--serial", "agv-7", "--broker-credentials", str(secret),
                "--out", str(tmp_path / "out")),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        try:
            master.until(lambda s: s["lastNodeId"] == "S", timeout_s=90)
            assert master.last["connection"]["connectionState"] == "ONLINE"
            master.order(
                "o1",
                0,
                ["S", "J1", "T1"],
                released=3,
                actions={
                    "S": [action("p", "pick")],
                    "T1": [action("d", "drop", dropPointX=0.15, dropPointY=0.12)],
                },
            )
            done = master.until(lambda s: status(s, "d") in ("FINISHED", "FAILED"), timeout_s=120)
            assert status(done, "d") == "FINISHED", done["errors"]
            robot.send_signal(signal.SIGTERM)
            out, _ = robot.communicate(timeout=30)
            assert robot.returncode == 143, out
            deadline = time.monotonic() + 5
            while master.last["connection"]["connectionState"] != "OFFLINE":
                assert time.monotonic() < deadline, master.last["connection"]
                time.sleep(0.05)
            assert "VDA 5050 AGV agv-7 on mqtt://" in out and "uagv/v2/agv-edge/agv-7/order" in out
        finally:
            robot.kill()
            robot.wait()
            master.link.close()
    assert master.invalid == []


@pytest.mark.parametrize(
    ("args", "phrase"),
    [
        (["--vda5050", "http://127.0.0.1:1883"], "--vda5050: broker URL"),
        (["--vda5050", "mqtt://127.0.0.1:1883", "--serial", "agv/1"], "--serial: serial number"),
        (
            ["--vda5050", "mqtt://127.0.0.1:1883", "--broker-credentials", "/nonexistent/pw"],
            "--broker-credentials",
        ),
        (["--vda5050", "mqtt://127.0.0.1:1883", "--dashboard"], "choose one"),
    ],
)
def test_bad_vda5050_options_are_one_line_and_exit_2(args: list[str], phrase: str) -> None:
    done = subprocess.run(agv(*args), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1 and phrase in done.stderr


@pytest.mark.slow
def test_a_broker_that_is_not_there_is_a_clear_refusal(tmp_path: Path) -> None:
    url = f"mqtt://127.0.0.1:{free_port()}"
    done = subprocess.run(agv("--vda5050", url, "--out", str(tmp_path)), capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2, done.stdout + done.stderr
    assert "cannot start" in done.stderr and "unreachable" in done.stderr
