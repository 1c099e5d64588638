"""The visual fix at a leg's end, applied to the dead reckoning: the pose measured from the tape
end in a frame taken standing (mission/visual_fix.py) replaces the wheel odometry's when it is
plausible, and the stretch since an earlier map correction on the same tape teaches the grip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agv.config import VehicleConfig
from agv.map import Leg, wrap_angle
from agv.mission.dead_reckoning import DeadReckoning
from agv.mission.visual_fix import NoFixError, PoseFix, TapeEndFixer, fix_pose

MAX_CORRECTION_MM = 160.0  # a fix farther than this from the dead reckoning is not believed
MAX_TURN_RAD = math.radians(10.0)  # ... nor one turned more than this from it
MAX_RESIDUAL_MM = 0.6  # the edge rows must lie this close to one line
SAME_TAPE_MM = 15.0  # an anchor this close to the tape's line lies on the same straight tape
GRIP_FULL_STRETCH_MM = 400.0  # a stretch this long teaches the grip at full weight
HEADING_ROWS = 24  # fewer edge rows (mm of tape) say the heading less well than the wheels


@dataclass(frozen=True)
class FixRecord:
    """One fix applied (or refused): the fit's residual, how far it moved the dead reckoning,
    the grip measured over the stretch before it (None: no anchor), how much tape the view
    showed, and why it was refused."""

    residual_mm: float | None
    correction_mm: float | None
    grip: float | None
    refused: str = ""
    seen_mm: float = 0.0

    @property
    def applied(self) -> bool:
        """The fix corrected the dead reckoning."""
        return not self.refused


def apply_terminal_fix(
    fixer: TapeEndFixer,
    image_bgr: np.ndarray,
    dr: DeadReckoning,
    leg: Leg,
    vehicle: VehicleConfig,
) -> FixRecord:
    """Measure the robot's pose against the tape end of `leg` and correct the dead reckoning
    with it (position and heading), unless the frame shows no usable end or the fix lies
    implausibly far from the dead reckoning."""
    try:
        view = fixer.measure(image_bgr)
    except NoFixError as error:
        return FixRecord(None, None, None, str(error))
    end_mm = (float(leg.polyline_mm[-1][0]), float(leg.polyline_mm[-1][1]))
    pose = dr.pose
    if view.rows < HEADING_ROWS:
        view = view.with_angle(wrap_angle(pose.heading_rad - leg.end_heading_rad))
    fix = fix_pose(view, end_mm, leg.end_heading_rad)
    moved_mm = math.hypot(fix.x_mm - pose.x_mm, fix.y_mm - pose.y_mm)
    turned = abs(wrap_angle(fix.heading_rad - pose.heading_rad))
    if view.residual_mm > MAX_RESIDUAL_MM:
        residual = f"edge residual {view.residual_mm:.2f} mm"
        return FixRecord(view.residual_mm, None, None, residual, view.seen_mm)
    if moved_mm > MAX_CORRECTION_MM or turned > MAX_TURN_RAD:
        refused = f"{moved_mm:.0f} mm, {math.degrees(turned):.1f} deg from the dead reckoning"
        return FixRecord(view.residual_mm, moved_mm, None, refused, view.seen_mm)
    grip = _learn_grip(dr, fix, leg, vehicle)
    dr.correct(fix.x_mm, fix.y_mm, fix.heading_rad)
    return FixRecord(view.residual_mm, moved_mm, grip, "", view.seen_mm)


def _learn_grip(dr: DeadReckoning, fix: PoseFix, leg: Leg, vehicle: VehicleConfig) -> float | None:
    """Teach the dead reckoning's grip from the newest anchor on the same straight tape at least
    grip_min_stretch_mm back; returns the grip measured (None: no such anchor)."""
    c, s = math.cos(leg.end_heading_rad), math.sin(leg.end_heading_rad)
    for travelled_mm, x_mm, y_mm in reversed(dr.anchors):
        driven_mm = dr.travelled_mm - travelled_mm
        if driven_mm < vehicle.grip_min_stretch_mm:
            continue
        dx, dy = fix.x_mm - x_mm, fix.y_mm - y_mm
        if abs(dx * s - dy * c) > SAME_TAPE_MM:
            return None  # the newest long-enough anchor lies on another stretch of tape
        map_mm = dx * c + dy * s
        measured = dr.grip * map_mm / driven_mm
        weight = min(1.0, driven_mm / GRIP_FULL_STRETCH_MM)
        dr.learn_grip(map_mm, driven_mm, weight, (vehicle.grip_min, vehicle.grip_max), math.inf)
        return measured
    return None
