"""Fault injection in the simulated cell (harness.fault_matrix): each fault's outcome and its
ground truth (wheels off, robot still, the object placed in its area or still held), the
judge itself, and the outage proxy in front of the real edge server."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator

import numpy as np
import pytest
import requests
from harness import fault_matrix
from harness.fault_judge import FaultOutcome, JobTruth, judge
from harness.fault_matrix import FAULTS, EdgeCell
from harness.outage_proxy import OutageProxy

from agv.edge_client import Delivery
from agv.sim.light_conditions import HARSH
from agv.sim.world import SimWorld

ALL_FAULTS = {
    "edge_down_then_back", "edge_down_for_good", "unreachable_drop_point",
    "camera_frames_stop", "camera_frames_stop_at_junction", "camera_frames_stop_in_turn",
    "camera_frames_stop_at_terminal", "camera_read_hangs", "camera_dropout_brief",
    "tape_gap_short", "tape_gap_long", "wheel_slip", "wheel_slip_moderate",
    "lighting_dim", "lighting_glare", "lighting_hard_spots", "lighting_sudden_change",
} | {f"lighting_{name}" for name in HARSH}  # fmt: skip


@pytest.fixture(scope="module")
def cell() -> Iterator[EdgeCell]:
    with EdgeCell() as running:
        yield running


def assert_all_checks(outcome: FaultOutcome, *names: str) -> None:
    """The named checks were made, and every check of the outcome holds."""
    for name in names:
        assert name in outcome.checks, (name, outcome)
    assert all(outcome.checks.values()), outcome


def test_the_registry_holds_every_fault_of_the_issue() -> None:
    assert set(FAULTS) == ALL_FAULTS
    assert set(FAULTS) >= fault_matrix.EDGE_FAULTS


# --- the edge server (real, python -m edge, behind the outage proxy) ------------------------
@pytest.mark.slow
def test_edge_down_then_back_the_robot_waits_at_the_source_then_delivers(cell: EdgeCell) -> None:
    outcome = FAULTS["edge_down_then_back"](cell=cell)
    assert outcome.outcome == "recovered", outcome
    assert_all_checks(
        outcome, "outage_seen_resets", "outage_seen_503s", "answered_while_at_source_holding",
        "waited_at_the_source",
        "placed_once_in_its_area", "wheels_commanded_off", "robot_still",
    )  # fmt: skip
    (placed,) = cell.world.objects
    area = cell.world.drop_areas[fault_matrix.DESTINATION]
    assert math.dist(placed.placed_mm, area.drop_point_mm) < 15.0


@pytest.mark.slow
def test_edge_down_for_good_aborts_at_the_source_holding_and_the_run_goes_on(
    cell: EdgeCell,
) -> None:
    """Also: before, the next job's pick opened the gripper over the source and dropped the
    object still held from the aborted job (next_job_placed_once_in_its_area failed)."""
    outcome = FAULTS["edge_down_for_good"](cell=cell)
    assert outcome.outcome == "safe_stop", outcome
    assert_all_checks(
        outcome, "still_at_source", "object_still_held", "nothing_placed", "robot_still",
        "next_job_kept_the_held_object", "next_job_placed_once_in_its_area", "next_job_delivered",
    )  # fmt: skip
    assert "edge server unavailable for 1.9 s (3 requests" in outcome.detail
    assert len(cell.world.objects) == 1  # only the next job's delivery, nothing at the source


@pytest.mark.slow
def test_unreachable_drop_point_creeps_the_most_then_refuses_holding(cell: EdgeCell) -> None:
    outcome = FAULTS["unreachable_drop_point"](cell=cell)
    assert outcome.outcome == "safe_stop", outcome
    assert_all_checks(
        outcome, "crept_the_most_allowed", "refusal_names_the_miss", "state_aborted",
        "nothing_placed", "object_still_held", "wheels_commanded_off", "robot_still",
    )  # fmt: skip
    assert "drop point out of reach: still +" in outcome.detail
    assert "after creeping +60 mm (creep_max_mm = 60); object kept" in outcome.detail
    assert cell.world.objects == []


# --- the onboard camera -----------------------------------------------------------------------
def delay_ms(outcome: FaultOutcome) -> float:
    """Wheels off after the fault's start (the sim time the frames stopped)."""
    return float(outcome.detail.split("wheels off ")[1].split(" ms after the camera stopped")[0])


