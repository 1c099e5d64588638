"""The dashboard's wiring into the robot loop: pace, operator gate, publisher, map, session."""

from __future__ import annotations

import re
import threading
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from flask import Flask, Response, request
from werkzeug.serving import make_server

from agv import _core
from agv.__main__ import main
from agv.config import AgvConfig
from agv.dashboard import Controls, Telemetry
from agv.dashboard.geometry import map_geometry
from agv.dashboard.live import tuning_from
from agv.dashboard.operator import STOP_REASON, OperatorGate, Pace
from agv.dashboard.publisher import FRAME_PERIOD_WATCHED_S, LivePublisher
from agv.edge_client import Delivery
from agv.hardware.sim import SimArm
from agv.map import default_map_path, load_map
from agv.mission.dead_reckoning import Pose
from agv.mission.observer import MissionObserver, SeenFrame, TickRecord
from agv.mission.states import MissionState, StateLog
from agv.mission.ticks import MissionAbortError, WheelCommand
from agv.sim.world import SimWorld
from agv.wiring.run import build_sim_runner
from agv.wiring.sim_session import SimSession

UNUSED_EDGE = "http://127.0.0.1:9"  # these tests never ask the edge server


class FakeClock:
    """Wall clock and sleep for Pace, moved by hand."""

    def __init__(self) -> None:
        self.now_s = 100.0
        self.slept_s: list[float] = []

    def wall(self) -> float:
        return self.now_s

    def sleep(self, s: float) -> None:
        self.slept_s.append(s)
        self.now_s += s


def test_pace_keeps_sim_time_at_speed_times_the_wall_clock() -> None:
    clock = FakeClock()
    pace = Pace(2.0, clock.wall, clock.sleep)
    pace.wait(10.0)  # anchors
    pace.wait(11.0)  # 1 sim second at 2x: 0.5 wall seconds
    assert clock.slept_s == [pytest.approx(0.5)]
    clock.now_s += 5.0  # far behind (an edge request): re-anchor, no race
    pace.wait(11.5)
    pace.wait(12.5)
    assert clock.slept_s[-1] == pytest.approx(0.5)


def test_pace_zero_never_sleeps_and_negative_is_refused() -> None:
    clock = FakeClock()
    pace = Pace(0.0, clock.wall, clock.sleep)
    pace.wait(0.0)
    pace.wait(100.0)
    assert clock.slept_s == []
    with pytest.raises(ValueError, match="-1"):
        Pace(-1.0)


class FakeWheels:
    def __init__(self) -> None:
        self.stops = 0

    def stop(self) -> None:
        self.stops += 1


def fake_runner(clock_s: list[float]) -> Any:
    """What the gate touches of a MissionRunner; the clock returns the given times in turn."""
    times = iter(clock_s)
    tuned: list[dict[str, float]] = []
    return SimpleNamespace(
        wheels=FakeWheels(),
        tuned=tuned,
        tune=lambda **values: tuned.append(values),
        robot=SimpleNamespace(clock=SimpleNamespace(now_s=lambda: next(times))),
    )


def gate_for(controls: Controls, runner: Any, laid: list[int] | None = None) -> OperatorGate:
    lay = (lambda: laid.append(1)) if laid is not None else None
    return OperatorGate(controls, Telemetry(), runner, Pace(0.0), lay)


def test_gate_passes_while_running_and_holds_a_pause_until_resume() -> None:
    controls = Controls()
    runner = fake_runner([5.0, 7.5])
    gate = gate_for(controls, runner)
    assert gate() == 0.0 and runner.wheels.stops == 0
    controls.command("pause")
    threading.Timer(0.05, controls.command, args=("resume",)).start()
    assert gate() == 2.5  # the clock seconds it held (the hardware's wall clock ran on)
    assert runner.wheels.stops == 1
    assert not gate.telemetry.snapshot()["holding"]


def test_gate_stop_stops_the_wheels_and_aborts_with_the_reason() -> None:
    controls = Controls()
    runner = fake_runner([1.0])
    gate = gate_for(controls, runner)
    controls.command("stop")
    with pytest.raises(MissionAbortError, match="stopped by the operator"):
        gate()
    assert runner.wheels.stops == 1 and STOP_REASON.startswith("stopped by the operator")
    assert gate.telemetry.snapshot()["wheels"] == {"left": 0.0, "right": 0.0}


