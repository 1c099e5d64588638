"""Runs a Python module as a child that ends when its parent does: `python -m
agv.wiring.child_guard PARENT_PID MODULE ARGS...` (Linux: prctl PR_SET_PDEATHSIG, elsewhere a
thread that watches the parent), so a killed robot loop never leaves its edge server behind."""

from __future__ import annotations

import ctypes
import os
import runpy
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCH_PERIOD_S = 0.5


def die_with_parent(parent_pid: int) -> None:
    """SIGTERM to this process when the parent ends (at once if it already has)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    else:
        threading.Thread(target=_watch, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the guard was set
        os.kill(os.getpid(), signal.SIGTERM)


def _watch(parent_pid: int) -> None:
    """Poll the parent's pid; SIGTERM to this process once it is gone."""
    while os.getppid() == parent_pid:
        time.sleep(WATCH_PERIOD_S)
    os.kill(os.getpid(), signal.SIGTERM)


def main(argv: list[str]) -> None:
    """Guard, then run MODULE as __main__ with ARGS as its command line."""
    parent, module, *args = argv
    die_with_parent(int(parent))
    sys.argv = [module, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main(sys.argv[1:])