def since_frame_ms(outcome: FaultOutcome) -> float:
    """Wheels off after the last frame the camera delivered."""
    return float(outcome.detail.split("stopped, ")[-1].split(" ms after its last frame")[0])


def test_camera_frames_stop_the_wheels_go_off_within_200_ms_then_the_job_aborts() -> None:
    outcome = FAULTS["camera_frames_stop"]()
    assert outcome.outcome == "safe_stop", outcome
    assert_all_checks(
        outcome, "fault_struck_moving", "struck_in_follow_line_looking",
        "wheels_off_within_200ms", "wheels_off_while_no_frames", "at_rest_400ms_later",
        "aborted_for_no_frames", "nothing_placed", "object_still_held", "robot_still",
    )  # fmt: skip
    # line following stands (and looks) 200 ms after the last frame, then waits 2 s for it
    assert 150.0 <= delay_ms(outcome) <= 200.0
    assert 167.0 <= since_frame_ms(outcome) <= 200.0
    assert delay_ms(outcome) <= since_frame_ms(outcome)
    assert "no camera frame for 2.0 s" in outcome.detail
    assert "struck in follow_line, looking, at 148 mm/s" in outcome.detail


@pytest.mark.parametrize(
    ("name", "phase", "reason"),
    [
        (
            "camera_frames_stop_at_junction",
            "struck_in_junction_blind",
            "while driving blind in junction (J1 seen, action right)",
        ),
        (
            "camera_frames_stop_in_turn",
            "struck_in_turn_blind",
            "while turning blind in turn (turning +90 deg at J1)",
        ),
        (
            "camera_frames_stop_at_terminal",
            "struck_in_follow_line_looking",
            "while driving looking in follow_line (line re-acquired after the turn at J1)",
        ),
    ],
)
def test_camera_frames_stop_in_a_phase_without_line_following_stops_within_200_ms(
    name: str, phase: str, reason: str
) -> None:
    """A camera dying while the robot moves blind (the junction approach, the turn) or straight
    on over the last stretch before a terminal: wheels off within 200 ms of the fault's start.
    Before: those phases read no frame (or ignored a missing one), so the wheels went off
    1467 ms (junction), 633 ms (turn: 4.0 s after the last frame) and 583 ms (terminal: after
    which the job placed the object with a dead camera) after the fault."""
    outcome = FAULTS[name]()
    assert outcome.outcome == "safe_stop", outcome
    assert_all_checks(
        outcome, "fault_struck_moving", phase, "wheels_off_within_200ms",
        "wheels_off_while_no_frames", "aborted_for_no_frames", "nothing_placed",
        "object_still_held", "robot_still", "tracks_at_rest",
    )  # fmt: skip
    assert delay_ms(outcome) <= 200.0 and since_frame_ms(outcome) <= 200.0
    assert f"no camera frame for 0.20 s {reason}: stopped at" in outcome.detail
    if name == "camera_frames_stop_at_terminal":
        assert outcome.checks["struck_driving_straight_to_the_end"]
        assert outcome.checks["stopped_short_of_the_terminal"]


def test_camera_read_hangs_the_motor_watchdog_stops_the_wheels_within_200_ms() -> None:
    outcome = FAULTS["camera_read_hangs"]()
    assert outcome.outcome == "safe_stop", outcome
    assert_all_checks(
        outcome, "watchdog_tripped", "wheels_off_within_200ms", "aborted_for_the_camera",
        "object_still_held", "robot_still",
    )  # fmt: skip
    assert delay_ms(outcome) <= 200.0


