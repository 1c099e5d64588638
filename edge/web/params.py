"""Query-parameter parsing with typed errors that name the bad value: each endpoint names the
parameters it takes, and an unknown or repeated one is refused rather than ignored."""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping

from werkzeug.datastructures import MultiDict

from edge.errors import BadParameterError
from edge.web.openapi import INT_LIST_PATTERN

INT_RE = re.compile(r"[+-]?[0-9]+")  # ASCII digits only (int() also takes "1_0", "٣")
INT_LIST_RE = re.compile(INT_LIST_PATTERN)
# parameters of one endpoint sent to another
ELSEWHERE = {
    "storageid": "storageId belongs to the original demo's /AI_Service/compute_deliveryInformation"
    " (numbered the other way); here it is destination",
    "camerahostname": "cameraHostname belongs to /AI_Service/compute_deliveryInformation",
}


def check_names(args: MultiDict[str, str], taken: tuple[str, ...]) -> None:
    """BadParameterError naming any parameter the endpoint does not take (with the likely
    intended one) or one given more than once."""
    unknown = [name for name in dict.fromkeys(args.keys()) if name not in taken]
    if unknown:
        hints = [_hint(name, taken) for name in unknown[:5]]
        raise BadParameterError(
            f"unknown query parameter{'s' if len(unknown) > 1 else ''} {', '.join(hints)}; "
            f"this endpoint takes {', '.join(taken)}"
        )
    repeated = [name for name in taken if len(args.getlist(name)) > 1]
    if repeated:
        name = repeated[0]
        raise BadParameterError(
            f"query parameter {name} is given {len(args.getlist(name))} times; give it once"
            + (" (a list is comma-separated: exclude=1,3)" if name == "exclude" else "")
        )


def _hint(name: str, taken: tuple[str, ...]) -> str:
    """The name quoted, with the closest taken name if one is close ("dest" -> destination)."""
    shown = repr(name[:40])
    if name.lower() in ELSEWHERE and name.lower() not in (t.lower() for t in taken):
        return f"{shown} ({ELSEWHERE[name.lower()]})"
    close = difflib.get_close_matches(name.lower(), [t.lower() for t in taken], 1, 0.5)
    if not close:
        return shown
    meant = next(t for t in taken if t.lower() == close[0])
    return f"{shown} (did you mean {meant}?)"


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
