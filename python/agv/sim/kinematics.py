"""Tracked differential drive with first-order motor lag (unicycle model, exact per step).

Model: differential-drive kinematics as in Siegwart, Nourbakhsh & Scaramuzza, *Introduction to
Autonomous Mobile Robots* (2nd ed., section 3.2); tracks treated as wheels with a slip factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agv.map.frames import wrap_angle
from agv.sim.config import DriveConfig

MOVING_MM_S = 1.0  # both tracks together slower than this: the base stands still


@dataclass(frozen=True)
class Pose:
    """Robot pose in the cell frame; heading from +x toward +y (grows on a physical right turn)."""

    x_mm: float
    y_mm: float
    heading_rad: float


@dataclass
class DriveState:
    """Integrator state: pose and the two track speeds."""

    x_mm: float
    y_mm: float
    heading_rad: float
    left_mm_s: float = 0.0
    right_mm_s: float = 0.0


def drive_step(
    state: DriveState,
    cmd_left: float,
    cmd_right: float,
    dt_s: float,
    cfg: DriveConfig,
    rng: np.random.Generator | None,
) -> None:
    """Advance the tracks and the pose by dt_s (in place)."""
    mean_l, mean_r = _lag_tracks(state, cmd_left, cmd_right, dt_s, cfg)
    grip = 1.0 - cfg.slip
    vl, vr = mean_l * grip, mean_r * grip
    yaw_noise = 0.0
    if rng is not None and (cfg.speed_noise > 0 or cfg.yaw_noise_rad_s > 0):
        nl, nr, ny = rng.standard_normal(3)
        vl *= 1.0 + cfg.speed_noise * nl
        vr *= 1.0 + cfg.speed_noise * nr
        # the ground turns a moving base, not one at rest (the draw is made either way, so a
        # seeded run keeps its random stream)
        moving = abs(mean_l) + abs(mean_r) > MOVING_MM_S
        yaw_noise = cfg.yaw_noise_rad_s * ny if moving else 0.0
    # The cell frame's z axis points into the floor: a faster left track turns right (+heading).
    omega = (vl - vr) / cfg.track_width_mm + yaw_noise
    _move_on_arc(state, 0.5 * (vl + vr), omega, dt_s)


def _lag_tracks(
    state: DriveState, cmd_left: float, cmd_right: float, dt_s: float, cfg: DriveConfig
) -> tuple[float, float]:
    """Advance the track speeds (in place); returns their mean over the step in [mm/s]."""
    # Exact first-order lag over the step: the mean speed drives the pose, the end speed is kept.
    tau = cfg.motor_time_constant_s
    decay = math.exp(-dt_s / tau) if tau > 0 else 0.0
    mean_factor = tau / dt_s * (1.0 - decay) if tau > 0 else 0.0
    target_l, target_r = cmd_left * cfg.top_speed_mm_s, cmd_right * cfg.top_speed_mm_s
    mean_l = target_l + (state.left_mm_s - target_l) * mean_factor
    mean_r = target_r + (state.right_mm_s - target_r) * mean_factor
    state.left_mm_s = target_l + (state.left_mm_s - target_l) * decay
    state.right_mm_s = target_r + (state.right_mm_s - target_r) * decay
    return mean_l, mean_r


def _move_on_arc(state: DriveState, v_mm_s: float, omega_rad_s: float, dt_s: float) -> None:
    """Move the pose (in place) along the circular arc of constant speed and turn rate."""
    dtheta = omega_rad_s * dt_s
    heading = state.heading_rad
    if abs(dtheta) < 1e-9:
        dx, dy = v_mm_s * dt_s * math.cos(heading), v_mm_s * dt_s * math.sin(heading)
    else:
        r = v_mm_s / omega_rad_s
        dx = r * (math.sin(heading + dtheta) - math.sin(heading))
        dy = -r * (math.cos(heading + dtheta) - math.cos(heading))
    state.x_mm += dx
    state.y_mm += dy
    state.heading_rad = wrap_angle(heading + dtheta)
