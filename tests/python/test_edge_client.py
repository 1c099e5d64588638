"""The edge client against real HTTP servers on loopback that fail in each way."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from flask import Flask, Response, jsonify, redirect, request
from werkzeug.serving import make_server

from agv.edge_client import (
    MAX_ANSWER_BYTES,
    EdgeClient,
    EdgeClientConfig,
    EdgeError,
    LowConfidenceError,
)

FAST = EdgeClientConfig(
    connect_timeout_s=0.5, read_timeout_s=0.3, attempts=3, backoff_initial_s=0.01
)
CALLS: dict[str, list[dict[str, str]]] = {}


def error_body(code: str) -> dict[str, Any]:
    return {"error": {"code": code, "message": code.replace("_", " "), "request_id": "r"}}


def low_confidence_body() -> dict[str, Any]:
    """The edge server's 422 low_confidence body (edge/errors.py LowConfidenceError)."""
    body = error_body("low_confidence")
    body["error"].update(
        threshold=0.5,
        confidence=0.31,
        destination=2,
        reasons=[{"feature": "fit_residual_mm", "value": 2.4, "typical": 0.05, "effect": -3.1}],
        candidates=[{"destination": 2, "confidence": 0.31}],
    )
    return body


def stand_in_edge_app() -> Flask:
    """A real Flask server whose /<mode>/v1/delivery answers in one failure mode each."""
    app = Flask("stand_in_edge")

    @app.get("/<mode>/healthz")
    def healthz(mode: str) -> Any:
        if mode == "huge":  # a health answer past any "ok": not a healthy edge server
            return Response(b"x" * (1 << 16), mimetype="text/plain")
        return "ok"

    @app.get("/<mode>/v1/delivery")
    def delivery(mode: str) -> Any:
        calls = CALLS.setdefault(mode, [])
        calls.append(dict(request.args))
        if mode == "slow":
            time.sleep(2.0)
        if mode == "unprocessable":
            return jsonify(error_body("no_drop_area")), 422
        if mode == "malformed":
            return jsonify({"destination": 2}), 200
        if mode == "huge":  # a body far past any delivery: the client must stop reading
            return Response(b"x" * (3 << 20), mimetype="application/json")
        if mode == "loop":
            return redirect(request.path)
        if mode == "flaky" and len(calls) <= 2:
            return jsonify(error_body("camera_unreachable")), 502
        if mode in ("unsure", "unsure_job") or (mode == "unsure_once" and len(calls) == 1):
            return jsonify(low_confidence_body()), 422
        if mode == "old_server_unsure":  # a 200 below the robot's floor: an older server
            return jsonify(
                {"destination": 1, "drop_point_mm": {"x": 100.0, "y": 150.0}, "radius_mm": 60.0,
                 "confidence": 0.2, "request_id": "old"}
            )  # fmt: skip
        return jsonify(
            {"destination": 3, "drop_point_mm": {"x": 700.5, "y": 120.25}, "radius_mm": 41.0,
             "confidence": 0.9, "request_id": "abc"}
        )  # fmt: skip

    return app


@pytest.fixture(scope="module")
def base_url() -> Iterator[str]:
    server = make_server("127.0.0.1", 0, stand_in_edge_app(), threaded=True)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05})
    thread.start()
    yield f"http://127.0.0.1:{server.server_port}"
    server.shutdown()
    thread.join()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_delivery_is_parsed_and_exclude_is_sent(base_url: str) -> None:
    got = EdgeClient(f"{base_url}/ok", FAST).delivery(exclude=[4, 1])
    assert (got.destination, got.drop_point_x_mm, got.drop_point_y_mm) == (3, 700.5, 120.25)
    assert got.radius_mm == 41.0 and got.request_id == "abc"
    assert CALLS["ok"] == [{"exclude": "1,4"}]


def test_transient_502_is_retried_with_backoff(base_url: str) -> None:
    waits: list[float] = []
    got = EdgeClient(f"{base_url}/flaky", FAST, sleep_s=waits.append).delivery()
    assert got.destination == 3
    assert len(CALLS["flaky"]) == 3
    assert waits == pytest.approx([0.01, 0.02])


