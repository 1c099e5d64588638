"""The condition library of the edge benchmark: each condition is seeded and deterministic,
changes what it says it changes, and keeps the truth right where the geometry changes."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest
from harness import conditions as cond
from harness import photometric as ph
from harness import shadows
from harness.condition_scores import is_wrong, markers_all_found, score_answer
from harness.shadows import fill_geometry, paper_margin_grey

from agv.sim.remote_scene import RemoteScene, render_remote_scene

SEED = 4321
SMALL = (820, 616)


def small_scene(seed: int = SEED) -> RemoteScene:
    """A scene rendered at 820 px (conditions keep the base's width), rendered once per seed."""
    return _rendered(seed)


@functools.lru_cache(maxsize=4)
def _rendered(seed: int) -> RemoteScene:
    """The cached render."""
    return render_remote_scene(seed, width=SMALL[0], height=SMALL[1])


def made(name: str, seed: int = SEED) -> cond.ConditionScene:
    """The small scene under a condition."""
    return cond.make_condition(name, seed, small_scene(seed))


def decode(jpeg: bytes, flags: int = cv2.IMREAD_COLOR) -> np.ndarray:
    """The decoded JPEG (it must decode)."""
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), flags)
    assert image is not None
    return image


def grey(image: np.ndarray) -> np.ndarray:
    """Luma as float."""
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float64)


def paper_mask(scene: cond.ConditionScene, inset_mm: float = 3.0) -> np.ndarray:
    """Pixels inside the drop areas."""
    mask = np.zeros(scene.image_bgr.shape[:2], np.uint8)
    for a in scene.areas.values():
        fill_geometry(mask, a.polygon_mm.buffer(-inset_mm), scene.camera)
    return mask > 0


def test_names_cover_every_class_and_parse() -> None:
    assert len(cond.CONDITIONS) == 22 and len(set(cond.CONDITIONS)) == 22
    assert cond.parse_conditions("all") == list(cond.CONDITIONS)
    assert cond.parse_conditions("shadow_bands, greyscale") == ["shadow_bands", "greyscale"]
    with pytest.raises(cond.ConditionError, match="'sepia'"):
        cond.parse_conditions("greyscale,sepia")
    with pytest.raises(cond.ConditionError, match="unknown condition 'sepia'"):
        cond.make_condition("sepia", SEED, small_scene())


def test_a_base_scene_of_another_seed_is_refused() -> None:
    with pytest.raises(cond.ConditionError, match="seed 4321, not 7"):
        cond.make_condition("greyscale", 7, small_scene())


@pytest.mark.parametrize("name", [n for n in cond.CONDITIONS if n != "width_3280"])
def test_each_condition_is_seeded_and_deterministic(name: str) -> None:
    a, b = made(name), made(name)
    assert np.array_equal(a.image_bgr, b.image_bgr) and a.jpeg == b.jpeg
    assert a.details == b.details
    decoded = decode(a.jpeg)
    assert decoded.shape == a.image_bgr.shape
    if name in ("nominal", "width_820"):
        assert a.jpeg == small_scene().jpeg
    elif name == "jpeg_q25":  # the same photo, only stored coarser
        assert np.array_equal(a.image_bgr, small_scene().image_bgr) and a.jpeg != small_scene().jpeg
    elif name != "width_1640":
        assert not np.array_equal(a.image_bgr, small_scene().image_bgr)


@pytest.mark.parametrize(
    "name", ["cast_warm", "exposure_ramp", "glare", "shadow_bands", "occluded_marker"]
)
def test_another_seed_draws_other_parameters(name: str) -> None:
    assert made(name).details != made(name, SEED + 1).details


def test_greyscale_has_equal_channels_and_a_one_channel_jpeg() -> None:
    c = made("greyscale")
    assert np.array_equal(c.image_bgr[..., 0], c.image_bgr[..., 1])
    assert np.array_equal(c.image_bgr[..., 1], c.image_bgr[..., 2])
    assert decode(c.jpeg, cv2.IMREAD_UNCHANGED).ndim == 2


