"""The C++ line pipeline through agv._core, on synthetic onboard frames with known truth."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from agv import _core
from agv.vision import CodePath, JunctionType, LineParams, LinePipeline, process_reference
from agv.vision import synthetic_frames as sf

FRAMES_PER_KIND = 25
JUNCTION_OF = {
    sf.FrameKind.straight: JunctionType.none,
    sf.FrameKind.left_branch: JunctionType.left_branch,
    sf.FrameKind.right_branch: JunctionType.right_branch,
    sf.FrameKind.t_junction: JunctionType.t_junction,
    sf.FrameKind.cross: JunctionType.cross,
    sf.FrameKind.corner_left: JunctionType.corner_left,
    sf.FrameKind.corner_right: JunctionType.corner_right,
    sf.FrameKind.end_ahead: JunctionType.none,
}


@pytest.fixture(scope="module")
def pipeline() -> LinePipeline:
    return LinePipeline(LineParams())


def frames_of(kind: sf.FrameKind, seed: int) -> list[sf.SyntheticFrame]:
    return sf.frame_set(FRAMES_PER_KIND, seed=seed, kinds=(kind,))


@pytest.mark.parametrize("kind", [k for k in sf.FrameKind if k is not sf.FrameKind.terminal])
def test_centre_within_2px_and_class_for_each_kind(pipeline: LinePipeline, kind: sf.FrameKind):
    for frame in frames_of(kind, seed=100 + list(sf.FrameKind).index(kind)):
        obs = pipeline.process(frame.image)
        assert obs.path_found and not obs.terminal, frame.spec
        assert abs(obs.centroid_x_px - frame.centre_x_px) <= 2.0, frame.spec
        assert obs.junction == JUNCTION_OF[kind], frame.spec
        assert obs.end_ahead == (kind is sf.FrameKind.end_ahead), frame.spec


def test_terminal_frames_have_no_path(pipeline: LinePipeline):
    for frame in frames_of(sf.FrameKind.terminal, seed=7):
        obs = pipeline.process(frame.image)
        assert obs.terminal and not obs.path_found, frame.spec
        assert math.isnan(obs.centroid_x_px) and obs.error == 0.0
        assert obs.junction == JunctionType.none


def test_exits_match_the_junction_class(pipeline: LinePipeline):
    spec = sf.FrameSpec(kind=sf.FrameKind.left_branch, offset_px=10.0, seed=3)
    obs = pipeline.process(sf.render(spec).image)
    assert (obs.left_exit, obs.right_exit, obs.far_exit) == (True, False, True)
    spec = sf.FrameSpec(kind=sf.FrameKind.t_junction, offset_px=-10.0, seed=3)
    obs = pipeline.process(sf.render(spec).image)
    assert (obs.left_exit, obs.right_exit, obs.far_exit) == (True, True, False)


def test_error_is_normalised_and_signed(pipeline: LinePipeline):
    for offset in (-60.0, -20.0, 0.0, 35.0, 80.0):
        spec = sf.FrameSpec(offset_px=offset, seed=11)
        obs = pipeline.process(sf.render(spec).image)
        axis = (300 - 1) / 2
        assert obs.error == pytest.approx((obs.centroid_x_px - axis) / axis)
        assert obs.error == pytest.approx(offset / axis, abs=2.0 / axis)
        assert -1.0 <= obs.error <= 1.0


def test_coverage_and_otsu_threshold_are_reported(pipeline: LinePipeline):
    frame = sf.render(sf.FrameSpec(width_px=24.0, seed=5))
    obs = pipeline.process(frame.image)
    roi_area = 220 * 90
    assert obs.dark_px == pytest.approx(obs.coverage * roi_area)
    assert 0.10 < obs.coverage < 0.16  # 24 px tape, grown ~3 px a side by erode 8 / dilate 5
    assert 40 < obs.otsu_threshold < 170
    assert obs.contrast > 60


def test_brightness_changes_keep_the_centre(pipeline: LinePipeline):
    centres = []
    for brightness in (0.55, 0.8, 1.0, 1.3):
        spec = sf.FrameSpec(offset_px=22.0, brightness=brightness, seed=9)
        centres.append(pipeline.process(sf.render(spec).image).centroid_x_px)
    assert max(centres) - min(centres) < 1.0


def test_fast_equals_the_plain_full_frame_version():
    variants = [
        LineParams(),
        LineParams(erode_iterations=2, dilate_iterations=7),
        LineParams(roi_x_px=0, roi_y_px=210, roi_width_px=300, roi_height_px=90),
    ]
    for params in variants:
        fast = LinePipeline(params)
        for frame in sf.frame_set(27, seed=21) + glare_frames(18, seed=22):
            a = fast.process(frame.image)
            b = process_reference(frame.image, params)
            assert (a.path_found, a.junction, a.dark_px, a.otsu_threshold) == (
                b.path_found,
                b.junction,
                b.dark_px,
                b.otsu_threshold,
            )
            assert (a.left_exit, a.right_exit, a.far_exit) == (
                b.left_exit,
                b.right_exit,
                b.far_exit,
            )
            if a.path_found:
                assert a.centroid_x_px == b.centroid_x_px


def glare_frames(count: int, seed: int) -> list[sf.SyntheticFrame]:
    """count dim frames with a large glare spot, cycling through every kind."""
    rng = np.random.default_rng(seed)
    kinds = list(sf.FrameKind)
    specs = [sf.with_glare(rng, sf.random_spec(rng, kinds[i % len(kinds)])) for i in range(count)]
    return [sf.render(spec) for spec in specs]


def is_right(obs: _core.LineObservation, frame: sf.SyntheticFrame) -> bool:
    """The observation has the frame's class and, where there is a path, its centre within 2 px
    (a terminal under glare may also be an unusable view: no path, no terminal)."""
    kind = frame.spec.kind
    if kind is sf.FrameKind.terminal:
        return not obs.path_found
    return (
        obs.path_found
        and abs(obs.centroid_x_px - frame.centre_x_px) <= 2.0
        and obs.junction == JUNCTION_OF[kind]
    )


@pytest.mark.parametrize("kind", list(sf.FrameKind))
def test_glare_keeps_the_centre_within_2px_and_the_class(pipeline: LinePipeline, kind):
    """A saturated glare spot fools neither the shaded pipeline nor Otsu split again under glare;
    plain Otsu (shading off, max_dark_fraction 1) it does."""
    plain = LinePipeline(LineParams(max_dark_fraction=1.0, shading_radius_px=0))
    otsu = LinePipeline(LineParams(shading_radius_px=0))
    rng = np.random.default_rng(200 + list(sf.FrameKind).index(kind))
    frames = [sf.render(sf.with_glare(rng, sf.random_spec(rng, kind))) for _ in range(12)]
    for frame in frames:
        obs = pipeline.process(frame.image)
        assert is_right(obs, frame), (frame.spec, obs)
        assert not obs.path_found or obs.coverage <= 0.6  # a path never covers most of the ROI
        assert is_right(otsu.process(frame.image), frame), frame.spec
    fooled = [not is_right(plain.process(f.image), f) for f in frames]
    assert sum(fooled) >= 6  # the frames are hard: without the split at least half go wrong


def test_glare_alone_is_a_terminal_not_a_path_of_95_percent(pipeline: LinePipeline):
    """Floor and glare alone: against the floor around each pixel nothing is dark (a terminal);
    one Otsu threshold takes them for tape filling the view (split again: neither path nor
    terminal)."""
    spec = sf.FrameSpec(kind=sf.FrameKind.terminal, brightness=0.7, glare_radius_px=25.0, seed=5)
    frame = sf.render(spec)
    plain = LinePipeline(LineParams(max_dark_fraction=1.0, shading_radius_px=0))
    assert plain.process(frame.image).path_found  # the reported failure
    assert plain.process(frame.image).coverage > 0.9
    otsu = LinePipeline(LineParams(shading_radius_px=0)).process(frame.image)
    assert not otsu.path_found and not otsu.terminal
    obs = pipeline.process(frame.image)
    assert not obs.path_found and obs.terminal and obs.coverage < 0.01
    bare = pipeline.process(sf.render(dataclasses.replace(spec, glare_radius_px=0.0)).image)
    assert not bare.path_found and bare.terminal  # without the glare: a terminal too


HARSH = [light for light in sf.Light if light is not sf.Light.nominal]


@pytest.mark.parametrize("light", HARSH)
def test_harsh_light_keeps_the_centre_within_2px(pipeline: LinePipeline, light: sf.Light):
    """Each harsh light condition, over every kind with a path: the centre within 2 px of the
    truth; one Otsu threshold for the whole ROI (shading off) misses it under some of them."""
    kinds = [k for k in sf.FrameKind if k is not sf.FrameKind.terminal]
    rng = np.random.default_rng(700 + list(sf.Light).index(light))
    specs = [sf.random_spec(rng, kinds[i % len(kinds)]) for i in range(2 * len(kinds))]
    for spec in specs:
        frame = sf.render(dataclasses.replace(spec, light=light))
        obs = pipeline.process(frame.image)
        assert obs.path_found and not obs.terminal, frame.spec
        assert abs(obs.centroid_x_px - frame.centre_x_px) <= 2.0, (frame.spec, obs)


@pytest.mark.parametrize("light", [sf.Light.hard_shadow, sf.Light.uneven_floor])
def test_one_otsu_threshold_fails_where_shading_holds(light: sf.Light):
    """The conditions that made the shading step necessary: plain Otsu misses or moves the centre
    by more than 2 px on at least a third of the frames."""
    otsu = LinePipeline(LineParams(shading_radius_px=0))
    rng = np.random.default_rng(800 + list(sf.Light).index(light))
    frames = [
        sf.render(dataclasses.replace(sf.random_spec(rng, sf.FrameKind.straight), light=light))
        for _ in range(12)
    ]
    wrong = 0
    for frame in frames:
        obs = otsu.process(frame.image)
        wrong += not obs.path_found or abs(obs.centroid_x_px - frame.centre_x_px) > 2.0
    assert wrong >= 4


def test_harsh_light_frames_are_seeded_and_differ_from_nominal():
    spec = sf.FrameSpec(offset_px=10.0, seed=3)
    for light in HARSH:
        a = sf.render(dataclasses.replace(spec, light=light)).image
        b = sf.render(dataclasses.replace(spec, light=light)).image
        assert np.array_equal(a, b), light
        assert not np.array_equal(a, sf.render(spec).image), light


def test_grey_frames_give_the_same_observation(pipeline: LinePipeline):
    import cv2

    frame = sf.render(sf.FrameSpec(kind=sf.FrameKind.cross, offset_px=-15.0, seed=4))
    grey = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
    a, b = pipeline.process(frame.image), pipeline.process(grey)
    assert (a.centroid_x_px, a.junction, a.otsu_threshold) == (
        b.centroid_x_px,
        b.junction,
        b.otsu_threshold,
    )


def test_process_is_deterministic_and_leaves_the_frame_alone(pipeline: LinePipeline):
    frame = sf.render(sf.FrameSpec(kind=sf.FrameKind.corner_right, seed=8)).image
    before = frame.copy()
    a, b = pipeline.process(frame), pipeline.process(frame)
    assert repr(a) == repr(b)
    assert np.array_equal(frame, before)


def test_binary_roi_is_the_thresholded_roi(pipeline: LinePipeline):
    obs = pipeline.process(sf.render(sf.FrameSpec(seed=2)).image)
    binary = pipeline.binary_roi()
    assert binary.shape == (90, 220)
    assert set(np.unique(binary)) <= {0, 255}
    assert int(np.count_nonzero(binary)) == obs.dark_px


def test_binary_roi_is_all_light_before_the_first_frame():
    binary = LinePipeline(LineParams(roi_width_px=64, roi_height_px=32)).binary_roi()
    assert binary.shape == (32, 64) and not binary.any()


def test_overlay_is_a_drawn_copy(pipeline: LinePipeline):
    frame = sf.render(sf.FrameSpec(kind=sf.FrameKind.t_junction, seed=6)).image
    obs = pipeline.process(frame)
    overlay = pipeline.draw_overlay(frame, obs)
    assert overlay.shape == frame.shape and overlay.dtype == np.uint8
    assert np.count_nonzero(np.any(overlay != frame, axis=2)) > 2000


def test_params_validation_names_the_bad_value():
    with pytest.raises(ValueError, match=r"dilate_iterations = -1"):
        LinePipeline(LineParams(dilate_iterations=-1))
    with pytest.raises(ValueError, match=r"roi_y_px = 250"):
        LineParams(roi_y_px=250).validate()
    with pytest.raises(ValueError, match=r"max_dark_fraction = 0 is invalid"):
        process_reference(np.zeros((300, 300), np.uint8), LineParams(max_dark_fraction=0.0))
    with pytest.raises(TypeError, match=r"roi_depth_px=3"):
        LineParams(roi_depth_px=3)  # type: ignore[call-arg]
    with pytest.raises(TypeError, match=r"roi_x_px=1.5"):
        LineParams(roi_x_px=1.5)  # type: ignore[arg-type]
    pipeline = LinePipeline()
    with pytest.raises(ValueError, match="min_coverage"):
        pipeline.params = LineParams(min_coverage=1.5)
    assert pipeline.params.min_coverage == LineParams().min_coverage


def test_synthetic_truth_uses_the_pipelines_default_roi():
    params = LineParams()
    assert (params.roi_y_px, params.roi_height_px) == (sf.ROI_Y_PX, sf.ROI_HEIGHT_PX)
    size = sf.FRAME_SIZE_PX
    assert (params.image_width_px, params.image_height_px) == (size, size)


def test_synthetic_frames_are_seeded():
    a, b = sf.frame_set(3, seed=5), sf.frame_set(3, seed=5)
    assert all(np.array_equal(x.image, y.image) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0].image, sf.frame_set(1, seed=6)[0].image)


def test_single_threaded_mode_changes_nothing():
    frame = sf.render(sf.FrameSpec(kind=sf.FrameKind.cross, seed=1)).image
    pipeline = LinePipeline()
    before = repr(pipeline.process(frame))
    _core.set_num_threads(1)
    assert repr(pipeline.process(frame)) == before


def _fields(obs: object) -> tuple[object, ...]:
    """Every field of an observation, NaN (no path) as None so that equal means identical."""
    names = [n for n in dir(obs) if not n.startswith("_")]
    values = (getattr(obs, n) for n in names)
    return tuple(None if isinstance(v, float) and math.isnan(v) else v for v in values)


def test_portable_code_path_gives_identical_results():
    """The non-AVX2 code (what a CPU without AVX2 runs) equals the best path, bit for bit."""
    variants = [LineParams(), LineParams(roi_x_px=263, roi_width_px=37, roi_y_px=0)]
    found = 0
    for params in variants:
        best, portable = LinePipeline(params), LinePipeline(params)
        portable.code_path = CodePath.portable
        assert best.code_path == CodePath.best
        assert portable.code_path == CodePath.portable
        for frame in sf.frame_set(16, seed=33) + glare_frames(8, seed=34):
            a, b = best.process(frame.image), portable.process(frame.image)
            assert _fields(a) == _fields(b)
            assert np.array_equal(best.binary_roi(), portable.binary_roi())
            found += a.path_found
    assert found > 16


def test_an_roi_offset_near_int_max_is_refused_with_every_digit():
    with pytest.raises(ValueError, match=r"roi_x_px = 2147483547 is invalid"):
        LineParams(roi_x_px=2**31 - 101).validate()
