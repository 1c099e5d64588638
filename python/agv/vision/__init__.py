"""Onboard vision: the C++ line pipeline's Python front and synthetic test frames.

A typed front over agv._core (its stub, _core.pyi, gives the types); it imports nothing else of
agv. LineParams(**fields) is a keyword constructor whose defaults are the C++ struct's; the
robot's configuration builds it from `AgvConfig.line` (agv.config.LineConfig.to_params).
"""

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
    "process_reference",
]