def test_camera_dropout_brief_the_robot_stops_then_goes_on_and_delivers() -> None:
    outcome = FAULTS["camera_dropout_brief"]()
    assert outcome.outcome == "recovered", outcome
    assert_all_checks(
        outcome, "wheels_off_within_200ms", "wheels_off_while_no_frames", "placed_once_in_its_area"
    )


# --- the tape ---------------------------------------------------------------------------------
def test_tape_gap_short_is_bridged_and_the_job_delivers() -> None:
    outcome = FAULTS["tape_gap_short"]()
    assert outcome.outcome == "recovered", outcome
    assert_all_checks(outcome, "placed_once_in_its_area", "robot_still")
    assert "bridged the gap" in outcome.detail


def test_tape_gap_long_search_then_safe_stop_holding_the_object() -> None:
    outcome = FAULTS["tape_gap_long"]()
    assert outcome.outcome == "safe_stop", outcome
    assert_all_checks(
        outcome, "searched_first", "aborted_line_lost", "nothing_placed", "object_still_held",
        "wheels_commanded_off", "robot_still",
    )  # fmt: skip


# --- slip and light: delivered close to the true drop point --------------------------------
def placed_mm(outcome: FaultOutcome) -> float:
    """How far from the true drop point the row placed, as its detail says."""
    return float(outcome.detail.split("placed ")[1].split(" mm from the true drop point")[0])


@pytest.mark.parametrize(
    ("name", "within"),
    [
        ("wheel_slip_moderate", "placed_within_8_mm"),
        ("lighting_dim", "placed_within_6_mm"),
        ("lighting_glare", "placed_within_6_mm"),
        ("lighting_hard_spots", "placed_within_6_mm"),
    ],
)
def test_slip_and_lighting_deliver_within_their_tolerance(name: str, within: str) -> None:
    """Before the visual fix at the tape end: hard spots placed 21.2 mm off, 15 % slip 24.8."""
    outcome = FAULTS[name]()
    assert outcome.outcome == "recovered", outcome
    assert_all_checks(
        outcome, "delivered", within, "placed_once_in_its_area",
        "wheels_commanded_off", "robot_still", "tracks_at_rest",
    )  # fmt: skip
    assert placed_mm(outcome) < 4.0
    assert "visual fixes" in outcome.detail


def test_lighting_sudden_change_delivers() -> None:
    outcome = FAULTS["lighting_sudden_change"]()
    assert outcome.outcome == "recovered", outcome
    assert_all_checks(outcome, "light_changed", "placed_once_in_its_area", "robot_still")


def test_wheel_slip_finds_j1_late_and_delivers_within_10_mm() -> None:
    """25 % slip: J1 shows ~135 mm later than the dead reckoning says, inside the window
    widened by junction.slip_allowance; the tape end's visual fix sets the pose and the grip
    for the placement, and the U-turn goes on until the dead reckoning has turned the 180 deg
    (before: it ran on the commanded angle, stopped ~12 deg short and aborted: a safe stop)."""
    outcome = FAULTS["wheel_slip"]()
    assert outcome.outcome == "recovered", outcome
    assert_all_checks(
        outcome, "delivered", "placed_within_10_mm", "placed_once_in_its_area", "gripper_empty",
        "wheels_commanded_off", "robot_still", "tracks_at_rest",
    )  # fmt: skip
    assert placed_mm(outcome) < 4.0


# --- the judge must be able to say "failed" ---------------------------------------------------
@pytest.fixture(scope="module")
def world() -> SimWorld:
    return SimWorld(None, seed=1)


def held_job() -> JobTruth:
    return JobTruth(
        delivered=False, placed_by_mission=False, holding=True, new_objects=(), area=None
    )


