"""Named, seeded lighting conditions of the simulated cell, for the command line, the mission
benchmark and the fault matrix: the harsh room's effects one at a time, and the older ones.

Each condition gives a Lighting (the floor's light, hard casts, the camera's harsh effects) and
the OnboardEffects it runs with; `light_condition(name, seed)` makes one, the same for a seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from agv.sim.config import OnboardEffects
from agv.sim.lighting import CameraLight, Cast, Lighting

# where the default cell's robot drives: the main line, the branches' last stretch before the
# tape ends (the final approach and the visual fix) and the branches' first half
MAIN_LINE_MM = ((-420.0, -400.0), (980.0, -400.0))
BRANCH_X_MM = (140.0, 420.0, 700.0, 980.0)
FINAL_APPROACH_Y_MM = (-170.0, -70.0)
EXPOSURE_STEP_S = (1.5, 4.0)  # time between two exposure steps (uniform)
SESSION_S = 1800.0  # exposure steps are drawn this far ahead


@dataclass(frozen=True)
class LightCondition:
    """One named condition: the light and the camera effects a SimConfig takes."""

    name: str
    lighting: Lighting
    effects: OnboardEffects


def light_condition(name: str, seed: int) -> LightCondition:
    """The named condition for a seed; ValueError naming the known ones for another name."""
    if name not in CONDITIONS:
        raise ValueError(f"unknown light condition {name!r} (known: {', '.join(CONDITIONS)})")
    rng = np.random.default_rng(np.random.SeedSequence([seed, len(name), *map(ord, name)]))
    lighting, effects = CONDITIONS[name](rng)
    return LightCondition(name, lighting, effects)


def _path_point(rng: np.random.Generator) -> tuple[float, float]:
    """A random point the robot drives over: half on a final approach, half on the main line."""
    return _path_point_along(rng)[0]


def _path_point_along(rng: np.random.Generator) -> tuple[tuple[float, float], float]:
    """A random point the robot drives over and the tape's direction there (rad)."""
    if rng.random() < 0.5:
        branch = (float(rng.choice(BRANCH_X_MM[:3])), float(rng.uniform(*FINAL_APPROACH_Y_MM)))
        return branch, 0.5 * math.pi
    (x0, y), (x1, _) = MAIN_LINE_MM
    return (float(rng.uniform(x0 + 150.0, x1 - 300.0)), y), 0.0


def _polygon(
    centre: tuple[float, float], half_mm: tuple[float, float], angle_rad: float, n: int = 4
) -> tuple[tuple[float, float], ...]:
    """A rectangle (n = 4) or an ellipse (n > 4) of the given half sizes, turned by angle."""
    if n == 4:
        pts = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    else:
        a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        pts = np.stack([np.cos(a), np.sin(a)], axis=1)
    pts = pts * half_mm
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    turned = pts @ np.array([[c, s], [-s, c]]) + centre
    return tuple((float(x), float(y)) for x, y in turned)


