"""Onboard vision: the C++ line pipeline's Python front and synthetic test frames.

A typed front over agv._core; it imports nothing else of agv.
"""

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
