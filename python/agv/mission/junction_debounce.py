"""Junction detection debounced over frames: a class must persist before it is believed; and
how far the dead-reckoning window's far edge grows with slip (slip only ever shortens the
ground the tracks cover, so the dead reckoning can only run ahead of the truth)."""

from __future__ import annotations


class Debouncer:
    """Confirms a condition after `frames_required` consecutive true frames (one rising edge)."""

    def __init__(self, frames_required: int) -> None:
        if frames_required < 1:
            raise ValueError(f"frames_required {frames_required} must be >= 1")
        self._required = frames_required
        self._count = 0
        self._fired = False

    def update(self, seen: bool) -> bool:
        """Feed one frame; True exactly once, on the frame that completes the run."""
        self._count = self._count + 1 if seen else 0
        if self._count == 0:
            self._fired = False
        if self._count >= self._required and not self._fired:
            self._fired = True
            return True
        return False

    def reset(self) -> None:
        """Forget the current run."""
        self._count = 0
        self._fired = False

    @property
    def count(self) -> int:
        """Consecutive frames the condition has held."""
        return self._count


def slip_extra_mm(driven_since_fix_mm: float, slip_allowance: float, room_mm: float) -> float:
    """How much later than predicted (mm of dead-reckoned travel) a landmark may still show.

    A slip fraction s makes the truth cover (1 - s) of what the dead reckoning drove since
    its last map fix, so a landmark shows s x driven late; the allowance bounds s. room_mm
    caps it so the widened window stops short of the next landmark's own window.
    """
    if slip_allowance < 0.0 or slip_allowance >= 1.0:
        raise ValueError(f"slip_allowance {slip_allowance} must be in [0, 1)")
    return max(0.0, min(slip_allowance * max(driven_since_fix_mm, 0.0), room_mm))
