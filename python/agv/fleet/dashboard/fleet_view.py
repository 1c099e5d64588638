"""What /api/fleet answers: the master's snapshot, with each robot's pose in mm, its order as
the robot reports it (released base and horizon), the traffic blocks it holds and its colour."""

from __future__ import annotations

from typing import Any

from agv.fleet.dashboard.live_poses import newer
from agv.fleet.traffic import edge_block
from agv.vda5050.map_units import to_mm

# one colour per robot, in the robot order of the master (distinct on white and on the tape)
PALETTE = (
    "#e6194b",
    "#3cb44b",
    "#4363d8",
    "#f58231",
    "#911eb4",
    "#42d4f4",
    "#f032e6",
    "#9a6324",
)


def robot_colour(index: int) -> str:
    """The colour of the robot at this place in the master's robot order."""
    return PALETTE[index % len(PALETTE)]


def fleet_view(
    snapshot: dict[str, Any], camera: bool, visualized: dict[str, dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The whole answer of /api/fleet from Master.snapshot() and, when the dashboard follows
    them, the robots' newest visualization positions (serial -> {timestamp, agvPosition})."""
    jobs = {j["index"]: j for j in snapshot["jobs"]}
    visualized = visualized or {}
    robots = [
        robot_view(r, i, jobs.get(r["job"]) if r["job"] else None, visualized.get(r["serial"]))
        for i, r in enumerate(snapshot["robots"])
    ]
    return {
        "clock_s": round(snapshot["clock_s"], 2),
        "robots": robots,
        "jobs": [job_row(j) for j in snapshot["jobs"]],
        "reservations": [
            {"destination": d, "robot": r} for d, r in sorted(snapshot["reserved"].items())
        ],
        "deadlocks": snapshot["deadlocks"],
        "done": snapshot["done"],
        "delivered": sum(j["status"] == "delivered" for j in snapshot["jobs"]),
        "camera": camera,
    }


def connection_status(robot: dict[str, Any]) -> str:
    """online, offline, connection broken, or not seen (no message from it yet)."""
    if robot["online"]:
        return "online"
    return {"OFFLINE": "offline", "CONNECTIONBROKEN": "connection broken"}.get(
        robot["connection"], "not seen"
    )


def robot_view(
    robot: dict[str, Any],
    index: int,
    job: dict[str, Any] | None,
    visualized: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One robot: status, pose (from the newer of its state and visualization), job, order
    (base and horizon), held blocks."""
    state = robot["last_state"] or {}
    held = robot["held"]
    pose_from = "state" if "agvPosition" in state else None
    if visualized and (pose_from is None or newer(visualized["timestamp"], state["timestamp"])):
        pose_from = "visualization"
    return {
        "serial": robot["serial"],
        "colour": robot_colour(index),
        "status": connection_status(robot),
        "last_node": robot["last_node"],
        "driving": robot["driving"],
        "paused": state.get("paused"),
        "holding": robot["holding"],
        "states": robot["states"],
        "waits": robot["waits"],
        "waiting_for": robot["waiting_for"],
        "pose": pose_mm(visualized if pose_from == "visualization" else state),
        "pose_from": pose_from,
        "job": None
        if job is None
        else {k: job[k] for k in ("index", "destination", "drop_point_mm", "status")},
        "order": order_view(state),
        "journey": robot["journey"],
        "held_nodes": [b for b in held if "|" not in b],
        "held_edges": [b for b in held if "|" in b],
        "errors": [
            f"{e['errorType']}: {e.get('errorDescription', '')}" for e in state.get("errors", [])
        ],
    }


def pose_mm(message: dict[str, Any] | None) -> dict[str, float] | None:
    """A message's agvPosition in the cell frame, mm and rad (None before the first one)."""
    position = (message or {}).get("agvPosition")
    if position is None:
        return None
    return {
        "x_mm": round(to_mm(position["x"]), 1),
        "y_mm": round(to_mm(position["y"]), 1),
        "heading_rad": round(position["theta"], 4),
    }


def order_view(state: dict[str, Any]) -> dict[str, Any] | None:
    """The order as the robot holds it: the nodes after its last node and the edges still ahead,
    released (base) or not (horizon); an edge is named by its traffic block, found from the
    sequence ids on either side of it."""
    if not state.get("orderId"):
        return None
    by_sequence = {state["lastNodeSequenceId"]: state["lastNodeId"]}
    by_sequence |= {n["sequenceId"]: n["nodeId"] for n in state["nodeStates"]}
    base_nodes: list[str] = []
    horizon_nodes: list[str] = []
    base_edges: list[str] = []
    horizon_edges: list[str] = []
    ahead = [n for n in state["nodeStates"] if n["sequenceId"] > state["lastNodeSequenceId"]]
    for node in sorted(ahead, key=lambda n: n["sequenceId"]):
        (base_nodes if node["released"] else horizon_nodes).append(node["nodeId"])
    for edge in sorted(state["edgeStates"], key=lambda e: e["sequenceId"]):
        a, b = by_sequence.get(edge["sequenceId"] - 1), by_sequence.get(edge["sequenceId"] + 1)
        block = edge_block(a, b) if a and b else edge["edgeId"]
        (base_edges if edge["released"] else horizon_edges).append(block)
    return {
        "order_id": state["orderId"],
        "order_update_id": state["orderUpdateId"],
        "last_node": state["lastNodeId"],
        "base_nodes": base_nodes,
        "horizon_nodes": horizon_nodes,
        "base_edges": base_edges,
        "horizon_edges": horizon_edges,
    }


def job_row(job: dict[str, Any]) -> dict[str, Any]:
    """One row of the jobs table, with the time from assignment to delivery."""
    assigned, delivered = job["assigned_s"], job["delivered_s"]
    took = None if assigned is None or delivered is None else delivered - assigned
    return job | {
        "assigned_s": _round(assigned),
        "delivered_s": _round(delivered),
        "took_s": _round(took),
    }


def _round(value_s: float | None) -> float | None:
    return None if value_s is None else round(value_s, 2)
