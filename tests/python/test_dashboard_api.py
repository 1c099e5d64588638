"""The dashboard's HTTP API: state, controls, tuning and images, through Flask's test client."""

import socket
from pathlib import Path

import pytest
import requests
import yaml
from flask.testing import FlaskClient

from agv.dashboard import (
    Controls,
    ControlSample,
    DashboardContext,
    RunState,
    Telemetry,
    create_dashboard_app,
)
from agv.dashboard.app import DashboardServer

MAP = {"bounds_mm": [0, -600, 1120, 300], "paths": [[[0, -600], [0, 0]]], "markers": [[0, 0]]}


@pytest.fixture
def ctx(tmp_path: Path) -> DashboardContext:
    return DashboardContext(Telemetry(), Controls(), MAP, config_path=tmp_path / "agv.yaml")


@pytest.fixture
def client(ctx: DashboardContext) -> FlaskClient:
    return create_dashboard_app(ctx).test_client()


def test_state_reports_published_values(ctx: DashboardContext, client: FlaskClient) -> None:
    ctx.telemetry.publish_state("follow_path", "route planned to destination 3")
    ctx.telemetry.publish_control(ControlSample(1.5, 0.25, 0.6, 0.4), {"error": 0.25})
    ctx.telemetry.publish_pose(10.0, -300.0, 1.57, source="true")
    state = client.get("/api/state").get_json()
    assert state["mission_state"] == "follow_path"
    assert state["state_reason"] == "route planned to destination 3"
    assert state["samples"] == [[1.5, 0.25, 0.6, 0.4]]
    assert state["wheels"] == {"left": 0.6, "right": 0.4}
    assert state["pose"]["y_mm"] == -300.0
    assert state["run_state"] == "running"


def test_state_returns_only_new_samples(ctx: DashboardContext, client: FlaskClient) -> None:
    for i in range(5):
        ctx.telemetry.publish_control(ControlSample(i / 30, 0.0, 0.5, 0.5), {})
    first = client.get("/api/state").get_json()
    assert len(first["samples"]) == 5
    ctx.telemetry.publish_control(ControlSample(0.2, 0.1, 0.5, 0.5), {})
    second = client.get(f"/api/state?since={first['sample_seq']}").get_json()
    assert [s[1] for s in second["samples"]] == [0.1]


@pytest.mark.parametrize("since", ["-1", "abc"])
def test_bad_since_is_a_400(client: FlaskClient, since: str) -> None:
    response = client.get(f"/api/state?since={since}")
    assert response.status_code == 400
    assert response.get_json()["error"]["code"] == "bad_parameter"


def test_stop_is_final_and_pause_resumes(ctx: DashboardContext, client: FlaskClient) -> None:
    def send(action: str) -> tuple[int, str]:
        answer = client.post("/api/control", json={"action": action})
        body = answer.get_json()
        return answer.status_code, str(body.get("run_state") or body["error"]["code"])

    sent = [send(a) for a in ("pause", "pause", "resume", "stop", "stop", "start", "resume")]
    assert sent == [
        (200, "paused"),
        (200, "paused"),  # asked again: already so
        (200, "running"),
        (200, "stopped"),
        (200, "stopped"),
        (409, "not_now"),  # a stop is final
        (409, "not_now"),
    ]
    assert ctx.controls.run_state is RunState.STOPPED


def test_unknown_action_is_a_400(client: FlaskClient) -> None:
    response = client.post("/api/control", json={"action": "fly"})
    assert response.status_code == 400
    assert "fly" in response.get_json()["error"]["message"]


def test_lay_area_only_in_simulation(ctx: DashboardContext, client: FlaskClient) -> None:
    assert client.post("/api/control", json={"action": "lay_area"}).get_json() == {
        "pending_lay_area": 1
    }
    assert ctx.controls.take_lay_area_requests() == 1
    ctx.simulated = False
    assert client.post("/api/control", json={"action": "lay_area"}).status_code == 400


def test_tuning_takes_effect_and_is_validated(ctx: DashboardContext, client: FlaskClient) -> None:
    version_before, _ = ctx.controls.tuning()
    assert (
        client.post("/api/tuning", json={"kp": 1.4, "cruise_speed_mm_s": 120.0}).status_code == 200
    )
    version, tuning = ctx.controls.tuning()
    assert version == version_before + 1
    assert (tuning.kp, tuning.kd, tuning.cruise_speed_mm_s) == (1.4, 1.0, 120.0)
    bad = client.post("/api/tuning", json={"kp": 9})
    assert bad.status_code == 400
    assert "kp=9.0 is outside" in bad.get_json()["error"]["message"]
    assert client.post("/api/tuning", json={"gain": 1}).status_code == 400
    assert client.post("/api/tuning", json={"kd": "x"}).status_code == 400
    assert ctx.controls.tuning()[1].kp == 1.4