def hard_shadows(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """A person's and a shelf's shadows with sharp edges across the tape and the floor (at
    35 to 145 degrees to it)."""
    casts = []
    for _ in range(4):
        centre, along = _path_point_along(rng)
        angle = along + math.radians(float(rng.uniform(35.0, 145.0)))
        gain = float(rng.uniform(0.4, 0.55))
        if rng.random() < 0.5:  # a person: body and head
            casts.append(Cast(_polygon(centre, (230.0, 120.0), angle, 32), gain))
            head = (centre[0] + 300.0 * math.cos(angle), centre[1] + 300.0 * math.sin(angle))
            casts.append(Cast(_polygon(head, (70.0, 60.0), angle, 24), gain))
        else:  # a shelf: a long hard bar
            casts.append(Cast(_polygon(centre, (700.0, 90.0), angle), gain, 1.0))
    return Lighting(casts=tuple(casts)), OnboardEffects()


def arm_shadow(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """The robot's own arm casts a hard shadow across the view ahead, wherever it drives."""
    gain = float(rng.uniform(0.35, 0.45))
    return Lighting(camera=CameraLight(arm_shadow_gain=gain)), OnboardEffects()


def light_spots(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """Spotlights: hard-edged bright discs on the paths, and soft hot spots."""
    casts = []
    for _ in range(5):
        centre = _path_point(rng)
        r = float(rng.uniform(50.0, 140.0))
        casts.append(Cast(_polygon(centre, (r, r), 0.0, 48), float(rng.uniform(1.6, 1.9)), 2.0))
    spots = tuple(
        (*_path_point(rng), float(rng.uniform(80.0, 200.0)), float(rng.uniform(1.4, 1.8)))
        for _ in range(3)
    )
    return Lighting(spots=spots, casts=tuple(casts)), OnboardEffects()


def exposure_step(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """The camera's exposure jumps: to about half or nearly double, and back, every few s."""
    steps, t_s, high = [], 0.0, bool(rng.random() < 0.5)
    while t_s < SESSION_S:
        t_s += float(rng.uniform(*EXPOSURE_STEP_S))
        gain = float(rng.uniform(1.6, 1.9) if high else rng.uniform(0.4, 0.55))
        steps.append((t_s, gain))
        t_s += float(rng.uniform(*EXPOSURE_STEP_S))
        steps.append((t_s, 1.0))
        high = not high
    return Lighting(camera=CameraLight(exposure_steps=tuple(steps))), OnboardEffects()


def dim_noise(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """A dim room: the sensor's gain at its most still leaves under half the light,
    and multiplies its noise."""
    exposure = float(rng.uniform(0.4, 0.45))
    return Lighting(), OnboardEffects(exposure=exposure, noise_sigma=float(rng.uniform(6.0, 8.0)))


def flicker(hz: float) -> Callable[[np.random.Generator], tuple[Lighting, OnboardEffects]]:
    """Mains flicker at hz (twice the mains frequency), banded by the rolling shutter."""

    def make(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
        depth = float(rng.uniform(0.3, 0.4))
        light = CameraLight(flicker_depth=depth, flicker_hz=hz)
        return Lighting(camera=light), OnboardEffects()

    return make


def motion_blur(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """A long exposure (a dark room's auto exposure): 1/15 s to 1/12 s, streaks at cruise."""
    exposure_s = float(rng.uniform(1.0 / 15.0, 1.0 / 12.0))
    return Lighting(camera=CameraLight(exposure_time_s=exposure_s)), OnboardEffects()


def tape_glare(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """Glossy tape mirrors a grid of ceiling lamps (3 m apart): bright streaks on the tape."""
    ox, oy = rng.uniform(0.0, 3000.0, 2)
    lamps = tuple(
        (float(-6000.0 + ox + 3000.0 * i), float(-6000.0 + oy + 3000.0 * j), 2200.0)
        for i in range(6)
        for j in range(5)
    )
    light = CameraLight(tape_glare=float(rng.uniform(0.7, 0.9)), lamps_mm=lamps)
    return Lighting(camera=light), OnboardEffects()


def uneven_floor(rng: np.random.Generator) -> tuple[Lighting, OnboardEffects]:
    """A floor whose brightness varies across the cell: a strong gradient and wide pools."""
    angle = float(rng.uniform(0.0, 2.0 * math.pi))
    slope = float(rng.uniform(0.5, 0.7))
    spots = tuple(
        (float(rng.uniform(-400, 1100)), float(rng.uniform(-600, 200)),
         float(rng.uniform(350, 700)), float(rng.choice([0.5, 1.5])))
        for _ in range(3)
    )  # fmt: skip
    light = Lighting(gradient_per_m=(slope * math.cos(angle), slope * math.sin(angle)), spots=spots)
    return light, OnboardEffects()


# the fault matrix's earlier conditions, kept by name
DIM_LIGHT = Lighting(exposure=0.15, noise_sigma=4.0)  # 15 % of the normal light
GLARE_LIGHT = Lighting(
    exposure=1.5, spots=((-150.0, -400.0, 250.0, 1.5), (140.0, -250.0, 200.0, 1.4))
)
GLARE_EFFECTS = OnboardEffects(glare=1.0, exposure=1.2)
SPOTS_LIGHT = Lighting(  # hard shadows and a hot spot on the way out, at the junction
    spots=((-300.0, -400.0, 120.0, 0.3), (-100.0, -400.0, 120.0, 1.9), (140.0, -300.0, 120.0, 0.3))
)


def _fixed(light: Lighting, effects: OnboardEffects | None = None) -> Callable[..., object]:
    """A condition that is the same for every seed."""
    return lambda _rng: (light, effects or OnboardEffects())


CONDITIONS: dict[str, Callable[[np.random.Generator], tuple[Lighting, OnboardEffects]]] = {
    "hard_shadows": hard_shadows,
    "arm_shadow": arm_shadow,
    "light_spots": light_spots,
    "exposure_step": exposure_step,
    "dim_noise": dim_noise,
    "flicker_100hz": flicker(100.0),
    "flicker_120hz": flicker(120.0),
    "motion_blur": motion_blur,
    "tape_glare": tape_glare,
    "uneven_floor": uneven_floor,
    "dim": _fixed(DIM_LIGHT),  # type: ignore[dict-item]
    "glare": _fixed(GLARE_LIGHT, GLARE_EFFECTS),  # type: ignore[dict-item]
    "hard_spots": _fixed(SPOTS_LIGHT, GLARE_EFFECTS),  # type: ignore[dict-item]
}
HARSH = tuple(list(CONDITIONS)[:10])  # the harsh room's effects, one at a time
EARLIER = ("dim", "glare", "hard_spots")


def with_condition(lighting: Lighting, condition: LightCondition) -> Lighting:
    """The lighting with the condition's casts and camera effects added (for a lighting that
    changes from job to job under one condition)."""
    return replace(lighting, casts=condition.lighting.casts, camera=condition.lighting.camera)