def test_gate_applies_tuning_and_lay_requests_at_the_next_tick() -> None:
    controls = Controls(tuning_from(AgvConfig()))
    runner = fake_runner([])
    laid: list[int] = []
    gate = gate_for(controls, runner, laid)
    gate()
    assert runner.tuned == [] and laid == []
    controls.update_tuning({"kp": 1.5, "kd": 0.25, "cruise_speed_mm_s": 90.0})
    controls.request_lay_area()
    controls.request_lay_area()
    gate()
    assert runner.tuned == [{"kp": 1.5, "ki": 0.0, "kd": 0.25, "cruise_speed_mm_s": 90.0}]
    assert laid == [1, 1]
    gate()  # the same tuning version: not applied again
    assert len(runner.tuned) == 1


def test_gate_says_so_on_the_page_when_the_runner_refuses_a_tuning() -> None:
    """A start value from the configuration file outside its tuning range (the sliders start
    there): the runner refuses the whole tuning, the page says why, the run goes on."""
    config = AgvConfig()
    config.control.kd = 9.0
    runner = build_sim_runner(config, SimWorld(None, seed=0), UNUSED_EDGE)
    controls = Controls(tuning_from(config))
    gate = gate_for(controls, runner)
    controls.update_tuning({"kp": 1.5})
    assert gate() == 0.0
    assert (config.control.kp, config.control.kd) == (1.0, 9.0)  # nothing changed
    notes = [event["reason"] for event in gate.telemetry.snapshot()["events"]]
    refused = r"tuning not applied: control\.kd=9\.0 is outside \[0(\.0)?, 5(\.0)?\]"
    assert any(re.fullmatch(refused, note) for note in notes), notes


def test_map_geometry_is_the_cell_frame_of_the_default_map() -> None:
    geometry = map_geometry(load_map(default_map_path()))
    assert len(geometry["paths"]) == 7 and len(geometry["markers"]) == 10
    assert geometry["markers"][0] == [0.0, 0.0] and geometry["markers"][9] == [1120.0, 280.0]
    assert [d["x_min_mm"] for d in geometry["destinations"]] == [0.0, 280.0, 560.0, 840.0]
    assert geometry["source"][1] < 0.0  # paths and source at y < 0, the far row at y = 280
    x0, y0, x1, y1 = geometry["bounds_mm"]
    assert x0 < -420.0 and y0 < -400.0 and x1 > 1120.0 and y1 > 280.0


def serve_png(png: bytes, token: str = "") -> tuple[str, Any]:
    """A stand-in edge server with one logged request's drawing (real HTTP on loopback);
    with a token, only a request carrying it gets the drawing."""
    app = Flask("edge-stand-in")

    def drawing() -> Response:
        if token and request.headers.get("Authorization") != f"Bearer {token}":
            return Response("{}", status=401, mimetype="application/json")
        return Response(png, mimetype="image/png")

    app.add_url_rule("/v1/requests/r-1/visualization", "viz", drawing)
    server = make_server("127.0.0.1", 0, app, threaded=True)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return f"http://127.0.0.1:{server.server_port}", server


class ObservedRunner:
    """What the publisher touches of a MissionRunner: observe (the observer is kept here)."""

    def __init__(self) -> None:
        self.observers: list[MissionObserver] = []

    def observe(self, observer: MissionObserver) -> None:
        self.observers.append(observer)


def tape_frame(t_s: float) -> SeenFrame:
    """A frame with a tape down the middle as the runner hands it on, with its observation."""
    image = np.full((300, 300, 3), 200, np.uint8)
    image[:, 140:160] = 20
    pipeline = _core.LinePipeline(_core.LineParams())
    return SeenFrame(t_s, image, pipeline.process(image), pipeline.draw_overlay)


def publisher_runner() -> Any:
    return ObservedRunner()


