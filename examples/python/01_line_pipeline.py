"""Example 1: the C++ line pipeline (agv.vision over agv._core) on synthetic onboard frames.

A straight tape 30 px right of the image axis and a T junction ahead, both from
agv.vision.synthetic_frames (seeded, with their true path centre); prints what the pipeline saw.
"""

from __future__ import annotations

import math

from agv.vision import LineParams, LinePipeline
from agv.vision.synthetic_frames import FrameKind, FrameSpec, render


def main() -> int:
    """Process two synthetic frames and print the observations against the truth."""
    pipeline = LinePipeline(LineParams(erode_iterations=8, dilate_iterations=5))
    for spec in (
        FrameSpec(kind=FrameKind.straight, offset_px=30.0, seed=1),
        FrameSpec(kind=FrameKind.t_junction, offset_px=-10.0, seed=2),
    ):
        frame = render(spec)
        obs = pipeline.process(frame.image)
        centroid_error_px = abs(obs.centroid_x_px - frame.centre_x_px)
        print(f"{spec.kind.value}: path_found {obs.path_found}, junction {obs.junction.name}")
        print(
            f"  centroid x {obs.centroid_x_px:.1f} px (truth {frame.centre_x_px:.1f}), "
            f"error {obs.error:+.3f}, coverage {obs.coverage:.3f}, contrast {obs.contrast:.0f}"
        )
        print(f"  centroid error {centroid_error_px:.2f} px")
        if not (obs.path_found and math.isfinite(centroid_error_px)):
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
