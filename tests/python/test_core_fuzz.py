"""Hostile input against every function of agv._core and the arm kinematics front (hypothesis).

Every dtype, ndim 0..5, odd layouts and fake huge arrays for the frame functions; NaN, infinities,
huge and negative values and wrong types for every parameter and target. Each call must give a
valid result or a TypeError / ValueError naming the bad value (out-of-range ints: pybind11's
TypeError, which shows it): never a crash, a hang, or a silently wrong number. Valid results
are checked too (finite observation fields, a known junction class, FK(IK(p)) within 0.1 mm).
Seeded (derandomized) throughout.
"""

from __future__ import annotations

import math
import pickle
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from agv import _core
from agv.vision import synthetic_frames as sf
from arm.geometry import ArmGeometry, JointLimits
from arm.kinematics import ArmKinematics, JointAngles, UnreachableError

FUZZ = settings(derandomize=True, max_examples=150, deadline=None)
FEW = settings(derandomize=True, max_examples=40, deadline=None)
SIZE_PX = 300  # the default LineParams image size
INT_MIN, INT_MAX = -(2**31), 2**31 - 1

# Every public name of agv._core and what of it the tests below call (kept in step by
# test_every_core_name_is_fuzzed: a new binding without a fuzz test fails it).
COVERED: dict[str, set[str]] = {
    "frame_data_address": set(),
    "process_reference": set(),
    "set_num_threads": set(),
    "mix_wheels": set(),
    "LinePipeline": {"process", "draw_overlay", "binary_roi", "set_params", "params", "code_path"},
    "LineParams": {"validate", "filter_margin_px"},
    "LineObservation": set(),
    "JunctionType": set(),
    "CodePath": set(),
    "Pid": {"update", "update_measured", "reset", "parameters", "integral"},
    "PidParameters": {"validate"},
    "PidOutput": set(),
    "PidStatus": set(),
    "ArmKinematics": {
        "forward",
        "inverse",
        "reachable",
        "distance_to_workspace_mm",
        "within_limits",
        "reach_intervals_x",
        "geometry",
    },
    "ArmGeometry": {"validate"},
    "JointLimits": set(),
    "JointAngles": set(),
    "IkResult": set(),
    "IkStatus": set(),
    "ElbowMode": set(),
}
_FIELD_LIKE = {"name", "value", "values"}  # enum members' attributes, not methods


def test_every_core_name_is_fuzzed() -> None:
    public = {n for n in dir(_core) if not n.startswith("_")}
    assert public == set(COVERED)
    for name, methods in COVERED.items():
        obj = getattr(_core, name)
        if not isinstance(obj, type) or issubclass(obj, int) or hasattr(obj, "__members__"):
            continue
        callables = {
            n
            for n in dir(obj)
            if not n.startswith("_") and callable(getattr(obj, n)) and n not in _FIELD_LIKE
        }
        assert callables <= methods, name


# ---------------------------------------------------------------- hostile values


HOSTILE_FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 0.0, 1e308, -1e308, 5e-324, -1.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
)
HOSTILE_INTS = st.one_of(
    st.sampled_from([INT_MIN, INT_MAX, -1, 0, 1, 2**31, -(2**31) - 1, 2**63, 10**30]),
    st.integers(-(2**40), 2**40),
    st.integers(-10, 500),
)
WRONG_TYPES = st.sampled_from(
    [None, "frame", b"bytes", [], [[0, 1], [2, 3]], {"a": 1}, 3, 2.5, object(), 1j]
)


@contextmanager
def refused(*types: type[BaseException], naming: str | None = None) -> Iterator[None]:
    """The block raises one of types; its message names `naming` (a regular expression)."""
    with pytest.raises(types) as info:
        yield
    if naming is not None:
        assert re.search(naming, str(info.value)), (naming, str(info.value))


def shown(value: float) -> str:
    """A pattern for value as C++ streams it (6 significant digits; NaN may print as -nan)."""
    return "-?nan" if math.isnan(value) else re.escape(f"{value:g}")


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


# ---------------------------------------------------------------- numpy frames

DTYPES = [
    np.dtype(t)
    for t in (
        np.bool_,
        np.int8,
        np.uint8,
        np.int16,
        np.uint16,
        np.int32,
        np.uint32,
        np.int64,
        np.uint64,
        np.float16,
        np.float32,
        np.float64,
        np.complex64,
        np.complex128,
        "U3",
        "S3",
        object,
        "V3",
        [("b", "u1"), ("g", "u1"), ("r", "u1")],
    )
] + [np.dtype("u1", metadata={"unit": "grey"})]
SHAPES = st.one_of(
    hnp.array_shapes(min_dims=0, max_dims=5, min_side=0, max_side=4),
    st.sampled_from(
        [
            (SIZE_PX, SIZE_PX, 3),
            (SIZE_PX, SIZE_PX),
            (SIZE_PX, SIZE_PX, 1),
            (SIZE_PX, SIZE_PX, 4),
            (3, SIZE_PX, SIZE_PX),
            (1, SIZE_PX, SIZE_PX, 3),
            (SIZE_PX - 1, SIZE_PX, 3),
            (SIZE_PX, SIZE_PX + 1),
            (0, SIZE_PX, 3),
            (SIZE_PX, 0),
            (1, 100000, 3),
            (100000, 1),
            (1, 1),
            (1, 1, 3),
        ]
    ),
)
LAYOUTS = ["c", "fortran", "reversed", "every_other", "read_only", "column_slice", "pickled"]