def test_server_down_aborts_after_the_retries() -> None:
    url = f"http://127.0.0.1:{free_port()}"
    waits: list[float] = []
    with pytest.raises(EdgeError, match="after 3 attempts.*unreachable") as error:
        EdgeClient(url, FAST, sleep_s=waits.append).delivery()
    assert error.value.status is None
    assert len(waits) == 2


def test_slow_server_times_out(base_url: str) -> None:
    config = EdgeClientConfig(read_timeout_s=0.1, attempts=2, backoff_initial_s=0.0)
    started = time.monotonic()
    with pytest.raises(EdgeError, match="timed out"):
        EdgeClient(f"{base_url}/slow", config).delivery()
    assert time.monotonic() - started < 1.5  # gave up long before the server answered
    assert len(CALLS["slow"]) == 2


def test_422_is_not_retried_and_carries_the_server_code(base_url: str) -> None:
    with pytest.raises(EdgeError, match="422 no_drop_area") as error:
        EdgeClient(f"{base_url}/unprocessable", FAST).delivery()
    assert error.value.status == 422 and error.value.code == "no_drop_area"
    assert len(CALLS["unprocessable"]) == 1


def test_malformed_answer_is_an_edge_error(base_url: str) -> None:
    with pytest.raises(EdgeError, match="malformed"):
        EdgeClient(f"{base_url}/malformed", FAST).delivery()


def test_oversized_answer_is_an_edge_error_not_a_memory_hog(base_url: str) -> None:
    with pytest.raises(EdgeError, match=f"more than {MAX_ANSWER_BYTES} bytes") as error:
        EdgeClient(f"{base_url}/huge", FAST).delivery()
    assert error.value.code == "too_large"
    assert len(CALLS["huge"]) == 1  # a 200 that is too large is not asked again


def test_other_request_failures_are_edge_errors_not_crashes(base_url: str) -> None:
    """Before: only Timeout and ConnectionError were caught; TooManyRedirects escaped run_job."""
    with pytest.raises(EdgeError, match="after 3 attempts.*TooManyRedirects"):
        EdgeClient(f"{base_url}/loop", FAST, sleep_s=lambda _s: None).delivery()


def test_low_confidence_is_asked_once_more_then_refused_with_the_numbers(base_url: str) -> None:
    waits: list[float] = []
    with pytest.raises(LowConfidenceError) as error:
        EdgeClient(f"{base_url}/unsure", FAST, sleep_s=waits.append).delivery(exclude=[1])
    assert len(CALLS["unsure"]) == 2  # once more, for a fresh photo; then no more
    assert CALLS["unsure"] == [{"exclude": "1"}, {"exclude": "1"}]
    assert waits == [0.01]
    got = error.value
    assert (got.status, got.code, got.confidence, got.threshold) == (
        422,
        "low_confidence",
        0.31,
        0.5,
    )
    message = str(got)
    assert "asked 2 times" in message and "low_confidence" in message
    assert "confidence 0.31 below threshold 0.50" in message
    assert "fit_residual_mm 2.4 (typically 0.05)" in message


def test_low_confidence_once_then_a_confident_answer_is_taken(base_url: str) -> None:
    got = EdgeClient(f"{base_url}/unsure_once", FAST, sleep_s=lambda _s: None).delivery()
    assert (got.destination, got.confidence) == (3, 0.9)
    assert len(CALLS["unsure_once"]) == 2


def test_a_200_below_the_robots_floor_is_treated_as_low_confidence(base_url: str) -> None:
    client = EdgeClient(f"{base_url}/old_server_unsure", FAST, sleep_s=lambda _s: None)
    with pytest.raises(LowConfidenceError, match="confidence 0.20, below threshold 0.70") as error:
        client.delivery()
    assert (error.value.status, error.value.confidence, error.value.threshold) == (200, 0.2, 0.7)
    assert "edge.min_confidence" in str(error.value) and "asked 2 times" in str(error.value)
    assert len(CALLS["old_server_unsure"]) == 2
    # a robot whose floor is lower takes the same answer
    lenient = EdgeClientConfig(min_confidence=0.1)
    got = EdgeClient(f"{base_url}/old_server_unsure", lenient).delivery()
    assert (got.destination, got.confidence) == (1, 0.2)


