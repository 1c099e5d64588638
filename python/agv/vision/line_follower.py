"""Python front of the C++ line pipeline (agv._core): its types, under one import.

LineParams(**fields) is a keyword constructor whose defaults are the C++ struct's; the robot's
configuration builds it from `AgvConfig.line` (agv.config.LineConfig.to_params).
"""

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
    "process_reference",
]