def _layout(a: np.ndarray, layout: str) -> np.ndarray:
    if layout == "fortran":
        return np.asfortranarray(a)
    if layout == "reversed" and a.ndim >= 1:
        return a[::-1]
    if layout == "every_other" and a.ndim >= 1:
        return np.repeat(a, 2, axis=0)[::2]
    if layout == "read_only":
        a = a.copy()
        a.flags.writeable = False
        return a
    if layout == "column_slice" and a.ndim >= 2:
        return np.concatenate([a, a], axis=1)[:, : a.shape[1]]
    if layout == "pickled":
        return pickle.loads(pickle.dumps(a))  # a fresh, equal dtype object
    return a


@st.composite
def hostile_arrays(draw: st.DrawFn) -> np.ndarray:
    dtype = draw(st.sampled_from(DTYPES))
    shape = draw(SHAPES)
    a = np.zeros(shape, dtype=dtype)
    if dtype == np.uint8 and a.size:
        a[...] = draw(st.integers(0, 255))
    return _layout(a, draw(st.sampled_from(LAYOUTS)))


def fake_huge_arrays() -> st.SearchStrategy[np.ndarray]:
    """Huge arrays without the memory: broadcast (zero strides) or C-strided over one byte.

    The C-strided ones have sizes the frame check refuses before reading a pixel.
    """
    broadcast = st.sampled_from(
        [(1, 100000, 3), (100000, 100000, 3), (2**31, SIZE_PX, 3), (SIZE_PX, 2**31, 3)]
        + [(2**20, 2**20, 3), (2**40, 2**20), (SIZE_PX, SIZE_PX, 3), (SIZE_PX, SIZE_PX)]
    ).map(lambda s: np.broadcast_to(np.zeros(1, np.uint8), s))
    strided = st.sampled_from(
        [(2**31, 1, 3), (1, 2**31, 3), (2**31 + 5, 1), (1, 2**32), (2**30, SIZE_PX, 3)]
        + [(SIZE_PX, 2**30, 3), (2**40, 1)]
    ).map(_c_strided_over_one_byte)
    return st.one_of(broadcast, strided)


def _c_strided_over_one_byte(shape: tuple[int, ...]) -> np.ndarray:
    strides: list[int] = []
    step = 1
    for side in reversed(shape):
        strides.insert(0, step)
        step *= side
    base = np.zeros(1, np.uint8)
    a = np.lib.stride_tricks.as_strided(base, shape=shape, strides=strides, writeable=False)
    assert a.flags.c_contiguous
    return a


def frame_problem(
    a: np.ndarray, width_px: int = SIZE_PX, height_px: int = SIZE_PX
) -> tuple[type[Exception], str] | None:
    """(exception type, message pattern) the frame functions must raise for a, or None."""
    shape = re.escape(str(tuple(a.shape)))
    if a.dtype.kind != "u" or a.dtype.itemsize != 1:
        return TypeError, rf"dtype uint8, got dtype {re.escape(str(a.dtype))} with shape {shape}"
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3):
        return ValueError, rf"got shape {shape}"
    if not a.flags.c_contiguous:
        return ValueError, rf"C-contiguous.*{shape}"
    if max(a.shape[:2]) > INT_MAX:
        return ValueError, rf"{shape} is too large"
    if a.shape[:2] != (height_px, width_px):
        return ValueError, rf"{a.shape[1]}x{a.shape[0]} px refused \(bad_size\)"
    return None


PIPELINE = _core.LinePipeline()
PORTABLE = _core.LinePipeline()
PORTABLE.code_path = _core.CodePath.portable
ANY_FRAME = st.one_of(hostile_arrays(), fake_huge_arrays())


def check_observation(obs: Any, params: Any = None) -> None:
    """Every field of a valid observation is finite, in range and consistent."""
    p = params or _core.LineParams()
    area = p.roi_width_px * p.roi_height_px
    assert 0.0 <= obs.coverage <= 1.0
    assert obs.dark_px == round(obs.coverage * area)
    assert 0 <= obs.otsu_threshold <= 255
    assert math.isfinite(obs.contrast) and obs.contrast >= 0.0
    assert obs.junction in _core.JunctionType.__members__.values()
    if not obs.path_found:
        assert math.isnan(obs.centroid_x_px) and math.isnan(obs.centroid_y_px)
        assert obs.error == 0.0 and obs.junction == _core.JunctionType.none
        assert not (obs.left_exit or obs.right_exit or obs.far_exit or obs.end_ahead)
        return
    assert not obs.terminal
    assert p.roi_x_px <= obs.centroid_x_px <= p.roi_x_px + p.roi_width_px - 1
    assert p.roi_y_px <= obs.centroid_y_px <= p.roi_y_px + p.roi_height_px - 1
    assert -1.0 <= obs.error <= 1.0
    assert obs.end_ahead == (not (obs.left_exit or obs.right_exit or obs.far_exit))
    expected = _junction_of(obs.left_exit, obs.right_exit, obs.far_exit)
    assert obs.junction == expected


def _junction_of(left: bool, right: bool, far: bool) -> Any:
    j = _core.JunctionType
    if left and right:
        return j.cross if far else j.t_junction
    if left:
        return j.left_branch if far else j.corner_left
    if right:
        return j.right_branch if far else j.corner_right
    return j.none


