"""Onboard frames with known truth under each named light condition: the robot on the main line
at a seeded offset and heading, the frame the simulator renders there, and the column where the
tape's dark pixels in the line pipeline's region of interest have their centroid (the projected
tape, each row weighted by its width in pixels, as the pipeline's centroid weighs it)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from agv.config import LineConfig
from agv.sim.cameras import FisheyeCamera
from agv.sim.config import SimConfig
from agv.sim.world import SimWorld

MAIN_LINE_Y_MM = -400.0
STRETCHES_MM = ((-330.0, -60.0), (160.0, 240.0))  # no junction in the ROI from there
TAPE_HALF_MM = 10.0


@dataclass(frozen=True)
class TruthFrame:
    """One rendered frame, the tape's true centroid column in the ROI and the pose."""

    image_bgr: np.ndarray
    centre_u_px: float
    x_mm: float
    lateral_mm: float
    heading_rad: float


def tape_centroid_u_px(camera: FisheyeCamera, line: LineConfig, lateral_mm: float,
                       heading_rad: float) -> float:  # fmt: skip
    """The centroid column of the tape in the ROI for a robot lateral_mm left of the tape's
    centre line, turned heading_rad from it (robot frame: the tape along x)."""
    along = np.linspace(40.0, 600.0, 2000)  # along the tape (cell +x) from the robot
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    edges = []
    for side in (-TAPE_HALF_MM, TAPE_HALF_MM):
        d = side + lateral_mm  # the edge's cell y relative to the robot (cell -y: its left)
        pts = np.stack([along * c + d * s, along * s - d * c], axis=1)  # cell -> robot frame
        edges.append(camera.project(pts))
    rows = np.arange(line.roi_y_px, line.roi_y_px + line.roi_height_px, dtype=np.float64)
    u = [np.interp(rows, e[::-1, 1], e[::-1, 0]) for e in edges]
    width = np.abs(u[1] - u[0])
    centre = 0.5 * (u[0] + u[1])
    return float(np.sum(centre * width) / np.sum(width))


def truth_frames(condition: str, count: int, seed: int = 0) -> Iterator[TruthFrame]:
    """`count` frames on the main line under the named condition ("" nominal), seeded."""
    world = SimWorld(None, seed=seed, config=SimConfig(light_condition=condition))
    camera, line = world.config.onboard_camera, LineConfig()
    rng = np.random.default_rng(seed)
    for k in range(count):
        lo, hi = STRETCHES_MM[k % len(STRETCHES_MM)]
        x_mm = float(rng.uniform(lo, hi))
        lateral_mm = float(rng.uniform(-8.0, 8.0))
        heading_rad = math.radians(float(rng.uniform(-3.0, 3.0)))
        world.step(float(rng.uniform(0.2, 1.0)))  # exposure steps and flicker move on
        world.set_pose(x_mm, MAIN_LINE_Y_MM - lateral_mm, heading_rad)
        yield TruthFrame(
            world.render_onboard(),
            tape_centroid_u_px(camera, line, lateral_mm, heading_rad),
            x_mm,
            lateral_mm,
            heading_rad,
        )
