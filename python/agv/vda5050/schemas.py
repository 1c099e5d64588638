"""The official VDA 5050 2.1.0 JSON schemas (draft 2020-12), read as they are published."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator, FormatChecker

SCHEMA_DIR = Path(__file__).with_name("schemas")
MESSAGE_KINDS = (
    "connection",
    "factsheet",
    "instantActions",
    "order",
    "state",
    "visualization",
)


class InvalidMessageError(ValueError):
    """A message that its VDA 5050 schema refuses; `problems` lists each one."""

    def __init__(self, kind: str, problems: list[str]) -> None:
        super().__init__(f"{kind} message invalid: " + "; ".join(problems))
        self.kind = kind
        self.problems = problems


@cache
def validator(kind: str) -> Draft202012Validator:
    """The validator for one message kind (schema read once)."""
    if kind not in MESSAGE_KINDS:
        raise ValueError(f"message kind {kind!r}: one of {', '.join(MESSAGE_KINDS)}")
    schema = json.loads((SCHEMA_DIR / f"{kind}.schema").read_text(encoding="utf-8"))
    return Draft202012Validator(schema, format_checker=FormatChecker())


def problems(kind: str, message: Any) -> list[str]:
    """Every way the message breaks its schema, as 'path: reason' lines (empty when valid)."""
    found = []
    for error in sorted(validator(kind).iter_errors(message), key=lambda e: list(e.path)):
        where = "/".join(str(p) for p in error.path) or "(message)"
        found.append(f"{where}: {error.message}")
    return found


def validate(kind: str, message: Any) -> None:
    """Raise InvalidMessageError unless the message is valid for its kind."""
    found = problems(kind, message)
    if found:
        raise InvalidMessageError(kind, found)