def test_desaturation_halves_the_chroma() -> None:
    base, c = small_scene().image_bgr.astype(float), made("desaturated_50").image_bgr.astype(float)
    chroma = lambda im: (im.max(axis=2) - im.min(axis=2)).mean()  # noqa: E731
    assert chroma(c) == pytest.approx(0.5 * chroma(base), rel=0.03)


def test_casts_shift_red_against_blue_and_grey_world_neutralises() -> None:
    ratio = lambda im: cv2.mean(im)[2] / cv2.mean(im)[0]  # noqa: E731
    base = ratio(small_scene().image_bgr)
    assert ratio(made("cast_warm").image_bgr) > 1.6 * base
    assert ratio(made("cast_cool").image_bgr) < 0.65 * base
    means = cv2.mean(made("neutral_white_balance").image_bgr)[:3]
    assert max(means) - min(means) < 2.0


def test_underexposure_follows_its_curves() -> None:
    base = small_scene().image_bgr
    gamma = made("under_gamma_1_9").image_bgr
    expected = np.clip(np.round(255 * 0.75 * (base / 255.0) ** 1.9), 0, 255)
    assert np.abs(gamma.astype(float) - expected).max() <= 0.5
    dark = made("under_2ev").image_bgr
    lin_ratio = ph.to_linear(dark).mean() / ph.to_linear(base).mean()
    assert lin_ratio == pytest.approx(0.25, rel=0.02)


def test_overexposure_clips_and_washes_out_the_top_row_most() -> None:
    c, base = made("over_1_5ev"), small_scene()
    assert ph.to_linear(c.image_bgr).mean() > 2.0 * ph.to_linear(base.image_bgr).mean()
    clipped = (c.image_bgr == 255).any(axis=2)
    top_v = int(c.markers_px[:5, 1].mean())  # M0..M4: the row nearer the top of the photo
    bottom_v = int(c.markers_px[5:, 1].mean())
    assert clipped[top_v - 10 : top_v + 10].mean() > clipped[bottom_v - 10 : bottom_v + 10].mean()
    assert clipped[top_v - 10 : top_v + 10].mean() > 0.5


def test_exposure_ramp_spans_minus_1_5_to_plus_1_ev() -> None:
    base, c = small_scene().image_bgr, made("exposure_ramp").image_bgr
    lin_b, lin_c = ph.to_linear(base)[..., 1], ph.to_linear(c)[..., 1]
    ok = (lin_b > 0.02) & (c[..., 1] < 250)  # neither too dark to measure nor clipped
    ev = np.log2(lin_c[ok] / lin_b[ok])
    assert np.percentile(ev, 0.5) == pytest.approx(-1.5, abs=0.15)
    assert np.percentile(ev, 99.5) == pytest.approx(1.0, abs=0.15)


@pytest.mark.parametrize("name", ["shadow_bands", "shadow_blobs"])
def test_shadows_darken_40_to_50_percent_across_a_marker_and_an_area(name: str) -> None:
    c, base = made(name), small_scene()
    gain = grey(c.image_bgr) / np.maximum(grey(base.image_bgr), 1.0)
    bright = grey(base.image_bgr) > 60
    assert 0.48 <= np.percentile(gain[bright], 0.5) <= 0.62
    assert all(0.40 <= d <= 0.50 for d in c.details["darkening"])  # type: ignore[attr-defined]
    at_markers = [gain[int(v), int(u)] for u, v in np.round(c.markers_px)]
    assert min(at_markers) < 0.8  # a marker in the shadow
    assert (gain[paper_mask(c)] < 0.75).mean() > 0.02  # part of the paper in the shadow
    ring = paper_mask(c, -30.0) & ~paper_mask(c, -5.0) & bright  # the floor around the areas
    assert (gain[ring] < 0.7).any() and (gain[ring] > 0.95).any()  # the shadow edge crosses it