FRAME_FUNCTIONS: dict[str, Callable[[Any], Any]] = {
    "process": PIPELINE.process,
    "process_reference": _core.process_reference,
    "draw_overlay": lambda f: PIPELINE.draw_overlay(f, _core.LineObservation()),
    "frame_data_address": _core.frame_data_address,
}


@FUZZ
@given(ANY_FRAME, st.sampled_from(sorted(FRAME_FUNCTIONS)))
@example(pickle.loads(pickle.dumps(np.zeros((SIZE_PX, SIZE_PX, 3), np.uint8))), "process")
def test_frame_functions_refuse_every_bad_array_by_name(frame: np.ndarray, function: str) -> None:
    problem = frame_problem(frame)
    call = FRAME_FUNCTIONS[function]
    if function == "frame_data_address" and (problem is None or "bad_size" in problem[1]):
        assert call(frame) == frame.__array_interface__["data"][0]
        return
    if problem is not None:
        with refused(problem[0], naming=problem[1]):
            call(frame)
        return
    result = call(frame)
    if function == "draw_overlay":
        assert result.shape == (SIZE_PX, SIZE_PX, 3) and result.dtype == np.uint8
    else:
        check_observation(result)


@FUZZ
@given(WRONG_TYPES, st.sampled_from(sorted(FRAME_FUNCTIONS)))
def test_frame_functions_refuse_non_arrays(value: object, function: str) -> None:
    with refused(TypeError, naming=re.escape(repr(value))):
        FRAME_FUNCTIONS[function](value)


