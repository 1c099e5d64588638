"""Calibrate the edge server's confidence: collect the features of its answers on rendered scenes
under every condition of the benchmark (tools/harness/conditions.py) and a few planted faults
(tools/harness/planted_faults.py), with whether each drop point lies within 4 mm of the truth
(the drop error of tools/harness/condition_scores.py, ridge rule included; an answer for a
destination without an area is wrong), and with faults planted in a stage's output
(tools/harness/stage_faults.py: a wrong marker that bends the layout fit, floor swallowed into
an area), so that wrong answers are seen whatever today's stages catch; fit a logistic
regression (L2-penalised, by iteratively reweighted least squares) on the training seeds; check
it on held-out seeds.

Writes the model (edge/vision/confidence_model.json), the held-out features and outcomes with
the reliability table (edge/vision/confidence_calibration.json, read by the tests), the
reliability diagram (docs/images/confidence_calibration.png) and the tables of
docs/confidence.md (between its CALIBRATION TABLES markers). Each scene goes through the edge
service's request path (decode at the reduced scale, markers with the warm path, orientation,
destinations) with min_confidence 0, so every answer is seen.

Usage: python tools/calibrate_confidence.py [--train 5] [--held-out 4] [--seed 7000]
       [--cache FILE] [--refit-only]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness.condition_scores import RIDGE_ERROR_MM, is_wrong, score_answer
from harness.conditions import CONDITIONS, ConditionError, ConditionScene, make_condition
from harness.planted_faults import FAULTS, plant_fault
from harness.stage_faults import STAGE_FAULTS, planted
from tqdm import tqdm

from agv.sim.remote_scene import render_remote_scene
from edge.config import EdgeConfig
from edge.errors import EdgeError
from edge.serve.service import EdgeService
from edge.vision.confidence import MODEL_PATH, ConfidenceModel
from edge.vision.confidence_features import ConfidenceFeatures

ROOT = Path(__file__).resolve().parents[1]
CALIBRATION_PATH = MODEL_PATH.with_name("confidence_calibration.json")
FIGURE_PATH = ROOT / "docs" / "images" / "confidence_calibration.png"
DOC_PATH = ROOT / "docs" / "confidence.md"
DOC_BEGIN = "<!-- BEGIN CALIBRATION TABLES (tools/calibrate_confidence.py; do not edit by hand) -->"
DOC_END = "<!-- END CALIBRATION TABLES -->"
WITHIN_MM = RIDGE_ERROR_MM  # the event the confidence estimates: within 4 mm of the truth
ALL_FAULTS = (*FAULTS, *STAGE_FAULTS)
BINS = (0.0, 0.25, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0)  # finer where the answers are
PENALTY = 10.0  # L2 penalty on the standardised weights (not the intercept): the lowest held-out
# log-loss of 0.3, 1, 3, 10, 30 on the first collection
THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)

# how each feature enters the logit (edge/vision/confidence.py Term): clipped, maybe log(1 + x/u)
TERMS: dict[str, dict[str, float]] = {
    "fit_residual_mm": {"log_unit": 0.25},
    "drop_shift_mm": {"log_unit": 0.5},
    "recovered_corners": {},
    "contrast": {"lo": 0.0, "hi": 1.0},
    "outline_support": {"lo": 0.0, "hi": 1.0},
    "contact_support": {"lo": 0.0, "hi": 1.0},
    "clearance_margin_mm": {"lo": -20.0, "hi": 40.0},
    "ridge_length_mm": {"log_unit": 5.0},
}


def scenes_of(seed: int) -> list[ConditionScene]:
    """The seed's scene under every condition and with every planted fault (a condition that
    cannot be drawn for this seed is left out)."""
    base = render_remote_scene(seed)
    out = []
    for name in CONDITIONS:
        try:
            out.append(make_condition(name, seed, base))
        except ConditionError:
            continue
    out += [plant_fault(name, base) for name in FAULTS]
    return out


def answer_rows(svc: EdgeService, scene: ConditionScene) -> list[dict[str, Any]]:
    """One row per candidate of the scene's answer: its features, confidence and outcome."""
    try:
        result = svc.run(lambda: scene.jpeg).result
    except EdgeError:
        return []
    rows = []
    for cand in result.candidates:
        if cand.features is None:
            continue
        scored = score_answer(scene, cand.as_json())
        rows.append(
            {
                "condition": scene.condition,
                "seed": scene.seed,
                "destination": cand.destination,
                "features": cand.features.as_dict(),
                "drop_error_mm": _finite(scored["drop_error_mm"]),
                "within": bool(not scored["spurious"] and scored["drop_error_mm"] <= WITHIN_MM),
                "wrong": bool(is_wrong(scored)),
                "fits_object": cand.fits_object,
            }
        )
    return rows


