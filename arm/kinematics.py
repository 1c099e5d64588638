"""Inverse and forward kinematics of the JETANK arm: a typed front over agv._core (C++, Eigen).

The analytic solution (base yaw, then the planar two-link law of cosines) lives in
cpp/src/arm/arm_kinematics.cpp; this file turns its status codes into exceptions and adds the
creep helper the mission uses when a drop point is out of reach.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from arm import core_binding as _core
from arm.geometry import ArmGeometry

Elbow = Literal["up", "down", "any"]
_ELBOW = {"up": _core.ElbowMode.up, "down": _core.ElbowMode.down, "any": _core.ElbowMode.any}
_JOINT_NAMES = ("yaw", "shoulder", "elbow")


@dataclass(frozen=True)
class JointAngles:
    """Angles of the three positioning joints, in radians."""

    yaw_rad: float
    shoulder_rad: float
    elbow_rad: float

    def as_tuple(self) -> tuple[float, float, float]:
        """(yaw, shoulder, elbow) in radians."""
        return (self.yaw_rad, self.shoulder_rad, self.elbow_rad)


class UnreachableError(ValueError):
    """The target cannot be reached; miss_mm is its distance to the reachable workspace."""

    def __init__(
        self,
        target_mm: Sequence[float],
        miss_mm: float,
        reason: str,
        limiting_joint: str | None = None,
        limit_excess_rad: float = 0.0,
    ) -> None:
        self.target_mm = tuple(float(v) for v in target_mm)
        self.miss_mm = miss_mm
        self.reason = reason
        self.limiting_joint = limiting_joint
        self.limit_excess_rad = limit_excess_rad
        x, y, z = self.target_mm
        detail = f"target ({x:.1f}, {y:.1f}, {z:.1f}) mm is {reason}; it misses by {miss_mm:.1f} mm"
        if limiting_joint is not None:
            detail += (
                f" ({limiting_joint} limit exceeded by {math.degrees(limit_excess_rad):.1f} deg)"
            )
        super().__init__(detail)


def _elbow(elbow: Elbow) -> _core.ElbowMode:
    try:
        return _ELBOW[elbow]
    except KeyError:
        raise ValueError(f"elbow = {elbow!r} must be one of 'up', 'down', 'any'") from None


def _target(target_mm: Sequence[float]) -> tuple[float, float, float]:
    try:
        size = len(target_mm)
    except TypeError:
        raise TypeError(f"target_mm = {target_mm!r} must be a sequence (x, y, z) in mm") from None
    if size != 3:
        raise ValueError(f"target_mm = {target_mm!r} must be (x, y, z) in mm")
    # Real numbers only: float() would drop a complex value's imaginary part, or parse a string
    if not all(isinstance(v, numbers.Real) for v in target_mm):
        raise TypeError(f"target_mm = {target_mm!r} must be 3 real numbers (x, y, z) in mm")
    x, y, z = (float(v) for v in target_mm)
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise ValueError(f"target_mm = {target_mm!r} must be finite")
    return (x, y, z)


class ArmKinematics:
    """FK/IK of the arm in the robot frame (x forward, y left, z up; mm and radians)."""

    def __init__(self, geometry: ArmGeometry | None = None) -> None:
        self.geometry = geometry or ArmGeometry()
        self._core = _core.ArmKinematics(self.geometry.to_core())

    def forward(self, joints: JointAngles) -> tuple[float, float, float]:
        """Gripping point (x, y, z) in mm for the given joint angles."""
        p = self._core.forward(_core.JointAngles(*joints.as_tuple()))
        return (float(p[0]), float(p[1]), float(p[2]))

    def inverse(self, target_mm: Sequence[float], elbow: Elbow = "up") -> JointAngles:
        """Joint angles that put the gripping point at target_mm; raises UnreachableError."""
        target = _target(target_mm)
        result = self._core.inverse(target, _elbow(elbow))
        if result.status == _core.IkStatus.ok:
            q = result.joints
            return JointAngles(q.yaw_rad, q.shoulder_rad, q.elbow_rad)
        if result.status == _core.IkStatus.out_of_reach:
            raise UnreachableError(target, result.miss_mm, "out of the links' reach")
        joint = _JOINT_NAMES[result.limiting_joint] if result.limiting_joint >= 0 else None
        reason = "outside the joint limits"
        if result.miss_mm < 1e-6:
            reason = f"reachable only with another elbow mode than {elbow!r}"
        raise UnreachableError(target, result.miss_mm, reason, joint, result.limit_excess_rad)

    def reachable(self, target_mm: Sequence[float], elbow: Elbow = "any") -> bool:
        """True when inverse() would succeed for this target."""
        return bool(self._core.reachable(_target(target_mm), _elbow(elbow)))

    def miss_mm(self, target_mm: Sequence[float]) -> float:
        """Distance from the target to the reachable workspace (0 when reachable), in mm."""
        return float(self._core.distance_to_workspace_mm(_target(target_mm)))

    def within_limits(self, joints: JointAngles) -> bool:
        """True when every joint is inside its limits."""
        return bool(self._core.within_limits(_core.JointAngles(*joints.as_tuple())))

    def reach_intervals_x(
        self, y_mm: float, z_mm: float, elbow: Elbow = "any"
    ) -> list[tuple[float, float]]:
        """Intervals of robot-frame x (ascending, to 0.01 mm) where (x, y, z) is reachable."""
        return [(lo, hi) for lo, hi in self._core.reach_intervals_x(y_mm, z_mm, _elbow(elbow))]

    def creep_to_reach_mm(
        self,
        target_mm: Sequence[float],
        margin_mm: float = 5.0,
        keep_out_x_mm: float | None = None,
        elbow: Elbow = "any",
    ) -> float:
        """How far the robot must drive along its x axis (+ forward) to bring the target in reach.

        Driving forward by d moves the target to x - d in the robot frame. The result puts the
        target at least margin_mm inside a reachable interval (and ahead of keep_out_x_mm, if
        given), choosing the smallest |d|; 0.0 when no motion is needed.
        Raises UnreachableError when no x along the line (y, z) is reachable, ValueError for a
        non-finite target or keep-out, or a negative or non-finite margin.
        """
        x, y, z = _target(target_mm)
        if not math.isfinite(margin_mm) or margin_mm < 0.0:
            raise ValueError(f"margin_mm = {margin_mm!r} must be finite and >= 0")
        if keep_out_x_mm is not None and not math.isfinite(keep_out_x_mm):
            raise ValueError(f"keep_out_x_mm = {keep_out_x_mm!r} must be finite or None")
        best: float | None = None
        for lo, hi in self.reach_intervals_x(y, z, elbow):
            lo = max(lo, keep_out_x_mm) if keep_out_x_mm is not None else lo
            lo, hi = lo + margin_mm, hi - margin_mm
            if lo > hi:
                continue
            d = 0.0 if lo <= x <= hi else (x - hi if x > hi else x - lo)
            if best is None or abs(d) < abs(best):
                best = d
        if best is None:
            raise UnreachableError(
                (x, y, z), self.miss_mm((x, y, z)), f"not reachable anywhere along y = {y:.1f} mm"
            )
        return best
