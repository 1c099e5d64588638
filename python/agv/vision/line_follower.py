"""Python front of the C++ line pipeline (agv._core): re-exports and a keyword constructor."""

from __future__ import annotations

from agv._core import (
    CodePath,
    JunctionType,
    LineObservation,
    LineParams,
    LinePipeline,
    process_reference,
)

__all__ = [
    "CodePath",
    "JunctionType",
    "LineObservation",
    "LineParams",
    "LinePipeline",
    "make_params",
    "process_reference",
]

_FIELDS = tuple(name for name in dir(LineParams()) if not name.startswith("_"))


def make_params(**fields: float) -> LineParams:
    """LineParams with the given fields changed; unknown names and bad values raise ValueError,
    values of the wrong type (a float for an int field, an int beyond 32 bits) TypeError."""
    params = LineParams()
    for name, value in fields.items():
        if name not in _FIELDS or callable(getattr(params, name)):
            raise ValueError(f"LineParams has no field {name!r} (fields: {', '.join(_FIELDS)})")
        try:
            setattr(params, name, value)
        except TypeError:
            kind = "a 32-bit int" if isinstance(getattr(params, name), int) else "a float"
            raise TypeError(f"LineParams.{name} = {value!r} must be {kind}") from None
    params.validate()
    return params