@st.composite
def valid_frames(draw: st.DrawFn) -> np.ndarray:
    """Valid 300x300 frames: synthetic scenes, random blocks with noise, grey or BGR."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        image = sf.render(sf.random_spec(rng, draw(st.sampled_from(list(sf.FrameKind))))).image
    else:
        grey = np.full((SIZE_PX, SIZE_PX), draw(st.integers(0, 255)), np.int16)
        for _ in range(draw(st.integers(0, 4))):
            y0, y1 = sorted(rng.integers(0, SIZE_PX + 1, 2))
            x0, x1 = sorted(rng.integers(0, SIZE_PX + 1, 2))
            grey[y0:y1, x0:x1] = rng.integers(0, 256)
        noise = draw(st.integers(0, 80))
        grey += rng.integers(-noise, noise + 1, grey.shape, dtype=np.int16)
        image = np.dstack([grey, grey + 7, grey - 7]).clip(0, 255).astype(np.uint8)
    return image if draw(st.booleans()) else np.ascontiguousarray(image[:, :, 1])


@FUZZ
@given(valid_frames())
def test_valid_frames_give_valid_observations_equal_to_the_reference(frame: np.ndarray) -> None:
    obs = PIPELINE.process(frame)
    check_observation(obs)
    ref = _core.process_reference(frame)
    assert repr(obs) == repr(ref) == repr(PORTABLE.process(frame))
    assert np.array_equal(PIPELINE.binary_roi(), PORTABLE.binary_roi())
    assert (obs.dark_px, obs.junction, obs.end_ahead) == (ref.dark_px, ref.junction, ref.end_ahead)
    binary = PIPELINE.binary_roi()
    assert binary.shape == (90, 220) and set(np.unique(binary)) <= {0, 255}
    assert int(np.count_nonzero(binary)) == obs.dark_px


# ---------------------------------------------------------------- line parameters

INT_FIELDS = [
    "image_width_px",
    "image_height_px",
    "roi_x_px",
    "roi_y_px",
    "roi_width_px",
    "roi_height_px",
    "erode_iterations",
    "dilate_iterations",
    "exit_min_run_px",
    "max_path_width_px",
]
FLOAT_FIELDS = ["min_coverage", "max_dark_fraction", "min_contrast"]


@st.composite
def hostile_line_params(draw: st.DrawFn) -> tuple[Any, list[str]]:
    """LineParams with some fields set to hostile values, and the names of those fields."""
    params = _core.LineParams()
    changed = draw(st.lists(st.sampled_from(INT_FIELDS + FLOAT_FIELDS), max_size=3, unique=True))
    for name in changed:
        value: float
        if name in INT_FIELDS:
            value = draw(HOSTILE_INTS)
            if not INT_MIN <= value <= INT_MAX:
                with refused(TypeError):
                    setattr(params, name, value)
                continue
        else:
            value = draw(st.one_of(HOSTILE_FLOATS, st.floats(-0.5, 1.5), st.floats(0, 300)))
        setattr(params, name, value)
    return params, changed


def _frame_for(params: Any) -> np.ndarray | None:
    w, h = params.image_width_px, params.image_height_px
    if w * h > 2_000_000:
        return None
    rng = np.random.default_rng(w * 7919 + h)
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


@FUZZ
@given(hostile_line_params())
@example((_core.LineParams(), []))
def test_line_params_are_validated_by_name_everywhere(case: tuple[Any, list[str]]) -> None:
    params, changed = case
    try:
        params.validate()
    except ValueError as err:
        message = str(err)
        assert re.match(r"LineParams\.(\w+) = \S+ is invalid: ", message), message
        field = message.split(".")[1].split(" ")[0]
        assert field in changed or field.startswith("roi_"), (field, changed)
        value = getattr(params, field)
        printed = message.split(" = ")[1].split(" is invalid")[0]
        if isinstance(value, int):
            assert printed == str(value)  # every digit of an int field
        with refused(ValueError, naming=re.escape(message)):
            _core.LinePipeline(params)
        with refused(ValueError, naming=re.escape(message)):
            PIPELINE.params = params
        with refused(ValueError, naming=re.escape(message)):
            params.filter_margin_px()
        with refused(ValueError, naming=re.escape(message)):
            _core.process_reference(np.zeros((SIZE_PX, SIZE_PX), np.uint8), params)
        assert repr(PIPELINE.params.roi_x_px) == "40"  # a refused set_params keeps the old ones
        return
    pipeline = _core.LinePipeline(params)
    margin = params.filter_margin_px()
    assert margin == 1 + params.erode_iterations + params.dilate_iterations
    frame = _frame_for(params)
    if frame is None:
        with refused(ValueError, naming=r"bad_size"):
            pipeline.process(np.zeros((SIZE_PX, SIZE_PX, 3), np.uint8))
        return
    obs = pipeline.process(frame)
    check_observation(obs, params)
    ref = _core.process_reference(frame, params)
    assert repr(obs) == repr(ref)
    assert pipeline.binary_roi().shape == (params.roi_height_px, params.roi_width_px)
    assert pipeline.draw_overlay(frame, obs).shape == frame.shape


def test_the_params_property_is_a_copy_not_a_back_door_past_validation() -> None:
    """Regression: pipeline.params returned a reference, so pipeline.params.roi_x_px = -100000
    (and erosions beyond the scratch buffers) reached process() unchecked: heap corruption."""
    pipeline = _core.LinePipeline()
    pipeline.params.erode_iterations = 50
    pipeline.params.roi_x_px = -100000
    assert (pipeline.params.erode_iterations, pipeline.params.roi_x_px) == (8, 40)
    check_observation(pipeline.process(np.full((SIZE_PX, SIZE_PX, 3), 200, np.uint8)))
    with refused(ValueError, naming=r"roi_x_px = -100000"):
        pipeline.params = _with(_core.LineParams(), roi_x_px=-100000)


def test_image_sides_near_int_max_are_refused_before_overflowing_the_crop() -> None:
    """Regression: image_width_px = INT_MAX with the ROI at its right edge was accepted and the
    crop rectangle (ROI + filter margin) overflowed int."""
    params = _with(_core.LineParams(), image_width_px=INT_MAX, roi_x_px=INT_MAX - 220)
    with refused(ValueError, naming=r"LineParams\.image_width_px = 2147483647 is invalid"):
        _core.LinePipeline(params)
    params = _with(_core.LineParams(), image_height_px=2**20)
    with refused(ValueError, naming=r"image_height_px = 1048576"):
        params.validate()


def _with(params: Any, **fields: object) -> Any:
    for name, value in fields.items():
        setattr(params, name, value)
    return params


@FUZZ
@given(
    st.booleans(),
    HOSTILE_FLOATS,
    HOSTILE_FLOATS,
    HOSTILE_FLOATS,
    st.integers(INT_MIN, INT_MAX),
    HOSTILE_FLOATS,
    st.booleans(),
)
def test_draw_overlay_survives_any_observation(
    found: bool, x: float, y: float, error: float, otsu: int, coverage: float, grey: bool
) -> None:
    obs = _core.LineObservation()
    obs.path_found, obs.centroid_x_px, obs.centroid_y_px = found, x, y
    obs.error, obs.otsu_threshold, obs.coverage = error, otsu, coverage
    obs.left_exit = obs.far_exit = True
    frame = np.full((SIZE_PX, SIZE_PX) if grey else (SIZE_PX, SIZE_PX, 3), 90, np.uint8)
    out = PIPELINE.draw_overlay(frame, obs)
    assert out.shape == (SIZE_PX, SIZE_PX, 3) and out.dtype == np.uint8
    assert repr(obs).startswith("LineObservation(path_found=")


@FUZZ
@given(st.sampled_from(list(_core.CodePath.__members__.values())), st.integers(-5, 5))
def test_code_path_takes_only_its_enum(path: Any, number: int) -> None:
    pipeline = _core.LinePipeline()
    pipeline.code_path = path
    assert pipeline.code_path == path
    with refused(TypeError, naming=str(number)):
        pipeline.code_path = number


@FEW
@given(st.one_of(HOSTILE_INTS, WRONG_TYPES))
@example(INT_MAX)
def test_set_num_threads_refuses_absurd_counts(threads: object) -> None:
    """Regression: set_num_threads(2**31 - 1) made the next OpenCV call segfault."""
    try:
        if not isinstance(threads, int) or not INT_MIN <= threads <= INT_MAX:
            with refused(TypeError, naming=re.escape(repr(threads))):
                _core.set_num_threads(threads)
            return
        if not -1 <= threads <= 256:
            with refused(ValueError, naming=rf"threads = {threads} must be in \[-1, 256\]"):
                _core.set_num_threads(threads)
            return
        _core.set_num_threads(threads)
        check_observation(_core.process_reference(np.zeros((SIZE_PX, SIZE_PX), np.uint8)))
    finally:
        _core.set_num_threads(-1)  # OpenCV's default again


# ---------------------------------------------------------------- PID and wheel mixer

PID_FIELDS = ["kp", "ki", "kd", "nominal_dt_s", "output_min", "output_max", "integral_limit"]
GAIN = st.one_of(HOSTILE_FLOATS, st.floats(0.0, 10.0))


@st.composite
def pid_parameters(draw: st.DrawFn) -> Any:
    values = {name: draw(GAIN) for name in draw(st.lists(st.sampled_from(PID_FIELDS), max_size=4))}
    return _core.PidParameters(**values, derivative_on_measurement=draw(st.booleans()))


def _pid_problem(p: Any) -> str | None:
    for name in ("kp", "ki", "kd"):
        if not math.isfinite(getattr(p, name)) or getattr(p, name) < 0.0:
            return name
    if not math.isfinite(p.nominal_dt_s) or p.nominal_dt_s <= 0.0:
        return "nominal_dt_s"
    if not finite(p.output_min, p.output_max) or p.output_min >= p.output_max:
        return "output_min"
    if not math.isfinite(p.integral_limit) or p.integral_limit < 0.0:
        return "integral_limit"
    return None


STEP = st.tuples(HOSTILE_FLOATS, HOSTILE_FLOATS, st.one_of(HOSTILE_FLOATS, st.just(1 / 30)))


@FUZZ
@given(pid_parameters(), st.lists(STEP, min_size=1, max_size=8), st.booleans())
@example(
    _core.PidParameters(kp=1e308, kd=1e308),  # +inf P and -inf D summed to NaN
    [(1e308, 0.0, 1 / 30), (1e300, 0.0, 1 / 30)],
    True,
)
@example(
    _core.PidParameters(kp=0.0, kd=0.0, ki=5e-324, nominal_dt_s=1e-300),  # integral went NaN
    [(1e308, 0.0, 1e300), (-1e308, 0.0, 1e300), (1.0, 0.0, 1 / 30)],
    True,
)
def test_pid_output_is_finite_and_clamped_or_the_input_refused(
    params: Any, steps: list[tuple[float, float, float]], measured: bool
) -> None:
    bad = _pid_problem(params)
    if bad is not None:
        with refused(ValueError, naming=rf"PidParameters\.{bad} = "):
            _core.Pid(params)
        return
    pid = _core.Pid(params)
    lo, hi = params.output_min, params.output_max
    for a, b, dt in steps:
        if measured:
            out, status = pid.update_measured(a, b, dt)
            if not finite(a, b):
                assert status == _core.PidStatus.invalid_input
            elif math.isfinite(dt) and dt > 0.0:
                assert status == _core.PidStatus.ok
            else:
                assert status == _core.PidStatus.invalid_time_step
            assert finite(out.output, out.p_term, out.i_term, out.d_term)
            assert lo <= out.output <= hi
        elif not math.isfinite(a):
            with refused(ValueError, naming=rf"error = {shown(a)} must be finite"):
                pid.update(a, dt)
        else:
            assert lo <= pid.update(a, dt) <= hi
        assert math.isfinite(pid.integral)
    pid.reset()
    assert pid.integral == 0.0


def test_pid_parameters_property_is_a_copy() -> None:
    """Regression: pid.parameters.kp = nan reached the controller unvalidated (NaN output)."""
    pid = _core.Pid()
    pid.parameters.kp = math.nan
    assert pid.parameters.kp == 1.0
    assert pid.update(0.5, 1 / 30) == 0.5


@FUZZ
@given(
    st.one_of(HOSTILE_FLOATS, WRONG_TYPES), st.one_of(HOSTILE_FLOATS, WRONG_TYPES), HOSTILE_FLOATS
)
def test_pid_parameters_refuse_a_wrong_type_and_pid_a_bad_value_by_name(
    kp: object, limit: object, dt: float
) -> None:
    def make() -> Any:
        return _core.PidParameters(kp=kp, nominal_dt_s=dt, output_max=limit)

    for value in (kp, limit):
        if not isinstance(value, float | int):
            with refused(TypeError, naming=re.escape(repr(value))):
                make()
            return
    params = make()
    bad = _pid_problem(params)
    if bad is not None:
        with refused(ValueError, naming=rf"PidParameters\.{bad} = "):
            params.validate()
        with refused(ValueError, naming=rf"PidParameters\.{bad} = "):
            _core.Pid(params)
        return
    params.validate()
    assert params.output_min <= _core.Pid(params).update(1.0, dt) <= params.output_max


@FUZZ
@given(HOSTILE_FLOATS, HOSTILE_FLOATS, HOSTILE_FLOATS)
@example(math.nan, 0.2, 1.0)  # was (0.0, 0.0): a NaN speed silently became a stop
def test_mix_wheels_is_exact_or_refuses_by_name(base: float, u: float, limit: float) -> None:
    if not math.isfinite(limit) or limit <= 0.0:
        with refused(ValueError, naming=rf"limit = {shown(limit)} must be finite"):
            _core.mix_wheels(base, u, limit)
        return
    for name, value in (("base", base), ("u", u)):
        if not math.isfinite(value):
            with refused(ValueError, naming=rf"{name} = {shown(value)} must be finite"):
                _core.mix_wheels(base, u, limit)
            return
    left, right = _core.mix_wheels(base, u, limit)
    assert (left, right) == (
        min(max(base + u, -limit), limit),
        min(max(base - u, -limit), limit),
    )


@FUZZ
@given(WRONG_TYPES, st.sampled_from(["mix_wheels", "update", "update_measured", "pid"]))
def test_control_functions_refuse_wrong_types(value: object, function: str) -> None:
    if isinstance(value, int | float):  # numbers are fine here: fuzzed above
        return
    calls: dict[str, Callable[[], Any]] = {
        "mix_wheels": lambda: _core.mix_wheels(value, 0.0),
        "update": lambda: _core.Pid().update(value, 0.03),
        "update_measured": lambda: _core.Pid().update_measured(0.0, value, 0.03),
        "pid": lambda: _core.Pid(value),
    }
    with refused(TypeError, naming=re.escape(repr(value))):
        calls[function]()


# ---------------------------------------------------------------- arm kinematics (C++)

KIN = _core.ArmKinematics()
GEOMETRY = _core.ArmGeometry()
LENGTH_FIELDS = [
    "upper_arm_mm",
    "forearm_mm",
    "gripper_offset_mm",
    "gripper_normal_mm",
    "base_x_mm",
    "base_y_mm",
    "shoulder_height_mm",
    "shoulder_offset_mm",
]
JOINT_FIELDS = ["yaw", "shoulder", "elbow"]
COORD = st.one_of(HOSTILE_FLOATS, st.floats(-400.0, 400.0))
TARGET = st.tuples(COORD, COORD, COORD)
ELBOW = st.sampled_from(list(_core.ElbowMode.__members__.values()))
BAD_TARGETS = st.sampled_from(
    [None, "abc", [1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [[1.0, 2.0, 3.0]] * 3, {"x": 1.0}]
    + [np.array([1 + 1j, 0, 0]), np.array(["1", "2", "3"]), np.zeros((3, 3)), np.zeros(0)]
    + [np.array([True, False, True]), object()]
)


def _mid(limits: Any) -> float:
    return 0.5 * (limits.min_rad + limits.max_rad)


def _reach_mm(g: Any) -> float:
    return (
        g.upper_arm_mm
        + math.hypot(g.forearm_mm + g.gripper_offset_mm, g.gripper_normal_mm)
        + abs(g.shoulder_offset_mm)
    )


def check_ik(kin: Any, target: tuple[float, float, float], elbow: Any) -> None:
    """inverse() refuses non-finite targets, solves within limits to 0.1 mm or gives the miss."""
    g = kin.geometry
    result = kin.inverse(target, elbow)
    if not finite(*target):
        assert result.status == _core.IkStatus.invalid_input
        assert not kin.reachable(target, elbow)
        with refused(ValueError, naming=r"target_mm = .* must be finite"):
            kin.distance_to_workspace_mm(target)
        return
    if result.status == _core.IkStatus.ok:
        q = result.joints
        assert finite(q.yaw_rad, q.shoulder_rad, q.elbow_rad)
        assert kin.within_limits(q)
        assert math.dist(kin.forward(q), target) < 0.1
        assert kin.reachable(target, elbow)
        return
    assert result.status in (_core.IkStatus.out_of_reach, _core.IkStatus.joint_limit)
    miss = result.miss_mm
    home = kin.forward(_core.JointAngles(_mid(g.yaw), _mid(g.shoulder), _mid(g.elbow)))
    # inf only where the distance itself is about to overflow (within 10x of the largest double)
    assert miss >= 0.0 and (math.isfinite(miss) or math.dist(target, home) > 1e307)
    shoulder = (g.base_x_mm, g.base_y_mm, g.shoulder_height_mm)
    scale = 1e-9 * max(1.0, *(abs(v) for v in target))
    assert miss <= math.dist(target, home) * (1 + 1e-9) + scale
    assert miss >= math.dist(target, shoulder) - _reach_mm(g) - abs(g.shoulder_offset_mm) - scale


@FUZZ
@given(TARGET, ELBOW)
@example((1e308, 1e308, 0.0), _core.ElbowMode.any)  # the miss was inf (overflow), not ~1.4e308
@example((1e200, 0.0, 0.0), _core.ElbowMode.up)
@example((KIN.forward(_core.JointAngles(0.3, 1.0, -1.0)).tolist()), _core.ElbowMode.any)
def test_core_ik_solves_or_reports_a_finite_miss(target: Any, elbow: Any) -> None:
    check_ik(KIN, tuple(target), elbow)


@FUZZ
@given(BAD_TARGETS, st.sampled_from(["inverse", "reachable", "distance_to_workspace_mm"]))
@example(np.array([1 + 1j, 0, 0]), "reachable")  # the imaginary part was dropped with a warning
def test_core_targets_of_the_wrong_kind_are_refused(target: object, function: str) -> None:
    with refused(TypeError, ValueError, naming=r"target_mm|incompatible"):
        getattr(KIN, function)(target)


@FUZZ
@given(COORD, COORD, COORD)
@example(math.nan, 0.0, 0.0)  # FK of a NaN angle was a NaN point
@example(0.0, 1e308, 1e308)  # finite angles whose sum overflowed: a NaN point too
def test_forward_is_finite_or_refuses_the_angle_by_name(yaw: float, sh: float, el: float) -> None:
    q = _core.JointAngles(yaw, sh, el)
    for name, value in (("yaw_rad", yaw), ("shoulder_rad", sh), ("elbow_rad", el)):
        if not math.isfinite(value):
            with refused(ValueError, naming=rf"{name} = {shown(value)} must be finite"):
                KIN.forward(q)
            assert not KIN.within_limits(q)  # a NaN angle is never inside its limits
            return
    p = KIN.forward(q)
    shoulder = (GEOMETRY.base_x_mm, 0.0, GEOMETRY.shoulder_height_mm)
    assert finite(*p) and math.dist(p, shoulder) <= _reach_mm(GEOMETRY) + 1e-9
    inside = all(
        lim.min_rad - 1e-9 <= v <= lim.max_rad + 1e-9
        for v, lim in ((yaw, GEOMETRY.yaw), (sh, GEOMETRY.shoulder), (el, GEOMETRY.elbow))
    )
    assert KIN.within_limits(q) == inside


@FUZZ
@given(COORD, COORD, ELBOW)
@example(math.nan, 0.0, _core.ElbowMode.any)  # was [] (nothing reachable) for a NaN height
def test_reach_intervals_are_reachable_or_the_input_refused(y: float, z: float, elbow: Any) -> None:
    if not finite(y, z):
        with refused(ValueError, naming=r"(y_mm|z_mm) = .* must be finite"):
            KIN.reach_intervals_x(y, z, elbow)
        return
    runs = KIN.reach_intervals_x(y, z, elbow)
    previous = -math.inf
    for lo, hi in runs:
        assert previous < lo <= hi
        previous = hi
        assert KIN.reachable((lo, y, z), elbow) and KIN.reachable((hi, y, z), elbow)


@st.composite
def hostile_geometries(draw: st.DrawFn) -> tuple[Any, list[str]]:
    g = _core.ArmGeometry()
    changed = draw(st.lists(st.sampled_from(LENGTH_FIELDS + JOINT_FIELDS), max_size=3))
    for name in changed:
        if name in JOINT_FIELDS:
            lo, hi = draw(COORD), draw(COORD)
            setattr(g, name, _core.JointLimits(lo, hi))
        else:
            setattr(g, name, draw(st.one_of(HOSTILE_FLOATS, st.floats(-300.0, 300.0))))
    return g, changed


@FEW
@given(hostile_geometries(), TARGET, ELBOW)
def test_arm_geometry_is_validated_by_name_and_valid_ones_solve(
    case: tuple[Any, list[str]], target: tuple[float, float, float], elbow: Any
) -> None:
    g, changed = case
    try:
        kin = _core.ArmKinematics(g)
    except ValueError as err:
        match = re.match(r"ArmGeometry\.(\w+) = ", str(err))
        assert match and match.group(1) in changed, (str(err), changed)
        with refused(ValueError, naming=re.escape(str(err))):
            g.validate()
        return
    g.validate()
    kin.geometry.upper_arm_mm = math.nan  # a copy: cannot bypass the validation
    assert math.isfinite(kin.geometry.upper_arm_mm)
    check_ik(kin, target, elbow)


# ---------------------------------------------------------------- arm kinematics (Python front)

FRONT = ArmKinematics(ArmGeometry())


@FUZZ
@given(st.one_of(TARGET, BAD_TARGETS), st.sampled_from(["up", "down", "any", "sideways", None]))
def test_python_ik_front_solves_or_raises_typed_errors(target: Any, elbow: Any) -> None:
    if elbow not in ("up", "down", "any"):
        with refused(ValueError, TypeError, naming="elbow|target_mm|len|float"):
            FRONT.inverse(target, elbow)
        return
    try:
        q = FRONT.inverse(target, elbow)
    except UnreachableError as err:
        assert err.miss_mm >= 0.0
        assert math.isfinite(err.miss_mm) or max(abs(float(v)) for v in target) > 1e307
        assert err.miss_mm == pytest.approx(FRONT.miss_mm(target), rel=1e-9, abs=1e-9)
        return
    except (TypeError, ValueError) as err:
        assert re.search(r"target_mm|len\(\)|float|convert", str(err)), str(err)
        return
    assert finite(*q.as_tuple()) and FRONT.within_limits(q)
    assert math.dist(FRONT.forward(q), tuple(float(v) for v in target)) < 0.1


@FUZZ
@given(TARGET, HOSTILE_FLOATS, st.one_of(st.none(), HOSTILE_FLOATS))
@example((400.0, 20.0, 20.0), math.nan, None)  # the creep was NaN
@example((400.0, 20.0, 20.0), 5.0, math.nan)  # a NaN keep-out was silently ignored
def test_creep_is_a_finite_distance_into_reach_or_refused(
    target: tuple[float, float, float], margin: float, keep_out: float | None
) -> None:
    bad_margin = not math.isfinite(margin) or margin < 0.0
    bad_keep_out = keep_out is not None and not math.isfinite(keep_out)
    if bad_margin or bad_keep_out or not finite(*target):
        with refused(ValueError, naming=r"margin_mm|keep_out_x_mm|target_mm"):
            FRONT.creep_to_reach_mm(target, margin_mm=margin, keep_out_x_mm=keep_out)
        return
    try:
        creep = FRONT.creep_to_reach_mm(target, margin_mm=margin, keep_out_x_mm=keep_out)
    except UnreachableError as err:
        assert "not reachable anywhere along" in str(err)
        return
    assert math.isfinite(creep)
    x, y, z = target
    moved = x - creep
    if abs(creep) < 1e6:  # beyond, x - creep loses the interval's precision (1e308 - ~1e308)
        assert FRONT.reachable((moved, y, z))
    runs = FRONT.reach_intervals_x(y, z)
    slack = 1e-9 * max(1.0, abs(x))
    assert any(lo + margin - slack <= moved <= hi - margin + slack for lo, hi in runs)
    if keep_out is not None:
        assert moved >= keep_out + margin - max(1e-6, slack)


@FUZZ
@given(st.sampled_from(LENGTH_FIELDS), st.one_of(WRONG_TYPES, HOSTILE_FLOATS))
def test_python_geometry_refuses_bad_fields_by_name(name: str, value: object) -> None:
    geometry = ArmGeometry(**{name: value})  # type: ignore[arg-type]
    if not isinstance(value, float | int):
        with refused(TypeError, naming=rf"ArmGeometry\.{name} = {re.escape(repr(value))} must"):
            ArmKinematics(geometry)
        return
    try:
        kin = ArmKinematics(geometry)
    except ValueError as err:
        assert str(err).startswith(f"ArmGeometry.{name} = "), str(err)
        return
    assert finite(*kin.forward(JointAngles(0.0, 1.0, -1.0)))


def test_python_front_joint_angles_are_checked() -> None:
    with refused(ValueError, naming=r"shoulder_rad = nan"):
        FRONT.forward(JointAngles(0.0, math.nan, 0.0))
    assert not FRONT.within_limits(JointAngles(math.nan, 1.0, -1.0))
    with refused(TypeError, naming=r"ArmGeometry\.yaw = "):
        ArmKinematics(ArmGeometry(yaw=(0.0, 1.0)))  # type: ignore[arg-type]
    assert JointLimits(0.0, 1.0).contains(math.nan) is False


# ---------------------------------------------------------------- wrong types everywhere else

LINE_FIELDS = INT_FIELDS + FLOAT_FIELDS


@FUZZ
@given(
    # no NUL: pybind11 builds its message as a C string, which ends there
    st.one_of(
        st.sampled_from(LINE_FIELDS),
        st.text(st.characters(blacklist_characters="\x00"), max_size=12),
    ),
    st.one_of(HOSTILE_INTS, HOSTILE_FLOATS, WRONG_TYPES),
)
@example("roi_x_px", 1.5)  # a float for an int field: a TypeError showing the keyword and value
def test_line_params_keywords_name_the_field_of_any_bad_value(name: str, value: object) -> None:
    if name not in LINE_FIELDS:
        with refused(TypeError, naming=re.escape(f"{name}=")):
            _core.LineParams(**{name: value})
        return
    if name in INT_FIELDS:
        fits = isinstance(value, int) and INT_MIN <= value <= INT_MAX
    else:
        fits = isinstance(value, float | int)
    if not fits:
        with refused(TypeError, naming=re.escape(f"{name}={value!r}")):
            _core.LineParams(**{name: value})
        return
    params = _core.LineParams(**{name: value})
    assert getattr(params, name) == value
    try:
        params.validate()
    except ValueError as err:
        assert str(err).startswith(f"LineParams.{name} = ") or "roi_" in str(err), str(err)
        return
    frame = _frame_for(params)
    if frame is not None:
        check_observation(_core.LinePipeline(params).process(frame), params)


def test_line_params_keyword_defaults_are_the_core_defaults() -> None:
    """The keyword constructor's defaults are read from the C++ struct: one place."""
    default, plain = _core.LineParams(), _core.LineParams(roi_x_px=41)
    fields = [n for n in LINE_FIELDS if n != "roi_x_px"]
    assert [getattr(plain, n) for n in fields] == [getattr(default, n) for n in fields]
    assert (default.roi_x_px, plain.roi_x_px) == (40, 41)