def _finite(x: float) -> float | None:
    """JSON has no infinity: None for an answer without a true area."""
    return None if not math.isfinite(x) else round(float(x), 3)


def collect(seeds: list[int], quiet: bool) -> list[dict[str, Any]]:
    """Rows of every scene of the seeds, through one edge service (as one server sees them),
    then of each seed's nominal photo with each stage fault planted."""
    svc = EdgeService(EdgeConfig(min_confidence=0.0))
    rows: list[dict[str, Any]] = []
    for seed in tqdm(seeds, desc="seeds", disable=quiet):
        scenes = scenes_of(seed)
        for scene in scenes:
            rows += answer_rows(svc, scene)
        nominal = next(s for s in scenes if s.condition == "nominal")
        for name in STAGE_FAULTS:
            with planted(name, seed, sorted(nominal.areas)):
                rows += answer_rows(svc, dataclasses.replace(nominal, condition=name))
    return rows


def design(rows: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """The transformed features (n x terms) and outcomes of rows."""
    probe = {name: _term(name, 1.0) for name in TERMS}
    x = np.array([[probe[n].value(r["features"][n]) for n in TERMS] for r in rows], np.float64)
    y = np.array([1.0 if r["within"] else 0.0 for r in rows])
    return x.reshape(len(rows), len(TERMS)), y


def _term(name: str, weight: float, typical: float = 0.0) -> Any:
    """The Term of a feature with the given weight (its transform from TERMS)."""
    from edge.vision.confidence import Term

    return Term(name, weight, typical, **TERMS[name])


def fit_logistic(
    x: np.ndarray, y: np.ndarray, penalty: float = PENALTY
) -> tuple[float, np.ndarray]:
    """Intercept and weights of an L2-penalised logistic regression by IRLS (Newton's method);
    the penalty acts on the standardised weights."""
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std > 1e-9, std, 1.0)
    z = np.c_[np.ones(len(x)), (x - mean) / std]
    beta = np.zeros(z.shape[1])
    ridge = penalty * np.eye(z.shape[1])
    ridge[0, 0] = 0.0
    for _ in range(100):
        p = 1.0 / (1.0 + np.exp(-np.clip(z @ beta, -30, 30)))
        grad = z.T @ (y - p) - ridge @ beta
        hess = (z * (p * (1 - p))[:, None]).T @ z + ridge
        step = np.linalg.solve(hess, grad)
        beta += step
        if np.max(np.abs(step)) < 1e-8:
            break
    weights = beta[1:] / std
    return float(beta[0] - weights @ mean), weights


def model_json(rows: list[dict[str, Any]], intercept: float, weights: np.ndarray) -> dict:
    """The calibration file's mapping: terms with the median of good answers as typical."""
    good = [r for r in rows if r["within"]] or rows
    terms = []
    for name, w in zip(TERMS, weights, strict=True):
        typical = float(np.median([r["features"][name] for r in good]))
        terms.append({"feature": name, "weight": round(float(w), 5),
                      "typical": round(typical, 4), **TERMS[name]})  # fmt: skip
    return {
        "target": f"probability that the drop point lies within {WITHIN_MM:g} mm of the truth",
        "fitted_by": "tools/calibrate_confidence.py",
        "intercept": round(intercept, 5),
        "terms": terms,
    }


def reliability(pred: np.ndarray, y: np.ndarray) -> list[dict[str, Any]]:
    """Per bin of predicted confidence: its range, count, mean prediction, observed rate."""
    table = []
    for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
        inside = (pred >= lo) & ((pred < hi) if hi < 1.0 else (pred <= hi))
        n = int(inside.sum())
        table.append(
            {
                "bin": [lo, hi],
                "count": n,
                "predicted": round(float(pred[inside].mean()), 4) if n else None,
                "observed": round(float(y[inside].mean()), 4) if n else None,
            }
        )
    return table


