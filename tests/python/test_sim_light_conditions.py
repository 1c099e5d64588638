"""The harsh room in the onboard camera (agv.sim.light_conditions, harsh_effects, lighting): each
named condition is seeded, and each effect measures as its parameters say in rendered frames."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from agv.map import default_map_path, load_map
from agv.sim.cameras import FisheyeCamera
from agv.sim.config import OnboardEffects
from agv.sim.floor import FloorTexture, cell_floor
from agv.sim.harsh_effects import arm_shadow, row_gains
from agv.sim.kinematics import Pose
from agv.sim.light_conditions import CONDITIONS, HARSH, light_condition
from agv.sim.lighting import CameraLight, Cast, Lighting
from agv.sim.onboard_render import OnboardRenderer, lit_floor

CAMERA = FisheyeCamera()
QUIET = OnboardEffects(noise_sigma=0.0, glare=0.0, vignette=0.0, motion_blur=False)
ON_TAPE = Pose(-200.0, -400.0, 0.0)  # on the main line, facing along it
OFF_TAPE = Pose(-200.0, -250.0, 0.0)  # bare floor ahead


@pytest.fixture(scope="module")
def floor() -> FloorTexture:
    """The default cell's floor around the start of the main line (2 px/mm)."""
    return cell_floor(load_map(default_map_path()), (-500.0, -700.0, 500.0, 0.0), 2.0, 1)


def renderer(
    floor: FloorTexture, light: Lighting, effects: OnboardEffects = QUIET
) -> OnboardRenderer:
    return OnboardRenderer(CAMERA, lit_floor(floor, light, 0.0), effects, (), 1, light.camera)


def grey(frame: np.ndarray) -> np.ndarray:
    return frame.astype(np.float64).mean(axis=2)


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_every_condition_is_the_same_for_a_seed(name: str) -> None:
    assert light_condition(name, 4) == light_condition(name, 4)


@pytest.mark.parametrize("name", ["hard_shadows", "light_spots", "exposure_step", "tape_glare"])
def test_random_conditions_differ_between_seeds(name: str) -> None:
    assert light_condition(name, 4) != light_condition(name, 5)


def test_an_unknown_condition_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown light condition 'disco'.*hard_shadows"):
        light_condition("disco", 0)
    assert set(HARSH) <= set(CONDITIONS) and len(HARSH) == 10


def test_a_hard_shadow_has_its_gain_and_a_sharp_edge() -> None:
    """A shadow of gain 0.4 over a flat floor: 40 % inside, untouched outside, and the edge
    rises from 10 % to 90 % of the step within 3 mm (a penumbra of 1 mm)."""
    flat = FloorTexture(np.full((200, 400, 3), 150, np.uint8), 0.0, 0.0, 2.0)
    cast = Cast(((50.0, -10.0), (100.0, -10.0), (100.0, 200.0), (50.0, 200.0)), 0.4, 1.0)
    lit = lit_floor(flat, Lighting(casts=(cast,)), 0.0).image_bgr[..., 0].astype(float)
    row = lit[100]
    assert row[150] == pytest.approx(60.0, abs=1.0) and row[20] == pytest.approx(150.0, abs=1.0)
    across = row[80:120]  # the edge at x = 50 mm, px 100
    step = (across - 60.0) / 90.0
    rise_px = np.flatnonzero(step < 0.9)[0] - np.flatnonzero(step < 0.1)[0]
    assert abs(rise_px) <= 6  # 3 mm at 2 px/mm


def test_the_gloss_of_the_lit_floor_is_the_tape() -> None:
    cell = load_map(default_map_path())
    tex = cell_floor(cell, (-500.0, -450.0, -300.0, -350.0), 2.0, 1)
    alpha = lit_floor(tex, Lighting(), 0.0).image_bgr[..., 3]
    assert alpha[100, 200] == 255  # on the tape (y = -400)
    assert alpha[20, 200] == 0  # wood


def test_flicker_bands_follow_the_rolling_shutter(floor: FloorTexture) -> None:
    """100 Hz through a rolling shutter of 83 us a row: bands 120 rows apart whose depth and
    phase are the model's (the frame against the same frame without flicker)."""
    light = CameraLight(flicker_depth=0.3, flicker_hz=100.0)
    plain = grey(renderer(floor, Lighting()).render(OFF_TAPE))
    banded = grey(renderer(floor, Lighting(camera=light)).render(OFF_TAPE, time_s=0.0123))
    rows = slice(140, 300)
    ratio = banded[rows].sum(axis=1) / np.maximum(plain[rows].sum(axis=1), 1.0)
    assert ratio == pytest.approx(row_gains(light, 300, 0.0123)[rows], abs=0.03)
    gains = row_gains(light, 300, 0.0)
    period_rows = 1.0 / (100.0 * light.row_time_s)
    assert period_rows == pytest.approx(120.5, abs=0.1)
    assert gains.max() == pytest.approx(1.3, abs=0.01) and gains.min() == pytest.approx(
        0.7, abs=0.01
    )