WRONG_ARGUMENT_CALLS: dict[str, Callable[[object], Any]] = {
    "LinePipeline(params)": lambda v: _core.LinePipeline(v),
    "LinePipeline.set_params": lambda v: _core.LinePipeline().set_params(v),
    "draw_overlay(obs)": lambda v: PIPELINE.draw_overlay(np.zeros((SIZE_PX, SIZE_PX), np.uint8), v),
    "process_reference(params)": lambda v: _core.process_reference(
        np.zeros((SIZE_PX, SIZE_PX), np.uint8), v
    ),
    "LineObservation.error": lambda v: setattr(_core.LineObservation(), "error", v),
    "PidParameters(kp)": lambda v: _core.PidParameters(kp=v),
    "Pid.update(dt_s)": lambda v: _core.Pid().update(0.1, v),
    "ArmKinematics(geometry)": lambda v: _core.ArmKinematics(v),
    "ArmGeometry.yaw": lambda v: setattr(_core.ArmGeometry(), "yaw", v),
    "JointLimits": lambda v: _core.JointLimits(v, 1.0),
    "JointAngles": lambda v: _core.JointAngles(v, 0.0, 0.0),
    "forward": lambda v: KIN.forward(v),
    "within_limits": lambda v: KIN.within_limits(v),
    "inverse(elbow)": lambda v: KIN.inverse((200.0, 0.0, 100.0), v),
    "reach_intervals_x(y_mm)": lambda v: KIN.reach_intervals_x(v, 0.0),
}


@FUZZ
@given(WRONG_TYPES, st.sampled_from(sorted(WRONG_ARGUMENT_CALLS)))
def test_every_other_argument_refuses_the_wrong_type_by_value(value: object, call: str) -> None:
    if isinstance(value, int | float) and call in (
        "LineObservation.error",
        "PidParameters(kp)",
        "Pid.update(dt_s)",
        "JointLimits",
        "JointAngles",
        "reach_intervals_x(y_mm)",
    ):
        WRONG_ARGUMENT_CALLS[call](value)  # a number is a valid value here
        return
    with refused(TypeError, naming=re.escape(repr(value))):
        WRONG_ARGUMENT_CALLS[call](value)


def test_results_are_read_only() -> None:
    result = KIN.inverse((200.0, 0.0, 100.0))
    with refused(AttributeError):
        result.status = _core.IkStatus.ok
    out, _ = _core.Pid().update_measured(0.0, 0.1, 1 / 30)
    with refused(AttributeError):
        out.output = math.nan