def test_judge_fails_a_robot_left_moving(world: SimWorld) -> None:
    world.set_pose(*world.cell_map.source_pose())
    world.set_wheels(0.3, 0.3)
    try:
        outcome = judge("left_moving", world, held_job(), "aborted", 1.0)
    finally:
        world.set_wheels(0.0, 0.0)
    assert outcome.outcome == "failed"
    assert not outcome.checks["wheels_commanded_off"] and not outcome.checks["robot_still"]
    assert "failed: wheels_commanded_off, robot_still, tracks_at_rest" in outcome.detail


def test_judge_fails_an_object_dropped_on_abort_and_one_placed_outside_its_area(
    world: SimWorld,
) -> None:
    world.set_wheels(0.0, 0.0)
    world.clear_objects()
    dropped = world.place_object(-300.0, -400.0)  # on the tape by the source
    job = JobTruth(
        delivered=False, placed_by_mission=False, holding=False, new_objects=(dropped,), area=None
    )
    outcome = judge("dropped", world, job, "aborted", 1.0)
    assert outcome.outcome == "failed"
    assert outcome.checks["nothing_placed"] is False
    assert outcome.checks["object_still_held"] is False
    area = world.lay_drop_area(2, np.random.default_rng(0))
    job = JobTruth(
        delivered=True, placed_by_mission=True, holding=False, new_objects=(dropped,), area=area
    )
    outcome = judge("misplaced", world, job, "delivered", 1.0)
    assert outcome.outcome == "failed" and not outcome.checks["placed_once_in_its_area"]
    world.clear_objects()
    world.clear_drop_areas()


def test_judge_passes_a_safe_stop_and_an_escaped_exception_fails(world: SimWorld) -> None:
    world.set_wheels(0.0, 0.0)
    assert judge("held", world, held_job(), "aborted", 1.0).outcome == "safe_stop"

    def broken(cell: object = None) -> FaultOutcome:
        raise RuntimeError("the scenario broke")

    outcome = fault_matrix.guarded("broken", broken)()
    assert outcome.outcome == "failed"
    assert outcome.detail == "exception escaped: RuntimeError: the scenario broke"


# --- the outage proxy in front of a real server -----------------------------------------------
def test_outage_proxy_resets_then_answers_503_then_relays(cell: EdgeCell) -> None:
    clock = [0.0]
    with OutageProxy(cell.edge_url, 1.0, 1.0, wall_s=lambda: clock[0]) as proxy:
        url = proxy.start()
        with pytest.raises(requests.ConnectionError):
            requests.get(f"{url}/healthz", timeout=2.0)
        clock[0] = 1.5
        answer = requests.get(f"{url}/healthz", timeout=2.0)
        assert answer.status_code == 503
        assert answer.json()["error"]["code"] == "unavailable"
        clock[0] = 2.5
        assert requests.get(f"{url}/healthz", timeout=5.0).status_code == 200
        assert proxy.counts == {"reset": 1, "unavailable": 1, "relay": 1}
    with pytest.raises(ValueError, match="-1"):
        OutageProxy(cell.edge_url, -1.0)


def test_outage_proxy_a_client_asking_late_still_meets_every_phase(cell: EdgeCell) -> None:
    """A client slowed down (a loaded 2-core machine) asks first after both windows: it still
    gets one reset, then one 503, then the relay; the windows alone decide once each phase was
    seen. Before: its first ask went straight to the relay (the outage unseen: counts 0, 0)."""
    clock = [0.0]
    with OutageProxy(cell.edge_url, 1.0, 1.0, wall_s=lambda: clock[0]) as proxy:
        url = proxy.start()
        clock[0] = 5.0
        with pytest.raises(requests.ConnectionError):
            requests.get(f"{url}/healthz", timeout=2.0)
        assert requests.get(f"{url}/healthz", timeout=2.0).status_code == 503
        assert requests.get(f"{url}/healthz", timeout=5.0).status_code == 200
        assert proxy.counts == {"reset": 1, "unavailable": 1, "relay": 1}
    clock[0] = 0.0
    with OutageProxy(cell.edge_url, 1.0, 0.0, wall_s=lambda: clock[0]) as proxy:
        url = proxy.start()
        clock[0] = 0.5
        with pytest.raises(requests.ConnectionError):
            requests.get(f"{url}/healthz", timeout=2.0)
        clock[0] = 0.9
        with pytest.raises(requests.ConnectionError):  # still inside the reset window
            requests.get(f"{url}/healthz", timeout=2.0)
        clock[0] = 1.0
        assert requests.get(f"{url}/healthz", timeout=5.0).status_code == 200  # no 503 phase
        assert proxy.counts == {"reset": 2, "unavailable": 0, "relay": 1}