def test_publisher_sends_ticks_frames_states_and_the_remote_drawing() -> None:
    url, server = serve_png(b"\x89PNG-drawing")
    try:
        telemetry, runner, wall = Telemetry(), publisher_runner(), [0.0]
        truth = Pose(10.0, -400.0, 0.0)
        publisher = LivePublisher(telemetry, runner, url, lambda: truth, lambda: wall[0])
        publisher.attach()
        assert runner.observers == [publisher]
        telemetry.note_viewer()
        frame = tape_frame(1.0)
        record = TickRecord(1.0, Pose(12.0, -401.0, 0.1), WheelCommand(0.6, 0.5), frame.observation)
        for _ in range(2):  # the same wall instant: no second JPEG
            publisher.on_tick(record)
            publisher.on_frame(frame)
        snap = telemetry.snapshot()
        assert snap["frame_seq"] == 1 and snap["samples"][-1][2:] == [0.6, 0.5]
        assert snap["pose"]["x_mm"] == 10.0 and snap["estimate"]["x_mm"] == 12.0
        assert snap["observation"]["path_found"] is True
        wall[0] += FRAME_PERIOD_WATCHED_S
        publisher.on_frame(frame)
        jpeg = telemetry.wait_frame(1, 0.0)[1]
        assert jpeg is not None and jpeg[:2] == b"\xff\xd8"
        log = StateLog()
        log.listeners.append(publisher.on_state)
        log.change(2.0, 1, MissionState.PICK, "at the source")
        publisher.on_delivery(Delivery(3, 700.0, 150.0, 40.0, 0.9, "r-1"))
        publisher.close()
        snap = telemetry.snapshot()
        assert snap["mission_state"] == "pick" and snap["events"][-1]["t_s"] == 2.0
        assert snap["job"]["number"] == 1 and snap["job"]["destination"] == 3
        assert telemetry.remote_image() == (1, b"\x89PNG-drawing")
    finally:
        server.shutdown()


class StubWorld:
    """What SimSession.lay_requested_area touches of a SimWorld."""

    def __init__(self) -> None:
        self.cell_map = load_map(default_map_path())
        self.laid: list[int] = []
        self.cleared = 0

    def lay_drop_area(self, k: int, rng: np.random.Generator) -> str:
        self.laid.append(k)
        return f"area in {k}"

    def clear_objects(self) -> None:
        self.cleared += 1


def test_requested_areas_go_to_unserved_destinations_first() -> None:
    world: Any = StubWorld()
    no: Any = None
    arm = SimArm(world, no, no)
    runner: Any = SimpleNamespace(tick_listeners=[], robot=SimpleNamespace(arm=arm))
    session = SimSession(world, runner, seed=0)
    session.served = {1, 2}
    rng = np.random.default_rng(0)
    first, second = session.lay_requested_area(rng), session.lay_requested_area(rng)
    assert {first, second} == {3, 4} and world.cleared == 0
    assert session.requested_areas == {first: f"area in {first}", second: f"area in {second}"}
    third = session.lay_requested_area(rng)  # every free one waits already: reuse a free one
    assert third in (3, 4)
    session.served, session._current_k = {1, 2, 3}, 4  # job under way to 4: not there
    assert {session.lay_requested_area(rng) for _ in range(6)} <= {1, 2, 3}
    assert world.cleared > 0  # laying in a served destination clears the placed objects