def test_the_robots_floor_defaults_to_the_servers_threshold() -> None:
    from agv.config import edge_client_config
    from edge.config import EdgeConfig, load_config

    assert EdgeClientConfig().min_confidence == EdgeConfig().min_confidence == 0.7
    both = {"EDGE_MIN_CONFIDENCE": "0.55"}
    assert edge_client_config(both).min_confidence == load_config(environ=both).min_confidence
    assert edge_client_config(both).min_confidence == 0.55
    with pytest.raises(ValueError, match="EDGE_MIN_CONFIDENCE='high' is not a number"):
        edge_client_config({"EDGE_MIN_CONFIDENCE": "high"})


DELIVERY_JSON = (
    b'{"destination": 2, "drop_point_mm": {"x": 1.5, "y": 2.5}, "radius_mm": 40.0, '
    b'"confidence": 0.8, "request_id": "drip"}'
)


@pytest.fixture()
def dripping_server() -> Iterator[Any]:
    """A raw HTTP server on loopback: headers at once, then the body in pieces, one per
    `pause_s` (each piece well within the read timeout, the whole far past it)."""
    listener = socket.create_server(("127.0.0.1", 0))
    plan: dict[str, Any] = {"body": b"x" * 200, "piece_bytes": 1, "pause_s": 0.05}

    def answer(conn: socket.socket) -> None:
        with conn:
            conn.recv(65536)  # the request: one small GET
            body = plan["body"]
            head = "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n"
            conn.sendall(f"{head}Content-Length: {len(body)}\r\n\r\n".encode())
            step = int(plan["piece_bytes"])
            try:
                for start in range(0, len(body), step):
                    conn.sendall(body[start : start + step])
                    time.sleep(float(plan["pause_s"]))
            except OSError:
                pass  # the client gave up and closed: what the test wants

    def serve() -> None:
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:
                return  # listener closed
            threading.Thread(target=answer, args=(conn,), daemon=True).start()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{listener.getsockname()[1]}", plan
    listener.close()
    thread.join(timeout=2.0)


def test_a_server_dripping_its_answer_hits_the_total_deadline(dripping_server: Any) -> None:
    """Before: the read timeout applied to each receive; 200 bytes at 20 per second went on
    for 10 s although every byte came well within the 0.3 s read timeout."""
    url, _plan = dripping_server
    config = EdgeClientConfig(connect_timeout_s=0.2, read_timeout_s=0.3, attempts=1)
    started = time.monotonic()
    with pytest.raises(EdgeError, match="timed out sending its answer") as error:
        EdgeClient(url, config).delivery()
    elapsed_s = time.monotonic() - started
    assert 0.45 < elapsed_s < 0.9  # the deadline is connect + read timeout (0.5 s)
    assert error.value.code == "timeout" and error.value.status == 200


def test_an_answer_that_arrives_in_pieces_in_time_is_read_whole(dripping_server: Any) -> None:
    url, plan = dripping_server
    plan.update(body=DELIVERY_JSON, piece_bytes=20, pause_s=0.01)
    got = EdgeClient(url, EdgeClientConfig(read_timeout_s=1.0, attempts=1)).delivery()
    assert (got.destination, got.drop_point_x_mm, got.request_id) == (2, 1.5, "drip")


def test_healthy_needs_a_small_whole_answer_in_time(base_url: str, dripping_server: Any) -> None:
    """Before: healthy() read an answer of any size, for as long as it kept coming."""
    assert EdgeClient(f"{base_url}/ok", FAST).healthy() is True
    assert EdgeClient(f"{base_url}/huge", FAST).healthy() is False
    url, _plan = dripping_server
    started = time.monotonic()
    assert EdgeClient(url, EdgeClientConfig(connect_timeout_s=0.3)).healthy() is False
    assert time.monotonic() - started < 0.8
    assert EdgeClient(f"http://127.0.0.1:{free_port()}", FAST).healthy() is False