@pytest.mark.parametrize("name", ["shadow_bands", "shadow_blobs"])
def test_shadows_keep_the_paper_25_levels_darker_than_the_shadowed_floor(name: str) -> None:
    for seed in (SEED, SEED + 1, SEED + 2):
        c = made(name, seed)
        for area in c.areas.values():
            margin = paper_margin_grey(c.image_bgr, small_scene(seed).image_bgr, c.camera, area)
            assert margin >= cond.PAPER_MARGIN_MIN_GREY
        assert c.details["paper_margin_grey"] >= cond.PAPER_MARGIN_MIN_GREY  # type: ignore[operator]


def test_shadows_that_would_swallow_the_paper_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(shadows, "SHADOW_DARKENING", (0.85, 0.9))
    monkeypatch.setattr(shadows, "SHADOW_ATTEMPTS", 3)
    with pytest.raises(cond.ShadowContrastError, match="needs 25"):
        made("shadow_bands")


@pytest.mark.parametrize("seed", [SEED, SEED + 1])
def test_glare_saturates_spots_beside_a_marker_but_never_buries_one_or_the_paper(seed: int) -> None:
    c, base = made("glare", seed), small_scene(seed)
    assert (c.image_bgr == 255).all(axis=2).sum() > 20
    paper = paper_mask(c)
    diff = np.abs(c.image_bgr.astype(int) - base.image_bgr.astype(int)).max(axis=2)
    assert diff[paper].max() <= 3
    spots = np.array(c.details["spots_px"])
    assert 2 <= len(spots) <= 3
    rim_px = np.linalg.norm(c.markers_px[5] - c.markers_px[0]) / 280.0 * 15.0  # 30 mm markers
    reach = np.hypot(*(c.markers_px[:, None, :] - spots[None, :, :2]).transpose(2, 0, 1))
    beyond_rim_sigma = (reach - rim_px) / spots[None, :, 2]  # markers x spots
    assert beyond_rim_sigma.min() >= 0.95  # no marker in a saturated core
    assert beyond_rim_sigma[:, 0].min() <= 1.7  # the first spot has a marker in its flank


def test_blur_kernels_have_their_size() -> None:
    dot = np.zeros((41, 41, 3), np.uint8)
    dot[20, 20] = 255
    line = ph.motion_blur(dot, 11.0, 0.0)[..., 0]
    cols = np.nonzero(line[20] > 0)[0]
    assert cols.max() - cols.min() + 1 == 11 and (line[:19] == 0).all()
    disc = ph.defocus(dot, 5.0)[..., 0]
    rows = np.nonzero(disc[:, 20] > 0)[0]
    assert rows.max() - rows.min() + 1 in (11, 13)
    assert made("motion_blur_11px").details["length_px"] == pytest.approx(11.0 * 820 / 3280)


def test_high_iso_noise_has_its_sigma() -> None:
    flat = np.full((200, 200, 3), 100, np.uint8)
    noisy = ph.sensor_noise(flat, np.random.default_rng(0), 6.0, 0.6).astype(float)
    assert noisy.std() == pytest.approx(np.sqrt(36 + 0.6 * 100), rel=0.05)


def test_jpeg_q25_is_coarser_than_the_renderers_q90() -> None:
    c, base = made("jpeg_q25"), small_scene()
    assert len(c.jpeg) < 0.5 * len(base.jpeg)
    decoded = decode(c.jpeg).astype(float)
    base_decoded = decode(base.jpeg)
    err = lambda d: np.abs(d - c.image_bgr).mean()  # noqa: E731
    assert err(decoded) > 1.5 * err(base_decoded.astype(float))


WIDTHS = [("width_820", (820, 616)), ("width_1640", (1640, 1232))]


