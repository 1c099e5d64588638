"""Every user error of `python -m agv` is one line on stderr naming the key (or option), the
value and what is allowed, with exit code 2, before any server starts: one test per kind of
mistake, through main() (nothing starts, so they are fast) and once through the real command."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import pytest

from agv.__main__ import main
from agv.map import default_map_path

STARTED = "starting the simulated cell"  # the first line of a run that starts servers


def refused(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run main(argv), assert exit code 2, one stderr line and no start; return that line."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert STARTED not in out and "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ("control.rate_hz=0", ["control.rate_hz=0.0", "[1, 1000]"]),
        ("control.kp=.nan", ["control.kp=nan", "finite", "[0, 5]"]),
        ("watchdog.timeout_s=-1", ["watchdog.timeout_s=-1.0", "> 0"]),
        ("control.kp=[", ["control.kp='['", "not valid YAML", "line 1, column 2"]),
        ("sim.drive.slip=1.2", ["sim.drive.slip=1.2", "[0, 1)"]),
        ("run.robot=tank", ["run.robot='tank'", "sim, jetank"]),
        ("control.gain=2", ["unknown config key 'control.gain'", "known here"]),
    ],
)
def test_a_bad_set_value_names_the_key_the_value_and_the_rule(
    setting: str, words: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = refused(capsys, ["--set", setting, "--out", str(tmp_path)])
    assert line.startswith(f"agv: --set {setting.split('=')[0]}")
    for word in words:
        assert word in line


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--jobs", "0"], ["--jobs 0", "run.jobs=0", "[1, 1000]"]),
        (["--jobs", "-3"], ["--jobs -3", "run.jobs=-3", "[1, 1000]"]),
        (["--out", "/proc/nope"], ["--out /proc/nope", "cannot write the report"]),
        (["--edge", "localhost:8080"], ["--edge localhost:8080", "http://HOST:PORT"]),
        (["--seed", "-1"], ["--seed -1", "run.seed=-1", ">= 0"]),
        (["--dashboard", "--dashboard-port", "70000"], ["--dashboard-port 70000", "0..65535"]),
        (["--dashboard", "--dashboard-speed", "nan"], ["--dashboard-speed nan", ">= 0"]),
        (["--dashboard", "--dashboard-linger", "-5"], ["--dashboard-linger -5.0", ">= 0"]),
    ],
)
def test_a_bad_option_names_the_option(
    argv: list[str], words: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    line = refused(capsys, argv)
    for word in words:
        assert word in line


def test_a_usage_error_is_one_line_too(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--jobs", "many"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--jobs: invalid int value: 'many'" in err


def test_a_map_error_is_its_last_line_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = default_map_path().read_text().replace("{points: [J2, T2]}", "{points: [J2, T9]}")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    line = refused(capsys, ["--map", str(bad), "--out", str(tmp_path)])
    assert line == f"agv: --map {bad}: line 24, paths[5].points[1]: unknown node 'T9'"
    missing = tmp_path / "missing.yaml"
    line = refused(capsys, ["--map", str(missing), "--out", str(tmp_path)])
    assert line == f"agv: --map {missing}: cannot read it: No such file or directory"


def test_a_config_file_error_names_the_file_and_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    negative = tmp_path / "negative.yaml"
    negative.write_text("control:\n  cruise_speed_mm_s: -150\n")
    line = refused(capsys, ["--config", str(negative), "--out", str(tmp_path)])
    assert line == (
        f"agv: config file {negative}: control.cruise_speed_mm_s=-150.0 is outside [0, 250]"
    )
    broken = tmp_path / "broken.yaml"
    broken.write_text("control:\n  kp: [1\n")
    line = refused(capsys, ["--config", str(broken), "--out", str(tmp_path)])
    assert f"config file {broken} is not valid YAML: line 3" in line
    assert "<unicode string>" not in line


def test_keys_that_do_nothing_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for setting in ("sim.lighting={exposure: 2}", "arm.stow_rad=[0, 1, -1]", "sim.realtime=true"):
        line = refused(capsys, ["--set", setting, "--out", str(tmp_path)])
        assert f"'{setting.split('=')[0]}' cannot be set" in line


def test_a_busy_dashboard_port_is_named_before_anything_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        line = refused(
            capsys, ["--dashboard", "--dashboard-port", str(port), "--out", str(tmp_path)]
        )
    assert f"--dashboard-port {port}: 127.0.0.1:{port} is in use" in line
    assert "--dashboard-port 0" in line


def test_jetank_without_its_hardware_says_so_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    line = refused(capsys, ["--robot", "jetank", "--edge", "http://127.0.0.1:9"])
    assert "no /dev/i2c-1 (jetank.i2c_bus=1)" in line and "is this the JETANK?" in line


@pytest.fixture
def edge_with_layout_280() -> Iterator[str]:
    """A stand-in edge server whose /healthz reports the default 280 mm layout."""
    body = json.dumps(
        {
            "status": "ok",
            "layout": {
                "marker_spacing_mm": 280.0,
                "marker_columns": 5,
                "marker_radius_mm": 15.0,
                "destinations": 4,
            },
        }
    ).encode()

    class Health(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 -- the http.server hook's name
            self.send_response(200 if self.path == "/healthz" else 404)
            self.send_header("Content-Type", "application/json")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *_: object) -> None:
            pass

    server = HTTPServer(("127.0.0.1", 0), Health)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def test_an_edge_server_of_another_layout_is_refused_naming_both_values(
    edge_with_layout_280: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    map_260 = tmp_path / "m260.yaml"
    map_260.write_text(
        default_map_path().read_text().replace("marker_spacing_mm: 280", "marker_spacing_mm: 260")
    )
    argv = ["--edge", edge_with_layout_280, "--map", str(map_260), "--out", str(tmp_path)]
    line = refused(capsys, argv)
    assert f"--edge {edge_with_layout_280}: its cell layout is not the map's" in line
    assert "marker_spacing_mm: map 260, edge server 280.0" in line
    assert "marker_columns" not in line  # only what differs


def test_the_real_command_prints_one_line_and_exits_2() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "agv", "--set", "control.rate_hz=0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == (
        "agv: --set control.rate_hz=0: control.rate_hz=0.0 is outside [1, 1000]\n"
    )
    assert done.stdout == ""


def test_an_external_edge_server_in_the_sim_is_noted(
    edge_with_layout_280: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from agv.__main__ import check_named_edge
    from agv.config import AgvConfig, apply_overrides

    config = apply_overrides(AgvConfig(), [f"run.edge_url={edge_with_layout_280}"])
    check_named_edge(config)  # the default map's layout: 280 mm, as the server's
    out = capsys.readouterr().out
    assert out == (
        f"agv: note: the edge server at {edge_with_layout_280} photographs with its own camera, "
        "not the simulated one: its answers are about the cell that camera sees\n"
    )
    silent = apply_overrides(config, ["run.edge_url=http://127.0.0.1:9"])  # nothing answers
    check_named_edge(silent)
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("agv: note: the cell layout of the edge server at http://127.0.0.1:9")
    assert "is not checked: it does not answer on /healthz now" in first


def test_a_part_that_cannot_start_is_one_line_on_stderr(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from agv.wiring import system

    def broken(*_: object, **__: object) -> None:
        raise system.StartupError("edge server exited with code 2: no model\n  (its log: x)")

    monkeypatch.setattr(system, "start_system", broken)
    code = main(["--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 2
    assert err == "agv: cannot start: edge server exited with code 2: no model (its log: x)\n"
    assert "cannot start" not in out


def test_the_help_lists_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "2 nothing could start" in " ".join(capsys.readouterr().out.split())


def test_an_environment_value_names_its_variable(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("EDGE_MIN_CONFIDENCE", "70")
    line = refused(capsys, [])
    assert line == "agv: EDGE_MIN_CONFIDENCE='70' (edge.min_confidence) must be in [0, 1]"


def test_an_external_camera_in_the_sim_is_noted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from agv.wiring import system

    def stop_here(*_: object, **__: object) -> None:
        raise system.StartupError("stopped by the test")

    monkeypatch.setattr(system, "start_system", stop_here)
    assert main(["--camera", "http://127.0.0.1:9", "--out", str(tmp_path)]) == 2
    out = capsys.readouterr().out
    assert "agv: note: the edge server photographs with the camera at http://127.0.0.1:9" in out