def test_tuning_is_saved_into_the_config_file(ctx: DashboardContext, client: FlaskClient) -> None:
    assert ctx.config_path is not None
    ctx.config_path.write_text("seed: 7\ncontrol:\n  kp: 1.0\n")
    client.post("/api/tuning", json={"kd": 0.5})
    assert client.post("/api/tuning/save").status_code == 200
    saved = yaml.safe_load(ctx.config_path.read_text())
    assert saved["seed"] == 7
    assert saved["control"]["kd"] == 0.5


def test_images_404_until_published_then_served(ctx: DashboardContext, client: FlaskClient) -> None:
    assert client.get("/frame.jpg").status_code == 404
    assert client.get("/remote.png").status_code == 404
    ctx.telemetry.publish_frame(b"\xff\xd8fake-jpeg")
    ctx.telemetry.publish_remote_image(b"\x89PNGfake")
    frame = client.get("/frame.jpg")
    assert frame.mimetype == "image/jpeg" and frame.data == b"\xff\xd8fake-jpeg"
    assert client.get("/remote.png").data == b"\x89PNGfake"


def test_page_and_map_are_served(client: FlaskClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and b"AGV dashboard" in page.data
    page.close()
    assert client.get("/api/map").get_json()["map"] == MAP


def test_path_is_sent_in_increments(ctx: DashboardContext, client: FlaskClient) -> None:
    for i in range(4):
        ctx.telemetry.publish_pose(10.0 * i, -400.0, 0.0, source="true")
    first = client.get("/api/path").get_json()
    assert first["count"] == 4 and first["points"][-1] == [30.0, -400.0]
    ctx.telemetry.publish_pose(40.0, -400.0, 0.0, source="true")
    assert client.get("/api/path?since=4").get_json() == {"count": 5, "points": [[40.0, -400.0]]}
    assert client.get("/api/path?since=-1").status_code == 400


def test_a_missing_error_is_null_not_nan(ctx: DashboardContext, client: FlaskClient) -> None:
    ctx.telemetry.publish_control(ControlSample(0.1, float("nan"), 0.2, 0.2), {})
    assert b"NaN" not in client.get("/api/state").data
    assert client.get("/api/state").get_json()["samples"][0][1] is None


def test_saving_into_a_toml_file_is_refused_by_name(tmp_path: Path) -> None:
    ctx = DashboardContext(Telemetry(), Controls(), MAP, config_path=tmp_path / "agv.toml")
    answer = create_dashboard_app(ctx).test_client().post("/api/tuning/save")
    assert answer.status_code == 400 and "agv.toml" in answer.get_json()["error"]["message"]


def test_a_saved_tuning_loads_back_as_the_config(
    ctx: DashboardContext, client: FlaskClient
) -> None:
    from agv.config import load_config

    assert ctx.config_path is not None
    client.post("/api/tuning", json={"kp": 1.25, "cruise_speed_mm_s": 110.0})
    client.post("/api/tuning/save")
    control = load_config(ctx.config_path).control
    assert (control.kp, control.kd, control.cruise_speed_mm_s) == (1.25, 1.0, 110.0)


def test_stopped_server_frees_its_port(ctx: DashboardContext) -> None:
    """stop() closes the listening socket (werkzeug's serve_forever does it on shutdown)."""
    server = DashboardServer(ctx)
    port = int(server.url.rsplit(":", 1)[1].strip("/"))
    assert requests.get(f"{server.url}api/state", timeout=5).status_code == 200
    server.stop()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen()


def test_an_oversized_body_is_a_json_413(client: FlaskClient) -> None:
    """Before: the app had no body limit; a huge POST was read whole into memory."""
    huge = '{"kp": 1.0, "pad": "' + "x" * (200 * 1024) + '"}'
    answer = client.post("/api/tuning", data=huge, content_type="application/json")
    assert answer.status_code == 413
    assert answer.get_json()["error"]["code"] == "body_too_large"
    assert "65536 B" in answer.get_json()["error"]["message"]


def test_a_bad_since_is_named_in_the_error(client: FlaskClient) -> None:
    assert "since='-3'" in client.get("/api/state?since=-3").get_json()["error"]["message"]


@pytest.mark.parametrize("action", ["start", "pause", "resume", "stop", "lay_area"])
def test_every_command_after_the_run_is_a_json_409(
    ctx: DashboardContext, client: FlaskClient, action: str
) -> None:
    """Before: after the run Pause and Stop answered 200 and did nothing."""
    ctx.controls.finish()
    answer = client.post("/api/control", json={"action": action})
    assert answer.status_code == 409 and answer.mimetype == "application/json"
    error = answer.get_json()["error"]
    assert error["code"] == "run_finished"
    assert error["message"] == f"{action!r} refused: the run is over: start a new one"
    assert client.get("/api/state").get_json()["run_state"] == "finished"
    assert ctx.controls.take_lay_area_requests() == 0


def test_after_the_run_tuning_is_refused_but_saving_it_still_works(
    ctx: DashboardContext, client: FlaskClient
) -> None:
    client.post("/api/tuning", json={"kd": 0.5})
    ctx.controls.finish()
    refused = client.post("/api/tuning", json={"kd": 0.75})
    assert refused.status_code == 409 and refused.get_json()["error"]["code"] == "run_finished"
    assert ctx.controls.tuning()[1].kd == 0.5
    assert client.post("/api/tuning/save").status_code == 200  # what was tuned can be kept
    assert ctx.config_path is not None
    assert yaml.safe_load(ctx.config_path.read_text())["control"]["kd"] == 0.5


@pytest.mark.parametrize(
    ("waiting", "sent", "refused", "message"),
    [
        (True, ["resume"], "resume", "the run has not started: press Start"),
        (True, ["pause"], "pause", "the run has not started: press Start"),
        (False, ["pause", "start"], "start", "the run is paused: Resume continues it"),
        (False, ["stop", "resume"], "resume", "the robot was stopped: a stop is final"),
    ],
)
def test_a_command_that_does_not_apply_now_is_a_409_saying_why(
    tmp_path: Path, waiting: bool, sent: list[str], refused: str, message: str
) -> None:
    controls = Controls(wait_for_start=waiting)
    client = create_dashboard_app(DashboardContext(Telemetry(), controls, MAP)).test_client()
    for action in sent[:-1]:
        assert client.post("/api/control", json={"action": action}).status_code == 200
    before = controls.run_state
    answer = client.post("/api/control", json={"action": sent[-1]})
    assert answer.status_code == 409
    assert answer.get_json()["error"] == {
        "code": "not_now",
        "message": f"{refused!r} refused: {message}",
    }
    assert controls.run_state is before


def test_finished_jobs_fill_the_results_in_the_state_and_the_jobs_api(
    ctx: DashboardContext, client: FlaskClient
) -> None:
    assert client.get("/api/jobs").get_json() == {"jobs": [], "finished": False}
    second = {"number": 2, "destination": 1, "drop_point_mm": None, "placement_error_mm": None,
              "job_time_s": 3.0, "delivered": False,
              "outcome": "failed: edge server down"}  # fmt: skip
    first = {"number": 1, "destination": 4, "drop_point_mm": [1024.1, 206.9],
             "placement_error_mm": 2.1, "job_time_s": 55.7, "delivered": True,
             "outcome": "delivered"}  # fmt: skip
    ctx.telemetry.publish_job_result(second)
    ctx.telemetry.publish_job_result(first)
    assert client.get("/api/jobs").get_json()["jobs"] == [first, second]  # in job order
    ctx.telemetry.publish_job_result(first | {"placement_error_mm": 1.5})  # the truth, later
    ctx.controls.finish()
    jobs = client.get("/api/jobs").get_json()
    assert [j["placement_error_mm"] for j in jobs["jobs"]] == [1.5, None] and jobs["finished"]
    assert client.get("/api/state").get_json()["jobs"] == jobs["jobs"]


def test_the_server_logs_failed_requests_but_not_every_poll(
    ctx: DashboardContext, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before: werkzeug wrote an access line for every poll into the run's terminal."""
    server = DashboardServer(ctx)
    try:
        with caplog.at_level("INFO", logger="werkzeug"):
            for _ in range(3):
                assert requests.get(f"{server.url}api/state", timeout=5).status_code == 200
            assert requests.get(f"{server.url}api/nope", timeout=5).status_code == 404

            def broken(samples_after: int = 0) -> dict[str, object]:
                raise RuntimeError("telemetry broke")

            monkeypatch.setattr(ctx.telemetry, "snapshot", broken)
            assert requests.get(f"{server.url}api/state", timeout=5).status_code == 500
    finally:
        server.stop()
    lines = [r.getMessage() for r in caplog.records if r.name == "werkzeug"]
    assert len(lines) == 1 and "/api/state" in lines[0] and "500" in lines[0], lines