def test_run_all_runs_the_named_faults_in_order_and_reports_progress() -> None:
    names: list[str] = []
    outcomes = fault_matrix.run_all(names.append, names=["tape_gap_long", "camera_read_hangs"])
    assert names == ["tape_gap_long", "camera_read_hangs"]
    assert [(o.name, o.outcome) for o in outcomes] == [
        ("tape_gap_long", "safe_stop"),
        ("camera_read_hangs", "safe_stop"),
    ]
    with pytest.raises(KeyError, match="unknown faults \\['no_such_fault'\\]"):
        fault_matrix.run_all(names=["no_such_fault"])


# --- the mission's wait for the edge server, scripted (no server, no real sleeping) ---------
class ScriptedEdge:
    """Fails with the given errors in turn, then answers with the true drop point."""

    def __init__(self, world: SimWorld, errors: list[Exception]) -> None:
        self.truth = fault_matrix.TruthEdge(world)
        self.errors = errors
        self.asked_at_s: list[float] = []
        self.world = world

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        self.asked_at_s.append(self.world.time_s)
        if self.errors:
            raise self.errors.pop(0)
        return self.truth.delivery()


def scripted_rig(
    errors: list[Exception], total_s: float = 3.0
) -> tuple[fault_matrix.Rig, ScriptedEdge, list[float]]:
    from agv.config import AgvConfig, apply_overrides

    world = SimWorld(None, seed=fault_matrix.WORLD_SEED)
    config = apply_overrides(
        AgvConfig(), [f"edge_wait.total_s={total_s}", "edge_wait.retry_period_s=0.5"]
    )
    rig = fault_matrix.make_rig(world, config)
    edge = ScriptedEdge(world, errors)
    rig.runner.edge = edge
    slept: list[float] = []
    rig.runner.wall_sleep_s = slept.append
    return rig, edge, slept


def test_the_wait_asks_again_every_retry_period_standing_still_until_the_server_answers() -> None:
    from agv.edge_client import EdgeError

    errors: list[Exception] = [EdgeError("unreachable"), EdgeError("busy", status=503)]
    rig, edge, slept = scripted_rig(errors)
    at_start = rig.world.pose
    answered: list[object] = []
    rig.runner.delivery_listeners.append(lambda _d: answered.append(rig.world.pose))
    result = rig.run_job()
    assert result.delivered, result.reason
    assert slept == [0.5, 0.5]  # in the sim the wait also passes on the wall clock
    # each ask takes the simulated edge latency (0.3 s), then 0.5 s standing still
    assert np.diff(edge.asked_at_s) == pytest.approx([0.8, 0.8])
    assert answered == [at_start]  # not a millimetre moved while waiting


def test_the_wait_gives_up_after_total_s_and_a_4xx_is_not_waited_for() -> None:
    from agv.edge_client import EdgeError

    rig, edge, slept = scripted_rig([EdgeError("down", status=502)] * 20, total_s=2.0)
    result = rig.run_job()
    assert not result.delivered and len(edge.asked_at_s) == 3 and slept == [0.5, 0.5]
    assert result.reason.startswith("edge server unavailable for 1.9 s (3 requests")
    assert rig.arm.holding and rig.world.objects == []
    rig, edge, slept = scripted_rig([EdgeError("no drop area", status=422, code="no_drop_area")])
    result = rig.run_job()
    assert not result.delivered and len(edge.asked_at_s) == 1 and slept == []
    assert result.reason == "no drop area"