def threshold_table(pred: np.ndarray, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """At each candidate threshold: the share of answers refused under the fair conditions and
    with a planted fault, the wrong answers (harness.condition_scores.is_wrong) still given, the
    within-4-mm rate of those given, and the answers within 4 mm refused."""
    wrong = np.array([r["wrong"] for r in rows])
    within = np.array([r["within"] for r in rows])
    fault = np.array([r["condition"] in ALL_FAULTS for r in rows])
    out = []
    for t in THRESHOLDS:
        kept = pred >= t
        out.append(
            {
                "threshold": t,
                "refused_fair": round(float(1.0 - kept[~fault].mean()), 4),
                "refused_faults": round(float(1.0 - kept[fault].mean()), 4),
                "wrong_given": int((wrong & kept).sum()),
                "within_rate_given": round(float(within[kept].mean()), 4) if kept.any() else None,
                "good_refused": int((within & ~kept).sum()),
            }
        )
    return out


def draw(
    table: list[dict[str, Any]], everything: list[dict[str, Any]], path: Path, title: str
) -> None:
    """The reliability diagram: observed within-4-mm rate against the mean prediction per bin,
    with the count of each bin, for the held-out answers (and, lighter, for all answers)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 5.0), dpi=110)
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfect calibration")
    pooled = [b for b in everything if b["count"]]
    px = [b["predicted"] for b in pooled]
    py = [b["observed"] for b in pooled]
    ax.plot(px, py, "s:", color="tab:orange", alpha=0.6, ms=4, label="all answers")
    got = [b for b in table if b["count"]]
    xs = [b["predicted"] for b in got]
    ys = [b["observed"] for b in got]
    ax.plot(xs, ys, "o-", color="tab:blue", label="held-out answers (count beside)")
    for b in got:
        ax.annotate(str(b["count"]), (b["predicted"], b["observed"]), textcoords="offset points",
                    xytext=(5, 4), fontsize=8)  # fmt: skip
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("predicted confidence (mean per bin)")
    ax.set_ylabel(f"observed share within {WITHIN_MM:g} mm of the truth")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def doc_tables(model: dict[str, Any], table: list[dict], thresholds: list[dict], held: int) -> str:
    """The markdown of docs/confidence.md's generated part: the terms, the held-out reliability
    table with the diagram, the threshold table."""
    lines = [
        "## The fitted model",
        "",
        f"Intercept b = {model['intercept']:.3f}.",
        "",
        "| feature | t(x) | weight w |",
        "|---|---|---|",
    ]
    for t in model["terms"]:
        shown = f"log(1 + x / {t['log_unit']:g})" if t.get("log_unit") else "x"
        if "lo" in t:
            shown += f" clipped to [{t['lo']:g}, {t['hi']:g}]"
        lines.append(f"| `{t['feature']}` | {shown} | {t['weight']:+.4f} |")
    lines += [
        "",
        "## The calibration curve",
        "",
        "![reliability diagram: predicted confidence against the observed share within "
        "4 mm](images/confidence_calibration.png)",
        "",
        f"On the {held} held-out answers (seeds the fit never saw), per bin of predicted "
        "confidence:",
        "",
        "| predicted confidence | answers | mean predicted | observed within 4 mm |",
        "|---|---|---|---|",
    ]
    for b in table:
        lo, hi = b["bin"]
        pred = "" if b["predicted"] is None else f"{b['predicted']:.3f}"
        seen = "" if b["observed"] is None else f"{b['observed']:.3f}"
        lines.append(
            f"| [{lo:.2f}, {hi:.2f}{']' if hi >= 1.0 else ')'} | {b['count']} | {pred} | {seen} |"
        )
    lines += [
        "",
        "## Thresholds",
        "",
        "On all answers (training and held-out), at each threshold: the share refused "
        "under the fair conditions and with a planted fault, the answers more than 8 mm "
        "off with a clearance short by more than 1 mm that would still be given (the "
        "benchmark's `wrong_but_confident`), the share within 4 mm of those given, and "
        "the answers within 4 mm refused:",
        "",
        "| threshold | refused, fair | refused, faults | wrong given | within 4 mm, given "
        "| within 4 mm, refused |",
        "|---|---|---|---|---|---|",
    ]
    for t in thresholds:
        lines.append(
            f"| {t['threshold']:.2f} | {100 * t['refused_fair']:.1f} % | "
            f"{100 * t['refused_faults']:.1f} % | {t['wrong_given']} | "
            f"{100 * (t['within_rate_given'] or 0):.1f} % | {t['good_refused']} |"
        )
    return "\n".join(lines)


def write_doc(text: str, path: Path = DOC_PATH) -> None:
    """docs/confidence.md with its generated part replaced."""
    doc = path.read_text(encoding="utf-8")
    start, end = doc.index(DOC_BEGIN) + len(DOC_BEGIN), doc.index(DOC_END)
    path.write_text(doc[:start] + "\n" + text + "\n" + doc[end:], encoding="utf-8")


def one_per_line(data: dict[str, list[Any]]) -> str:
    """JSON of a mapping of lists, one list item per line (small, and readable in a diff)."""
    parts = []
    for key, items in data.items():
        lines = ",\n".join(f"  {json.dumps(item)}" for item in items)
        parts.append(f" {json.dumps(key)}: [\n{lines}\n ]")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--train", type=int, default=5, help="training seeds (default 5)")
    p.add_argument("--held-out", type=int, default=4, help="held-out seeds (default 4)")
    p.add_argument("--seed", type=int, default=7000, help="first seed (default 7000)")
    p.add_argument("--cache", type=Path, help="rows collected before are read from / kept here")
    p.add_argument("--refit-only", action="store_true", help="fit the rows of --cache only")
    p.add_argument("--quiet", action="store_true")
    return p.parse_args(argv)


def load_rows(args: argparse.Namespace) -> dict[str, list[dict[str, Any]]]:
    """Training and held-out rows: collected, or read from the cache."""
    if args.cache and (args.refit_only or args.cache.exists()):
        data: dict[str, list[dict[str, Any]]] = json.loads(args.cache.read_text())
        return data
    train_seeds = list(range(args.seed, args.seed + args.train))
    held_seeds = list(range(args.seed + args.train, args.seed + args.train + args.held_out))
    data = {"train": collect(train_seeds, args.quiet), "held_out": collect(held_seeds, args.quiet)}
    if args.cache:
        args.cache.write_text(json.dumps(data))
    return data


def main(argv: list[str] | None = None) -> int:
    """Collect, fit, check, write; prints the tables."""
    args = parse_args(argv)
    started = time.perf_counter()
    data = load_rows(args)
    train, held = data["train"], data["held_out"]
    x, y = design(train)
    intercept, weights = fit_logistic(x, y)
    model_data = model_json(train, intercept, weights)
    model = ConfidenceModel.from_json(model_data)
    held_pred = np.array([model.predict(ConfidenceFeatures(**r["features"])) for r in held])
    held_y = np.array([1.0 if r["within"] else 0.0 for r in held])
    table = reliability(held_pred, held_y)
    all_rows = train + held
    all_pred = np.array([model.predict(ConfidenceFeatures(**r["features"])) for r in all_rows])
    thresholds = threshold_table(all_pred, all_rows)
    all_y = np.array([1.0 if r["within"] else 0.0 for r in all_rows])
    pooled = reliability(all_pred, all_y)
    model_data["samples"] = {"train": len(train), "held_out": len(held),
                             "train_within_rate": round(float(y.mean()), 4)}  # fmt: skip
    MODEL_PATH.write_text(json.dumps(model_data, indent=2) + "\n")
    calibration = {
        "reliability_held_out": table,
        "reliability_all": pooled,
        "thresholds_all": thresholds,
        "held_out": [
            {
                "condition": r["condition"],
                "seed": r["seed"],
                "features": {k: round(v, 4) for k, v in r["features"].items()},
                "within": r["within"],
            }
            for r in held
        ],
    }
    CALIBRATION_PATH.write_text(one_per_line(calibration))
    draw(
        table,
        pooled,
        FIGURE_PATH,
        f"confidence on {len(held)} held-out answers "
        f"({args.held_out} seeds x {len(CONDITIONS)} conditions + {len(ALL_FAULTS)} faults)",
    )
    write_doc(doc_tables(model_data, table, thresholds, len(held)))
    _print(model_data, table, thresholds, time.perf_counter() - started)
    return 0


def _print(model: dict, table: list[dict], thresholds: list[dict], wall_s: float) -> None:
    """The fitted terms, the held-out reliability table and the threshold table."""
    print(f"intercept {model['intercept']:+.3f}")
    for t in model["terms"]:
        print(f"  {t['feature']:<22} weight {t['weight']:+9.4f}  typical {t['typical']:.3f}")
    print("held-out reliability: bin, count, mean predicted, observed within 4 mm")
    for b in table:
        if b["count"]:
            print(f"  [{b['bin'][0]:.2f}, {b['bin'][1]:.2f})  {b['count']:>4}  "
                  f"{b['predicted']:.3f}  {b['observed']:.3f}")  # fmt: skip
    print("threshold, refused (fair, faults), wrong given, within rate given, good refused")
    for t in thresholds:
        print(f"  {t['threshold']:.2f}  {t['refused_fair']:.3f}  {t['refused_faults']:.3f}  "
              f"{t['wrong_given']:>3}  {t['within_rate_given']}  {t['good_refused']}")  # fmt: skip
    print(f"{wall_s:.0f} s")


if __name__ == "__main__":
    sys.exit(main())