# --- against the real edge server (python -m edge), on loopback with the simulated camera ---


@pytest.fixture(scope="module")
def real_system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from agv.sim.config import SimConfig
    from agv.wiring.system import start_system

    out = tmp_path_factory.mktemp("edge")
    with start_system(None, 0, SimConfig(), out) as system:
        yield system


@pytest.mark.slow
def test_real_edge_server_without_a_drop_area_answers_422_and_is_not_retried(
    real_system: Any,
) -> None:
    real_system.world.clear_drop_areas()
    waits: list[float] = []
    with pytest.raises(EdgeError, match="422") as error:
        EdgeClient(real_system.edge_url, EdgeClientConfig(), sleep_s=waits.append).delivery()
    assert error.value.status == 422
    assert waits == []  # no retry: the same image would give the same answer


@pytest.mark.slow
def test_real_edge_server_too_slow_for_the_timeout_aborts(real_system: Any) -> None:
    real_system.world.lay_drop_area(2, 5)
    config = EdgeClientConfig(read_timeout_s=0.02, attempts=2, backoff_initial_s=0.0)
    with pytest.raises(EdgeError, match="after 2 attempts.*timed out"):
        EdgeClient(real_system.edge_url, config).delivery()
    # with a sane timeout the same server answers, with the drop point in the cell frame
    got = EdgeClient(real_system.edge_url, EdgeClientConfig()).delivery()
    truth = real_system.world.drop_areas[2].drop_point_mm
    assert got.destination == 2
    assert abs(got.drop_point_x_mm - truth[0]) < 3.0 and abs(got.drop_point_y_mm - truth[1]) < 3.0


@pytest.mark.slow
def test_real_edge_server_gone_down_aborts_after_the_retries(real_system: Any) -> None:
    """Runs last in this module: it stops the shared edge server."""
    real_system.close()
    waits: list[float] = []
    with pytest.raises(EdgeError, match="after 3 attempts.*unreachable"):
        EdgeClient(real_system.edge_url, FAST, sleep_s=waits.append).delivery()
    assert waits == pytest.approx([0.01, 0.02])


# --- a whole run (python -m agv) whose edge server is never confident enough -----------------


@pytest.mark.slow
def test_a_job_on_low_confidence_asks_twice_then_aborts_holding_the_object(
    base_url: str, tmp_path: Any, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    from agv.__main__ import main
    from agv.wiring import system

    started: list[system.CellSystem] = []
    real_start = system.start_system

    def start_and_keep(*args: Any, **kwargs: Any) -> system.CellSystem:
        cell = real_start(*args, **kwargs)
        started.append(cell)
        return cell

    monkeypatch.setattr(system, "start_system", start_and_keep)
    code = main(["--jobs", "1", "--edge", f"{base_url}/unsure_job", "--out", str(tmp_path)])
    capsys.readouterr()
    assert code == 1
    assert len(CALLS["unsure_job"]) == 2  # asked once more, then stopped
    report = json.loads((tmp_path / "report.json").read_text())
    (job,) = report["jobs"]
    assert job["delivered"] is False and job["placed_mm"] is None
    reason = job["reason"]
    assert "low_confidence" in reason and "asked 2 times" in reason
    assert "confidence 0.31 below threshold 0.50" in reason
    states = [change["to"] for change in job["state_changes"]]
    assert states == ["pick", "request_delivery", "aborted"]  # picked, asked, never placed
    # ground truth: nothing placed (an opened gripper would have dropped the object into the
    # world), so the object is still in the gripper; the robot stands at the source
    (cell,) = started
    world = cell.world
    assert world is not None and world.objects == []
    x_mm, y_mm, _heading = world.cell_map.source_pose()
    assert (world.pose.x_mm, world.pose.y_mm) == pytest.approx((x_mm, y_mm), abs=1.0)
    assert world.wheel_commands == (0.0, 0.0)
