"""Query-parameter parsing with typed errors that name the bad value."""

from __future__ import annotations

import re
from collections.abc import Mapping

from edge.errors import BadParameterError
from edge.web.openapi import INT_LIST_PATTERN

INT_RE = re.compile(r"[+-]?[0-9]+")  # ASCII digits only (int() also takes "1_0", "٣")
INT_LIST_RE = re.compile(INT_LIST_PATTERN)


def optional_int(args: Mapping[str, str], name: str) -> int | None:
    """An optional integer parameter; BadParameterError if present but not an integer."""
    raw = args.get(name)
    if raw is None:
        return None
    if not INT_RE.fullmatch(raw):  # an empty value too: the document says integer
        raise BadParameterError(f"{name}={raw[:80]!r} is not an integer")
    return int(raw)


def required_int(args: Mapping[str, str], name: str) -> int:
    """A required integer parameter."""
    value = optional_int(args, name)
    if value is None:
        raise BadParameterError(f"missing required parameter {name}")
    return value


def int_list(args: Mapping[str, str], name: str) -> list[int]:
    """A comma-separated list of integers ("1,3"); empty if absent."""
    raw = args.get(name, "")
    if not INT_LIST_RE.fullmatch(raw):
        raise BadParameterError(f"{name}={raw[:80]!r} is not a comma-separated list of integers")
    return [int(p) for p in raw.split(",") if p.strip()]
