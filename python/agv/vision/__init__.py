"""Onboard vision: the C++ line pipeline's Python front and synthetic test frames."""

from agv.vision.line_follower import (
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