@pytest.mark.slow
def test_dashboard_run_starts_at_once_and_ends_after_the_linger(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        ["--jobs", "1", "--out", str(tmp_path), "--dashboard", "--dashboard-port", "0",
         "--dashboard-start", "--dashboard-speed", "0", "--dashboard-linger", "0"]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    assert "agv: dashboard at http://127.0.0.1:" in out and "(starting at once)" in out
    assert "delivered 1/1" in out and "the dashboard stays at" in out


def test_bad_dashboard_options_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--dashboard", "--dashboard-speed", "-2"]) == 2
    assert "--dashboard-speed -2.0" in capsys.readouterr().err


@pytest.mark.slow
def test_stop_before_start_runs_no_job_and_exits_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import requests

    import agv.__main__ as cli

    said: list[str] = []

    def say(message: str) -> None:
        said.append(message)
        if message.startswith("agv: dashboard at "):
            url = message.split()[3]
            assert requests.get(url + "api/state", timeout=5).json()["run_state"] == "waiting"
            assert requests.post(url + "api/control", json={"action": "stop"}, timeout=5).ok

    monkeypatch.setattr(cli, "say", say)
    code = main(
        ["--jobs", "2", "--out", str(tmp_path), "--dashboard", "--dashboard-port", "0",
         "--dashboard-linger", "0"]
    )  # fmt: skip
    out = "\n".join(said)
    assert code == 1, out
    assert "delivered 0/0" in out and "(press Start on the page)" in out


@pytest.mark.parametrize(("token", "drawn"), [("s3cret", True), ("", False)])
def test_publisher_sends_the_edge_token_for_the_drawing(token: str, drawn: bool) -> None:
    url, server = serve_png(b"\x89PNG-drawing", token="s3cret")
    try:
        telemetry, runner = Telemetry(), publisher_runner()
        publisher = LivePublisher(telemetry, runner, url, None, api_token=token)
        publisher.attach()
        publisher.on_delivery(Delivery(3, 700.0, 150.0, 40.0, 0.9, "r-1"))
        publisher.close()
        assert telemetry.remote_image() == ((1, b"\x89PNG-drawing") if drawn else (0, None))
    finally:
        server.shutdown()


def test_publisher_refuses_a_drawing_past_its_size_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """Before: the drawing was read whole into memory, whatever its size."""
    from agv.dashboard import publisher as publisher_module

    monkeypatch.setattr(publisher_module, "MAX_REMOTE_PNG_BYTES", 1000)
    url, server = serve_png(b"\x89PNG" + b"x" * 5000)
    try:
        telemetry, runner = Telemetry(), publisher_runner()
        publisher = LivePublisher(telemetry, runner, url, None)
        publisher.attach()
        publisher.on_delivery(Delivery(3, 700.0, 150.0, 40.0, 0.9, "r-1"))
        publisher.close()
        assert telemetry.remote_image() == (0, None)
    finally:
        server.shutdown()


def test_publisher_fills_a_row_per_finished_job_and_the_report_refines_it() -> None:
    """Before: the outcome of job 1 disappeared when job 2 started."""
    telemetry, runner = Telemetry(), publisher_runner()
    publisher = LivePublisher(telemetry, runner, UNUSED_EDGE, None)
    log = StateLog()
    log.listeners.append(publisher.on_state)
    log.change(2.0, 1, MissionState.PICK, "at the source")
    publisher._job.update(destination=3, drop_point_mm=[700.0, 150.0])  # as on_delivery does
    log.change(40.25, 1, MissionState.DONE, "back at the source")
    log.change(40.25, 2, MissionState.PICK, "at the source")
    log.change(43.0, 2, MissionState.ABORTED, "stopped by the operator (dashboard)")
    rows = telemetry.snapshot()["jobs"]
    assert rows == [
        {"number": 1, "destination": 3, "drop_point_mm": [700.0, 150.0],
         "placement_error_mm": None, "job_time_s": 38.2, "delivered": True,
         "outcome": "delivered"},
        {"number": 2, "destination": None, "drop_point_mm": None, "placement_error_mm": None,
         "job_time_s": 2.8, "delivered": False,
         "outcome": "failed: stopped by the operator (dashboard)"},
    ]  # fmt: skip
    # the simulation's report of job 1: the truth's placement error and verdict
    entry = {"index": 1, "destination": 3, "drop_point_mm": {"x": 700.04, "y": 149.96},
             "placement_error_mm": 2.345, "job_time_s": 38.25, "delivered": False,
             "reason": "object not inside the drop area"}  # fmt: skip
    publisher.on_job_report(entry)
    first = telemetry.job_results()[0]
    assert first["placement_error_mm"] == 2.3 and first["drop_point_mm"] == [700.0, 150.0]
    assert first["outcome"] == "failed: object not inside the drop area"
    assert len(telemetry.job_results()) == 2


@pytest.mark.parametrize("stopped", [False, True])
def test_the_end_of_the_run_is_shown_and_refuses_later_commands(stopped: bool) -> None:
    from agv.dashboard.controls import CommandRefusedError, RunState
    from agv.dashboard.live import DashboardOptions, LiveDashboard

    live = LiveDashboard(AgvConfig(), load_map(default_map_path()), UNUSED_EDGE, DashboardOptions())
    live.controls.command("start")
    if stopped:
        live.controls.command("stop")
    for n, delivered in ((1, True), (2, not stopped)):
        live.telemetry.publish_job_result({"number": n, "delivered": delivered})
    live.jobs_over()  # the jobs are over, the report is being written: commands refused already
    assert live.controls.run_state is RunState.FINISHED
    assert live.telemetry.snapshot()["finished"].endswith("(writing the report)")
    live.finished("exit code 1" if stopped else "exit code 0")
    assert live.controls.run_state is RunState.FINISHED
    text = live.telemetry.snapshot()["finished"]
    if stopped:
        assert text == "Run finished: delivered 1/2 jobs, stopped by the operator (exit code 1)"
    else:
        assert text == "Run finished: delivered 2/2 jobs (exit code 0)"
    with pytest.raises(CommandRefusedError, match="the run is over"):
        live.controls.command("pause")
