"""Types of agv._core, the pybind11 module over the C++ core (cpp/bindings): line pipeline, PID,
wheel mixer, arm kinematics. Units are in the names. Parameter structs are plain values; whoever
uses them (LinePipeline, process_reference, Pid, ArmKinematics) or their validate() raises
ValueError naming the bad field; a value of the wrong type is pybind11's TypeError, which shows it.
tests/python/test_core_stub.py keeps this file and the module in step.
"""

from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

__version__: str

_Frame = npt.NDArray[np.uint8]  # HxW grey or HxWx3 BGR, C-contiguous
_Target = npt.ArrayLike  # (x, y, z) in mm: 3 real numbers

# ---------------------------------------------------------------- enums (pybind11 py::enum_)

class _Enum:
    __members__: ClassVar[dict[str, Any]]
    def __init__(self, value: int) -> None: ...
    def __eq__(self, other: object) -> bool: ...
    def __ne__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...
    def __int__(self) -> int: ...
    def __index__(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

class JunctionType(_Enum):
    """Junction class read from the ROI's edges."""

    __members__: ClassVar[dict[str, JunctionType]]
    none: ClassVar[JunctionType]
    left_branch: ClassVar[JunctionType]
    right_branch: ClassVar[JunctionType]
    t_junction: ClassVar[JunctionType]
    cross: ClassVar[JunctionType]
    corner_left: ClassVar[JunctionType]
    corner_right: ClassVar[JunctionType]

class CodePath(_Enum):
    """Which code LinePipeline.process runs (results identical)."""

    __members__: ClassVar[dict[str, CodePath]]
    best: ClassVar[CodePath]
    portable: ClassVar[CodePath]

class PidStatus(_Enum):
    """Outcome of one Pid.update_measured cycle."""

    __members__: ClassVar[dict[str, PidStatus]]
    ok: ClassVar[PidStatus]
    invalid_time_step: ClassVar[PidStatus]
    invalid_input: ClassVar[PidStatus]

class ElbowMode(_Enum):
    """Which of the two planar IK solutions to use."""

    __members__: ClassVar[dict[str, ElbowMode]]
    up: ClassVar[ElbowMode]
    down: ClassVar[ElbowMode]
    any: ClassVar[ElbowMode]

class IkStatus(_Enum):
    """Outcome of an IK query."""

    __members__: ClassVar[dict[str, IkStatus]]
    ok: ClassVar[IkStatus]
    out_of_reach: ClassVar[IkStatus]
    joint_limit: ClassVar[IkStatus]
    invalid_input: ClassVar[IkStatus]

# ---------------------------------------------------------------- line pipeline

class LineParams:
    """Parameters of the line pipeline (units in names); defaults are the C++ struct's."""

    image_width_px: int
    image_height_px: int
    roi_x_px: int
    roi_y_px: int
    roi_width_px: int
    roi_height_px: int
    erode_iterations: int
    dilate_iterations: int
    min_coverage: float
    max_dark_fraction: float
    min_contrast: float
    exit_min_run_px: int
    max_path_width_px: int
    shading_radius_px: int
    max_tape_ratio: float
    def __init__(
        self,
        *,
        image_width_px: int = ...,
        image_height_px: int = ...,
        roi_x_px: int = ...,
        roi_y_px: int = ...,
        roi_width_px: int = ...,
        roi_height_px: int = ...,
        erode_iterations: int = ...,
        dilate_iterations: int = ...,
        min_coverage: float = ...,
        max_dark_fraction: float = ...,
        min_contrast: float = ...,
        exit_min_run_px: int = ...,
        max_path_width_px: int = ...,
        shading_radius_px: int = ...,
        max_tape_ratio: float = ...,
    ) -> None: ...
    def validate(self) -> None:
        """Raises ValueError naming a bad field."""
    def filter_margin_px(self) -> int:
        """Pixels around the ROI that the filters read (ValueError for invalid parameters)."""

class LineObservation:
    """What the pipeline saw in one frame."""

    path_found: bool
    centroid_x_px: float
    centroid_y_px: float
    error: float
    junction: JunctionType
    terminal: bool
    end_ahead: bool
    left_exit: bool
    right_exit: bool
    far_exit: bool
    coverage: float
    dark_px: int
    otsu_threshold: int
    contrast: float
    def __init__(self) -> None: ...

class LinePipeline:
    """The fast C++ line pipeline."""

    def __init__(self, params: LineParams = ...) -> None: ...
    @property
    def params(self) -> LineParams:
        """A copy of the parameters; assign a whole LineParams to change them (validated)."""
    @params.setter
    def params(self, params: LineParams) -> None: ...
    def set_params(self, params: LineParams) -> None: ...
    @property
    def code_path(self) -> CodePath:
        """best (AVX2 where present) or portable (the code a CPU without AVX2 runs)."""
    @code_path.setter
    def code_path(self, path: CodePath) -> None: ...
    def process(self, frame: _Frame) -> LineObservation:
        """Observation of one BGR (HxWx3) or grey (HxW) uint8 frame."""
    def draw_overlay(self, frame: _Frame, obs: LineObservation) -> _Frame:
        """A BGR copy of the frame with the observation drawn."""
    def binary_roi(self) -> _Frame:
        """A copy of the last frame's binary ROI (255 = dark)."""

def process_reference(frame: _Frame, params: LineParams = ...) -> LineObservation:
    """The plain full-frame version of process (the reference the fast one equals)."""

def frame_data_address(frame: _Frame) -> int:
    """Address of the buffer the C++ side wraps (the conversion of process)."""

def set_num_threads(threads: int) -> None:
    """Threads OpenCV of the C++ core may use (cv::setNumThreads; -1 default, 0 sequential)."""

# ---------------------------------------------------------------- PID and wheel mixer

class PidParameters:
    """PID parameters; gains are per nominal sample; defaults are the C++ struct's."""

    kp: float
    ki: float
    kd: float
    nominal_dt_s: float
    output_min: float
    output_max: float
    integral_limit: float
    derivative_on_measurement: bool
    def __init__(
        self,
        *,
        kp: float = ...,
        ki: float = ...,
        kd: float = ...,
        nominal_dt_s: float = ...,
        output_min: float = ...,
        output_max: float = ...,
        integral_limit: float = ...,
        derivative_on_measurement: bool = ...,
    ) -> None: ...
    def validate(self) -> None:
        """Raises ValueError naming a bad parameter."""

class PidOutput:
    """One cycle's output and its terms."""

    @property
    def output(self) -> float: ...
    @property
    def p_term(self) -> float: ...
    @property
    def i_term(self) -> float: ...
    @property
    def d_term(self) -> float: ...
    @property
    def saturated(self) -> bool: ...

class Pid:
    """Discrete PID controller, time-step aware, with anti-windup."""

    def __init__(self, params: PidParameters = ...) -> None: ...
    def update(self, error: float, dt_s: float) -> float:
        """One cycle on error = setpoint - measurement (ValueError if not finite)."""
    def update_measured(
        self, setpoint: float, measurement: float, dt_s: float
    ) -> tuple[PidOutput, PidStatus]:
        """One cycle on a setpoint and a measurement; returns (PidOutput, PidStatus)."""
    def reset(self) -> None:
        """Forgets the integral and the previous sample."""
    @property
    def parameters(self) -> PidParameters:
        """A copy of the parameters in use (changing it changes nothing: build a new Pid)."""
    @property
    def integral(self) -> float: ...

def mix_wheels(base: float, u: float, limit: float = ...) -> tuple[float, float]:
    """(left, right) = (base + u, base - u), each clamped to [-limit, limit]."""

# ---------------------------------------------------------------- arm kinematics

class JointLimits:
    min_rad: float
    max_rad: float
    def __init__(self, min_rad: float, max_rad: float) -> None: ...

class ArmGeometry:
    """JETANK arm dimensions [mm] and joint limits [rad]."""

    upper_arm_mm: float
    forearm_mm: float
    gripper_offset_mm: float
    gripper_normal_mm: float
    base_x_mm: float
    base_y_mm: float
    shoulder_height_mm: float
    shoulder_offset_mm: float
    yaw: JointLimits
    shoulder: JointLimits
    elbow: JointLimits
    def __init__(self) -> None: ...
    def validate(self) -> None:
        """Raises ValueError naming a bad dimension or limit."""

class JointAngles:
    yaw_rad: float
    shoulder_rad: float
    elbow_rad: float
    def __init__(
        self, yaw_rad: float = ..., shoulder_rad: float = ..., elbow_rad: float = ...
    ) -> None: ...

class IkResult:
    @property
    def status(self) -> IkStatus: ...
    @property
    def joints(self) -> JointAngles: ...
    @property
    def miss_mm(self) -> float: ...
    @property
    def limiting_joint(self) -> int: ...
    @property
    def limit_excess_rad(self) -> float: ...
    @property
    def elbow(self) -> ElbowMode: ...

class ArmKinematics:
    """Analytic FK/IK of the JETANK arm (robot frame, mm, rad)."""

    def __init__(self, geometry: ArmGeometry = ...) -> None: ...
    @property
    def geometry(self) -> ArmGeometry:
        """A copy of the geometry in use (changing it changes nothing)."""
    def forward(self, joints: JointAngles) -> npt.NDArray[np.float64]:
        """Gripping point [mm] in the robot frame for the (finite) joint angles."""
    def inverse(self, target_mm: _Target, elbow: ElbowMode = ...) -> IkResult:
        """Joint angles putting the gripping point at target_mm, as an IkResult."""
    def reachable(self, target_mm: _Target, elbow: ElbowMode = ...) -> bool:
        """True when inverse() succeeds for the target and elbow mode."""
    def distance_to_workspace_mm(self, target_mm: _Target) -> float:
        """Distance [mm] from the (finite) target to the reachable workspace (0 inside)."""
    def within_limits(self, joints: JointAngles) -> bool:
        """True when every joint is inside its limits."""
    def reach_intervals_x(
        self, y_mm: float, z_mm: float, elbow: ElbowMode = ...
    ) -> list[tuple[float, float]]:
        """Ascending (min_mm, max_mm) runs of robot-frame x where (x, y_mm, z_mm) is reachable."""
