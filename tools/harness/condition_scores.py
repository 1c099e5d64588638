"""Scores of the edge server's answers to condition scenes against their truth, and their summary
per condition (the rules of `tools/bench_edge.py --conditions`).

- Markers: a scene has all markers found when it is answered (200) and each of M0..M9 is detected
  (not recovered from the layout) within MARKER_TOLERANCE_PX of its true pixel, numbered as in the
  cell frame (a photo from the other side numbered from the wrong end finds none).
- Drop error: distance to the true drop point, except for ridge-shaped areas, whose best circle
  can slide (a rectangle) or jump between lobes: an answer more than RIDGE_ERROR_MM off whose
  clearance falls short of the true radius by at most CLEARANCE_SLACK_MM is as good a place, and
  counts by its distance to the truth's set of near-optimal centres. The raw distance is kept too.
- Wrong but confident: an answer more than WRONG_ERROR_MM off whose clearance falls short by more
  than CLEARANCE_SLACK_MM, with a confidence at or above the threshold; an answer for a
  destination that holds no area counts as wrong (it has no clearance at all).
- Refused: answered with a 4xx.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from shapely.geometry import Point

from agv.sim.drop_areas import DropAreaTruth, square_of
from agv.sim.drop_truth import true_drop_point
from harness.conditions import ConditionScene

MARKER_TOLERANCE_PX = 3.0
RIDGE_ERROR_MM = 4.0
WRONG_ERROR_MM = 8.0
CLEARANCE_SLACK_MM = 1.0


def deficit_mm(area: DropAreaTruth, x: float, y: float) -> float:
    """True radius minus the point's clearance to the true outline clipped to its square
    (negative clearance outside the area)."""
    clipped = area.polygon_mm.intersection(square_of(area.destination))
    p = Point(x, y)
    dist = clipped.boundary.distance(p)
    clearance = dist if clipped.contains(p) else -dist
    return float(area.radius_mm - clearance)


def ridge_error_mm(
    area: DropAreaTruth, x: float, y: float, error_mm: float, deficit: float
) -> float:
    """The drop error under the ridge rule (see the module docstring)."""
    if error_mm <= RIDGE_ERROR_MM or deficit > CLEARANCE_SLACK_MM:
        return error_mm
    near = true_drop_point(area.polygon_mm, square_of(area.destination)).near_optimal_mm
    return float(min(error_mm, near.distance(Point(x, y))))


def markers_all_found(scene: ConditionScene, body: Mapping[str, Any]) -> tuple[bool, list[float]]:
    """Whether all ten markers are detected at their true pixels, and each detected one's error."""
    recovered = set(body.get("markers_recovered", []))
    pts = body.get("markers_px") or []
    errors: list[float] = []
    ok = len(pts) == 10
    for i, p in enumerate(pts[:10]):
        if p is None or i in recovered:
            ok = False
            continue
        e = float(np.hypot(p[0] - scene.markers_px[i][0], p[1] - scene.markers_px[i][1]))
        errors.append(e)
        ok = ok and e <= MARKER_TOLERANCE_PX
    return ok, errors


def score_answer(scene: ConditionScene, candidate: Mapping[str, Any]) -> dict[str, Any]:
    """One destination's answer: its errors, clearance deficit and confidence."""
    k = int(candidate["destination"])
    x, y = candidate["drop_point_mm"]["x"], candidate["drop_point_mm"]["y"]
    out: dict[str, Any] = {"destination": k, "confidence": float(candidate["confidence"])}
    area = scene.areas.get(k)
    if area is None:
        return out | {"spurious": True, "drop_error_mm": math.inf, "drop_error_raw_mm": math.inf}
    tx, ty = area.drop_point_mm
    raw = float(np.hypot(x - tx, y - ty))
    deficit = deficit_mm(area, x, y)
    return out | {
        "spurious": False,
        "kind": area.kind,
        "drop_error_raw_mm": raw,
        "drop_error_mm": ridge_error_mm(area, x, y, raw, deficit),
        "deficit_mm": deficit,
    }


