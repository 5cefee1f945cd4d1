"""Kernels compiled ahead: the groups of compiled kernels another process is building into numba's
on-disk cache, and a wait for one of them.

numba compiles a kernel on its first call; a fresh install's first run would pay every kernel in
turn on one core. :func:`dynshape.simulation.warmup.compile_ahead` forks a process that builds
whole groups of kernels (:data:`ROLLOUT`, then :data:`PREDICTION`) while this one plans, and
registers here when each group will be ready (:func:`expect`). Code that is about to call a group's
first kernel calls :func:`wait_for`: it returns at once where nothing is pending, else when that
process says the group is in the cache (then numba loads the kernels from there instead of compiling
them a second time on a shared core) or has ended. A kernel the other process did not build, this
one compiles itself: same code, same result. The module sits at the root, below every folder that
calls kernels, and holds no dynshape import.
"""

from __future__ import annotations

import os
import time
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event

__all__ = ["PREDICTION", "ROLLOUT", "expect", "forget", "wait_for"]

#: The compiled rollout of the Monte Carlo (:class:`~dynshape.simulation.numba_engine.NumbaEngine`).
ROLLOUT = "rollout"
#: The linear error prediction and the bat-ball crossing of the hit prediction
#: (:mod:`dynshape.analysis.covariance`, :mod:`dynshape.analysis._crossing`).
PREDICTION = "prediction"

#: The longest wait [s] for one group (then this process compiles it itself).
TIMEOUT = 300.0

#: group -> (the pid that registered it, the building process, its "ready" event).
_PENDING: dict[str, tuple[int, BaseProcess, Event]] = {}


def expect(proc: BaseProcess, ready: dict[str, Event]) -> None:
    """Register ``proc`` as building each group of ``ready`` (group -> event it sets when done)."""
    for group, event in ready.items():
        _PENDING[group] = (os.getpid(), proc, event)


def forget() -> None:
    """Drop every registration (in the building process itself, which must not wait for itself)."""
    _PENDING.clear()


def wait_for(group: str) -> None:
    """Return once ``group`` is built, its builder has ended or :data:`TIMEOUT` has passed; at once
    where nothing builds it, or in a process other than the one that registered it (a forked worker
    cannot watch its parent's child)."""
    entry = _PENDING.pop(group, None)
    if entry is None or entry[0] != os.getpid():
        return
    _, proc, event = entry
    deadline = time.monotonic() + TIMEOUT
    while not event.wait(0.02) and proc.is_alive() and time.monotonic() < deadline:
        pass