@pytest.mark.parametrize(("name", "size"), WIDTHS)
def test_widths_render_at_their_size_with_scaled_truth(name: str, size: tuple[int, int]) -> None:
    c = made(name)
    assert (c.image_bgr.shape[1], c.image_bgr.shape[0]) == size
    assert (c.camera.width, c.camera.height) == size
    s = size[0] / SMALL[0]
    expected = (small_scene().markers_px + 0.5) * s - 0.5
    assert np.abs(c.markers_px - expected).max() < 0.05
    assert c.areas.keys() == small_scene().areas.keys()


def test_width_3280_is_the_full_frame() -> None:
    c = cond.make_condition("width_3280", SEED)
    assert c.image_bgr.shape == (2464, 3280, 3) and c.details == {"width_px": 3280}
    expected = (small_scene().markers_px + 0.5) * 4.0 - 0.5
    assert np.abs(c.markers_px - expected).max() < 0.05


def test_the_camera_on_the_other_side_keeps_the_cell_frame_truth() -> None:
    base, c = small_scene(), made("rotated_180")
    # M0..M9 of the cell frame: the turned camera sees Mi where the first one saw M(9-i)
    assert np.abs(c.markers_px - base.markers_px[::-1]).max() < 1e-6
    assert c.areas is base.areas  # the same drop points, in the same cell frame
    for area in c.areas.values():
        x, y = area.drop_point_mm
        seen = c.camera.project(np.array([[x, y]]))[0]
        mirrored = base.camera.project(np.array([[1120.0 - x, 280.0 - y]]))[0]
        assert np.abs(seen - mirrored).max() < 1e-6
        u, v = np.round(seen).astype(int)
        assert grey(c.image_bgr)[v, u] < 0.5 * np.median(grey(c.image_bgr))  # paper is there
    tape_mm = np.array([[420.0, -60.0], [700.0, -60.0]])  # two paths, 40 mm before their ends
    tape_px = c.camera.project(tape_mm)
    assert (tape_px[:, 1] > c.markers_px[:, 1].max()).all()  # below both marker rows
    for u, v in np.round(tape_px).astype(int):
        assert grey(c.image_bgr)[v, u] < 0.5 * np.median(grey(c.image_bgr))  # and seen there
    assert (base.camera.project(tape_mm)[:, 1] < base.markers_px[:, 1].min()).all()


def test_the_occluded_marker_is_about_half_covered_and_the_others_untouched() -> None:
    c, base = made("occluded_marker"), small_scene()
    i = int(c.details["occluded_marker"])  # type: ignore[call-overload]
    assert np.array_equal(c.markers_px, base.markers_px)
    changed = np.abs(c.image_bgr.astype(int) - base.image_bgr.astype(int)).max(axis=2) > 20
    r_px = np.linalg.norm(c.markers_px[5] - c.markers_px[0]) / 280.0 * 15.0  # 30 mm markers
    yy, xx = np.mgrid[0 : changed.shape[0], 0 : changed.shape[1]]
    for m, (u, v) in enumerate(c.markers_px):
        disc = np.hypot(xx - u, yy - v) < 0.8 * r_px
        if m == i:
            assert 0.3 < changed[disc].mean() < 0.6
        else:
            assert changed[disc].mean() == 0.0


def test_answers_are_scored_in_the_cell_frame() -> None:
    c = made("rotated_180")
    k, area = next(iter(c.areas.items()))
    x, y = area.drop_point_mm
    exact = score_answer(c, {"destination": k, "drop_point_mm": {"x": x, "y": y}, "confidence": 1})
    assert exact["drop_error_mm"] == pytest.approx(0.0) and not is_wrong(exact)
    turned = {"destination": k, "drop_point_mm": {"x": 1120 - x, "y": 280 - y}, "confidence": 0.9}
    assert is_wrong(score_answer(c, turned))
    body = {"markers_px": small_scene().markers_px.tolist(), "markers_recovered": []}
    assert markers_all_found(c, body)[0] is False  # numbered from the wrong end
    assert markers_all_found(c, {"markers_px": c.markers_px.tolist()})[0] is True