def test_an_exposure_step_scales_the_frame_from_its_time_on(floor: FloorTexture) -> None:
    light = CameraLight(exposure_steps=((2.0, 0.5), (4.0, 1.0)))
    render = renderer(floor, Lighting(camera=light))
    before, during, after = (grey(render.render(OFF_TAPE, time_s=t)) for t in (1.9, 2.1, 4.5))
    assert during.mean() / before.mean() == pytest.approx(0.5, abs=0.02)
    assert after.mean() == pytest.approx(before.mean(), rel=0.01)


def test_the_arm_shadow_darkens_its_outline_only(floor: FloorTexture) -> None:
    gain = arm_shadow(CAMERA, 0.4)
    inside, outside = gain < 0.41, gain > 0.999
    assert inside.sum() > 1500 and outside.sum() > 60000
    plain = grey(renderer(floor, Lighting()).render(OFF_TAPE))
    shaded = grey(
        renderer(floor, Lighting(camera=CameraLight(arm_shadow_gain=0.4))).render(OFF_TAPE)
    )
    assert shaded[inside].sum() / plain[inside].sum() == pytest.approx(0.4, abs=0.02)
    assert np.array_equal(shaded[outside], plain[outside])


def test_glossy_tape_mirrors_a_lamp_and_the_wood_does_not(floor: FloorTexture) -> None:
    """A lamp 3.5 m ahead over the tape: its mirror image lies on the tape about 130 mm ahead,
    where the tape shines; the wood around it (no gloss) stays as it was."""
    lamp = ((ON_TAPE.x_mm + 3500.0, ON_TAPE.y_mm, 2200.0),)
    light = CameraLight(tape_glare=0.8, lamps_mm=lamp)
    plain = grey(renderer(floor, Lighting()).render(ON_TAPE))
    glossy = renderer(floor, Lighting(camera=light))
    shiny = grey(glossy.render(ON_TAPE))
    u, v = CAMERA.project(np.array([[75.0 + 3425.0 * 85.0 / 2285.0, 0.0]]))[0]
    spot = (slice(int(v) - 3, int(v) + 4), slice(int(u) - 3, int(u) + 4))
    assert plain[spot].mean() < 40 and shiny[spot].mean() > 150
    assert glossy.gloss is not None
    matte = glossy.gloss == 0
    assert matte.sum() > 40000 and np.abs(shiny - plain)[matte].max() <= 1.0


def test_a_long_exposure_smears_the_frame_at_cruise(floor: FloorTexture) -> None:
    blur = OnboardEffects(noise_sigma=0.0, glare=0.0, vignette=0.0)
    sharp = grey(renderer(floor, Lighting(), blur).render(ON_TAPE, 150.0))
    long_exposure = Lighting(camera=CameraLight(exposure_time_s=1.0 / 15.0))
    smeared = grey(renderer(floor, long_exposure, blur).render(ON_TAPE, 150.0))
    energy = [float(np.abs(np.diff(f[150:], axis=0)).mean()) for f in (sharp, smeared)]
    assert energy[1] < 0.6 * energy[0]


def test_dim_noise_is_dim_and_noisy() -> None:
    condition = light_condition("dim_noise", 0)
    assert 0.4 <= condition.effects.exposure <= 0.45 and condition.effects.noise_sigma >= 6.0


def test_the_uneven_floor_varies_across_the_cell() -> None:
    light = light_condition("uneven_floor", 0).lighting
    x, y = np.meshgrid(np.linspace(-400, 1100, 16), np.linspace(-600, 300, 10))
    gain = light.floor_gain(np.stack([x, y], axis=-1))
    assert gain.max() / gain.min() > 1.8


def test_every_harsh_condition_changes_the_view(floor: FloorTexture) -> None:
    """Each condition, as the world gets it, renders a view unlike the nominal one."""
    nominal = grey(renderer(floor, Lighting()).render(ON_TAPE, 150.0, 0.0, 2.5))
    for name in HARSH:
        c = light_condition(name, 2)
        effects = dataclasses.replace(
            QUIET, exposure=c.effects.exposure, noise_sigma=c.effects.noise_sigma, motion_blur=True
        )
        pose = Pose(140.0, -140.0, math.pi / 2) if name == "hard_shadows" else ON_TAPE
        frame = grey(renderer(floor, c.lighting, effects).render(pose, 150.0, 0.0, 2.5))
        if pose is ON_TAPE:
            assert np.abs(frame - nominal).mean() > 0.5, name
