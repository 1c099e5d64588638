"""Lighting of the floor: exposure, colour cast, a gradient, soft world-fixed light/shadow spots,
hard-edged casts (a person's or a shelf's shadow, a spotlight's disc), and the onboard camera's
effects of a harsh room (mains flicker through a rolling shutter, exposure steps, the arm's own
shadow, lamps reflected by glossy tape, a long exposure)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# the arm's shadow on the floor ahead in the robot frame (x forward, y left; mm): the forearm
# and the gripper lit from behind on the left, a band across the tape in the line's region
ARM_SHADOW_MM = ((96.0, 55.0), (118.0, 55.0), (160.0, -40.0), (138.0, -40.0))


@dataclass(frozen=True)
class Cast:
    """A hard-edged patch of light or shadow fixed to the floor: a polygon in the cell frame
    (mm), its gain (< 1 a shadow, > 1 a spotlight), its edge's blur (penumbra) in mm."""

    outline_mm: tuple[tuple[float, float], ...]
    gain: float
    penumbra_mm: float = 1.5


@dataclass(frozen=True)
class CameraLight:
    """The onboard camera's share of a harsh room; each effect is off at its default."""

    flicker_depth: float = 0.0  # light swing (fraction) at twice the mains frequency
    flicker_hz: float = 100.0  # the swing's frequency: 100 (50 Hz mains) or 120 (60 Hz)
    row_time_s: float = 8.3e-5  # rolling shutter: each row is exposed this much after the last
    exposure_steps: tuple[tuple[float, float], ...] = ()  # (from t_s, gain): sudden steps
    arm_shadow_gain: float = 1.0  # < 1: the arm's shadow (ARM_SHADOW_MM) in view, hard-edged
    tape_glare: float = 0.0  # peak brightness (0..1) of lamps reflected by the glossy tape
    lamps_mm: tuple[tuple[float, float, float], ...] = ()  # the lamps the tape reflects
    exposure_time_s: float | None = None  # a longer exposure (more motion blur); None: config
    noise_sigma: float | None = None  # sensor noise in grey levels; None: the config's

    def exposure_at(self, t_s: float) -> float:
        """The exposure gain of the step in force at t_s (1 before the first)."""
        gain = 1.0
        for start_s, step_gain in self.exposure_steps:
            if start_s > t_s:
                break
            gain = step_gain
        return gain


@dataclass(frozen=True)
class Lighting:
    """Illumination of the floor plus sensor effects; all gains are multiplicative."""

    exposure: float = 1.0
    colour_gain_bgr: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gradient_per_m: tuple[float, float] = (0.0, 0.0)  # gain change per metre along x, y
    spots: tuple[tuple[float, float, float, float], ...] = field(default=())  # x, y, r_mm, gain
    vignette: float = 0.25  # gain loss at the image corner
    noise_sigma: float = 3.0  # grey levels
    centre_mm: tuple[float, float] = (560.0, 140.0)
    casts: tuple[Cast, ...] = ()  # hard-edged shadows and light discs (onboard floor only)
    camera: CameraLight = field(default_factory=CameraLight)

    def floor_gain(self, points_mm: np.ndarray) -> np.ndarray:
        """Return the illumination gain at cell-frame floor points (... x 2)."""
        p = np.asarray(points_mm, dtype=np.float64)
        dx = (p[..., 0] - self.centre_mm[0]) / 1000.0
        dy = (p[..., 1] - self.centre_mm[1]) / 1000.0
        gain = self.exposure * (1.0 + self.gradient_per_m[0] * dx + self.gradient_per_m[1] * dy)
        for x, y, r, g in self.spots:
            d2 = ((p[..., 0] - x) ** 2 + (p[..., 1] - y) ** 2) / (r * r)
            gain = gain * (1.0 + (g - 1.0) * np.exp(-d2))
        return np.clip(gain, 0.05, 1.95)


def random_lighting(rng: np.random.Generator, strength: float = 1.0) -> Lighting:
    """Return varied but plausible lighting: dim to bright, warm to cool, uneven, a few shadows."""
    s = strength
    spots = []
    for _ in range(int(rng.integers(1, 4))):
        x, y = rng.uniform(-100, 1220), rng.uniform(-200, 480)
        gain = rng.choice([rng.uniform(0.6, 0.9), rng.uniform(1.1, 1.3)])
        spots.append((float(x), float(y), float(rng.uniform(120, 400)), float(1 + (gain - 1) * s)))
    angle = rng.uniform(0, 2 * math.pi)
    slope = rng.uniform(0.0, 0.35) * s
    return Lighting(
        exposure=float(1.0 + rng.uniform(-0.3, 0.15) * s),
        colour_gain_bgr=tuple(float(1.0 + rng.uniform(-0.08, 0.08) * s) for _ in range(3)),  # type: ignore[arg-type]
        gradient_per_m=(slope * math.cos(angle), slope * math.sin(angle)),
        spots=tuple(spots),
        vignette=float(rng.uniform(0.1, 0.35)),
        noise_sigma=float(rng.uniform(1.5, 5.0)),
    )