def is_wrong(answer: Mapping[str, Any]) -> bool:
    """More than WRONG_ERROR_MM off and short of clearance by more than CLEARANCE_SLACK_MM."""
    if answer["spurious"]:
        return True
    return bool(
        answer["drop_error_raw_mm"] > WRONG_ERROR_MM and answer["deficit_mm"] > CLEARANCE_SLACK_MM
    )


def score_condition(
    scene: ConditionScene, status: int, body: Mapping[str, Any], request_ms: float
) -> dict[str, Any]:
    """Everything measured of one scene's response."""
    row: dict[str, Any] = {
        "condition": scene.condition,
        "seed": scene.seed,
        "status": status,
        "request_ms": request_ms,
        "areas": len(scene.areas),
        "answers": [],
        "marker_error_px": [],
        "markers_ok": False,
        "error": (body.get("error") or {}).get("code") if status != 200 else None,
    }
    if status != 200:
        return row
    row["markers_ok"], row["marker_error_px"] = markers_all_found(scene, body)
    row["answers"] = [score_answer(scene, c) for c in body.get("candidates", [])]
    answered = {a["destination"] for a in row["answers"]}
    row["areas_missed"] = sorted(set(scene.areas) - answered)
    return row


def _pct(values: list[float], q: float) -> float | None:
    """The q-th percentile, None for no values (JSON has no NaN)."""
    return float(np.percentile(values, q)) if values else None


def summarize(rows: list[dict[str, Any]], threshold: float) -> dict[str, Any]:
    """The numbers of one condition (or of all rows pooled)."""
    answers = [a for r in rows for a in r["answers"]]
    matched = [a for a in answers if not a["spurious"]]
    drop = [a["drop_error_mm"] for a in matched]
    raw = [a["drop_error_raw_mm"] for a in matched]
    markers = [e for r in rows for e in r["marker_error_px"]]
    ms = [r["request_ms"] for r in rows]
    n = max(len(rows), 1)
    return {
        "scenes": len(rows),
        "markers_all_found_rate": sum(r["markers_ok"] for r in rows) / n,
        "marker_error_px_median": _pct(markers, 50),
        "drop_error_mm_median": _pct(drop, 50),
        "drop_error_mm_p95": _pct(drop, 95),
        "drop_error_raw_mm_p95": _pct(raw, 95),
        "clearance_deficit_mm_p95": _pct([a["deficit_mm"] for a in matched], 95),
        "answers": len(answers),
        "areas": sum(r["areas"] for r in rows),
        "areas_missed": sum(len(r.get("areas_missed", [])) for r in rows),
        "spurious_answers": len(answers) - len(matched),
        "wrong_but_confident": sum(is_wrong(a) and a["confidence"] >= threshold for a in answers),
        "wrong_answers": sum(is_wrong(a) for a in answers),
        "refused_rate": sum(400 <= r["status"] < 500 for r in rows) / n,
        "server_error_rate": sum(r["status"] >= 500 for r in rows) / n,
        "errors": dict(Counter(r["error"] for r in rows if r["error"])),
        "request_ms_median": statistics.median(ms) if ms else None,
        "request_ms_p95": _pct(ms, 95),
    }


def summarize_conditions(
    rows: Iterable[dict[str, Any]], names: list[str], threshold: float
) -> dict[str, Any]:
    """Per condition (in the given order) and overall; request times of the nominal condition
    (None if it was not run) at the top level and overall."""
    by_name: dict[str, list[dict[str, Any]]] = {n: [] for n in names}
    for r in rows:
        by_name[r["condition"]].append(r)
    conditions = {n: summarize(by_name[n], threshold) for n in names}
    overall = summarize([r for n in names for r in by_name[n]], threshold)
    nominal = conditions.get("nominal", {})
    latency = {k: nominal.get(k) for k in ("request_ms_median", "request_ms_p95")}
    overall.update(latency)
    return {"threshold": threshold, **latency, "conditions": conditions, "overall": overall}
