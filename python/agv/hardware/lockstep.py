"""One simulated time for several robot threads: the world steps when every active robot sleeps.

Conservative lockstep as in discrete-event simulation (Chandy and Misra, "Distributed
simulation", IEEE TSE 1979): time advances only to the earliest time an active robot asked to
sleep until, and only once every active robot has asked, so each robot's loop sees the same
world whatever the threads' speeds (within one instant the robots act in the threads' order:
an object one places is seen by another's frame of that instant or of the next). A robot that
waits for work is marked idle and holds nobody back (it wakes once its time has passed, maybe
later); when every robot is idle, time follows the wall clock ("wall") or jumps to the
earliest wake-up ("jump"). A robot whose loop ends must leave, or time waits for it forever.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Protocol

EPS_S = 1e-12  # a wake-up this close to the world's time is due
IDLE_POLICIES = ("wall", "jump")

AfterStep = Callable[[float], None]


class SteppedWorld(Protocol):
    """What the lockstep needs of a world: its time and fixed physics steps."""

    @property
    def time_s(self) -> float:
        """Simulated time since the start."""

    def physics_steps(self, dt_s: float) -> int:
        """How many equal physics steps step(dt_s) takes."""

    def step(self, dt_s: float) -> None:
        """Advance by dt_s."""


def advance(world: SteppedWorld, t_s: float, after_step: AfterStep) -> None:
    """Step the world to t_s one physics step at a time, after_step(time) after each (a no-op
    when already there): the steps world.step(t_s - now) would take."""
    dt_s = t_s - world.time_s
    if dt_s <= EPS_S:
        return
    n = world.physics_steps(dt_s)
    for _ in range(n):
        world.step(dt_s / n)
        after_step(world.time_s)


class Lockstep:
    """The shared clock of several robots in one world, each in its own thread.

    Each robot joins with its index and its after-step hooks; sleep_until(index, t) blocks its
    thread until the world's time reaches t. The world steps, in whichever thread asked last,
    to the earliest wake-up of the active robots once every active robot is asleep; after
    each physics step every robot's hooks run, in index order. A robot starts active.
    """

    def __init__(
        self,
        world: SteppedWorld,
        when_all_idle: str = "wall",
        wall_s: Callable[[], float] = time.monotonic,
    ) -> None:
        if when_all_idle not in IDLE_POLICIES:
            raise ValueError(f"when_all_idle={when_all_idle!r}: one of {', '.join(IDLE_POLICIES)}")
        self._world = world
        self._policy = when_all_idle
        self._wall_s = wall_s
        self._cond = threading.Condition()
        self._hooks: dict[int, AfterStep] = {}
        self._idle: set[int] = set()
        self._wanted: dict[int, float] = {}  # robot -> the time it sleeps until
        self._all_idle_since: tuple[float, float] | None = None  # (wall s, sim s)

    def join(self, index: int, after_step: AfterStep = lambda _t: None) -> None:
        """Add robot `index` (active) with the hook run after every physics step."""
        with self._cond:
            if index in self._hooks:
                raise ValueError(f"robot {index!r} has joined the lockstep already")
            self._hooks[index] = after_step
            self._all_idle_since = None
            self._cond.notify_all()

    def leave(self, index: int) -> None:
        """Remove robot `index` (its loop has ended): it holds time back no more."""
        with self._cond:
            self._member(index)
            del self._hooks[index]
            self._idle.discard(index)
            self._note_idle()
            self._cond.notify_all()

    def set_idle(self, index: int, idle: bool) -> None:
        """Mark robot `index` idle (it waits for work and holds nobody back) or active."""
        with self._cond:
            self._member(index)
            if idle:
                self._idle.add(index)
                self._note_idle()
            else:
                self._idle.discard(index)
                self._all_idle_since = None
            self._cond.notify_all()

    def is_idle(self, index: int) -> bool:
        """Whether robot `index` is marked idle."""
        with self._cond:
            self._member(index)
            return index in self._idle

    @contextmanager
    def idle(self, index: int) -> Iterator[None]:
        """Robot `index` is idle inside the block (it waits for work), active again after."""
        self.set_idle(index, True)
        try:
            yield
        finally:
            self.set_idle(index, False)

    def sleep_until(self, index: int, t_s: float) -> None:
        """Block robot `index`'s thread until the world's time reaches t_s."""
        with self._cond:
            self._member(index)
            self._wanted[index] = t_s
            try:
                while self._world.time_s < t_s - EPS_S:
                    target = self._next_time()
                    delay_s = 0.0 if target is None else self._idle_delay_s(target)
                    if target is None or delay_s > 0.0:
                        self._cond.wait(None if target is None else delay_s)
                        continue
                    advance(self._world, target, self._after_step)
                    self._cond.notify_all()
            finally:
                del self._wanted[index]

    def _next_time(self) -> float | None:
        """The time to step to now, or None while an active robot is still working."""
        now_s = self._world.time_s
        active = [i for i in self._hooks if i not in self._idle]
        if active:
            wanted = [self._wanted.get(i) for i in active]
            if any(t is None or t <= now_s + EPS_S for t in wanted):
                return None  # working, or woken and not yet running
            return min(t for t in wanted if t is not None)
        later = [t for t in self._wanted.values() if t > now_s + EPS_S]
        return min(later) if later else None

    def _idle_delay_s(self, target_s: float) -> float:
        """How long to wait before stepping to target_s: with every robot idle under the
        "wall" policy, until the wall clock has run as far since they all went idle."""
        since = self._all_idle_since
        if since is None or self._policy == "jump":
            return 0.0
        wall0_s, sim0_s = since
        return wall0_s + (target_s - sim0_s) - self._wall_s()

    def _note_idle(self) -> None:
        """Start the wall-clock anchor when the last active robot goes idle."""
        if self._all_idle_since is None and self._idle >= set(self._hooks):
            self._all_idle_since = (self._wall_s(), self._world.time_s)

    def _after_step(self, t_s: float) -> None:
        """Every robot's hooks, in index order."""
        for index in sorted(self._hooks):
            self._hooks[index](t_s)

    def _member(self, index: int) -> None:
        """ValueError when robot `index` has not joined."""
        if index not in self._hooks:
            raise ValueError(f"robot {index!r} has not joined the lockstep")
