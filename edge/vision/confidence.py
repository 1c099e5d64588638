"""Calibrated confidence of a destination's answer: the estimated probability that its drop
point lies within 4 mm of the truth. A logistic regression (Cox 1958) on the answer's features
(edge/vision/confidence_features.py), fitted by tools/calibrate_confidence.py on rendered scenes
under every light and camera condition of the benchmark; its coefficients are
confidence_model.json, next to this file, read once. docs/confidence.md shows the curve."""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from edge.errors import LowConfidenceError
from edge.vision.confidence_features import ConfidenceFeatures

MODEL_PATH = Path(__file__).with_name("confidence_model.json")
REASON_MIN_EFFECT = 0.5  # a feature is named as a reason when it lowers the logit this much


@dataclass(frozen=True)
class Term:
    """One feature's part of the logit: weight x the feature, clipped to [lo, hi], and taken as
    log(1 + x / log_unit) when log_unit > 0."""

    feature: str
    weight: float
    typical: float  # the feature in a typical good answer: the reasons are measured from it
    log_unit: float = 0.0
    lo: float = -math.inf
    hi: float = math.inf

    def value(self, x: float) -> float:
        """The feature as it enters the logit (before the weight)."""
        v = min(max(float(x), self.lo), self.hi)
        return math.log1p(max(v, 0.0) / self.log_unit) if self.log_unit > 0 else v

    def effect(self, x: float) -> float:
        """How much this value moves the logit from the typical value's."""
        return self.weight * (self.value(x) - self.value(self.typical))


@dataclass(frozen=True)
class Reason:
    """A feature that pulled the confidence down: its value, the typical one, the effect."""

    feature: str
    value: float
    typical: float
    effect: float  # on the logit (log-odds), negative

    def as_json(self) -> dict[str, Any]:
        """The reason as the 422 low_confidence body lists it."""
        return {
            "feature": self.feature,
            "value": round(self.value, 3),
            "typical": round(self.typical, 3),
            "effect": round(self.effect, 2),
        }


@dataclass(frozen=True)
class ConfidenceModel:
    """The fitted logistic regression: an intercept and one term per feature."""

    intercept: float
    terms: tuple[Term, ...]

    def logit(self, features: ConfidenceFeatures) -> float:
        """Log-odds that the answer is within 4 mm of the truth."""
        values = features.as_dict()
        return self.intercept + sum(t.weight * t.value(values[t.feature]) for t in self.terms)

    def predict(self, features: ConfidenceFeatures) -> float:
        """The confidence in [0, 1], rounded to 4 decimals."""
        z = self.logit(features)
        p = 1.0 / (1.0 + math.exp(-z)) if z >= 0 else math.exp(z) / (1.0 + math.exp(z))
        return round(p, 4)

    def reasons(self, features: ConfidenceFeatures) -> list[Reason]:
        """The features that lower the confidence by REASON_MIN_EFFECT or more from a typical
        good answer, the strongest first (at least the strongest one, whatever its effect)."""
        values = features.as_dict()
        found = sorted(
            (Reason(t.feature, values[t.feature], t.typical, t.effect(values[t.feature]))
             for t in self.terms),
            key=lambda r: r.effect,
        )  # fmt: skip
        strong = [r for r in found if r.effect <= -REASON_MIN_EFFECT]
        return strong or found[:1]

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ConfidenceModel:
        """The model from the calibration file's mapping; ValueError naming a bad entry."""
        known = set(ConfidenceFeatures.__dataclass_fields__)
        terms = []
        for entry in data["terms"]:
            if entry["feature"] not in known:
                raise ValueError(f"confidence model: unknown feature {entry['feature']!r}")
            terms.append(
                Term(
                    feature=str(entry["feature"]),
                    weight=float(entry["weight"]),
                    typical=float(entry["typical"]),
                    log_unit=float(entry.get("log_unit", 0.0)),
                    lo=float(entry.get("lo", -math.inf)),
                    hi=float(entry.get("hi", math.inf)),
                )
            )
        return cls(float(data["intercept"]), tuple(terms))


@functools.lru_cache(maxsize=4)
def load_confidence_model(path: Path = MODEL_PATH) -> ConfidenceModel:
    """The model in a calibration file (the shipped one by default), read once per path."""
    try:
        data = json.loads(Path(path).read_text())
        return ConfidenceModel.from_json(data)
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"confidence model {path} is unreadable: {error}") from error


def confidence(features: ConfidenceFeatures, model: ConfidenceModel | None = None) -> float:
    """The calibrated confidence of an answer (the shipped model unless one is given)."""
    return (model or load_confidence_model()).predict(features)


class Scored(Protocol):
    """A destination's answer as the threshold sees it."""

    destination: int
    confidence: float
    features: ConfidenceFeatures | None


def low_confidence_error(fitting: Sequence[Scored], threshold: float) -> LowConfidenceError:
    """The 422 for answers that all fit the object but are all below the threshold: the best
    one's confidence, the features that pulled it down, and every candidate's confidence."""
    best = max(fitting, key=lambda c: (c.confidence, -c.destination))
    reasons = load_confidence_model().reasons(best.features) if best.features else []
    named = ", ".join(f"{r.feature} {r.value:.3g} (typically {r.typical:.3g})" for r in reasons)
    return LowConfidenceError(
        f"confidence {best.confidence:.2f} of destination {best.destination} (the best of "
        f"{len(fitting)} that fit the object) is below min_confidence {threshold:.2f}"
        + (f": {named}" if named else ""),
        threshold=threshold,
        confidence=best.confidence,
        destination=best.destination,
        reasons=[r.as_json() for r in reasons],
        candidates=[{"destination": c.destination, "confidence": c.confidence} for c in fitting],
    )
