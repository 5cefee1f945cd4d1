"""Kernels compiled ahead: the groups of compiled kernels another process is building into numba's
on-disk cache, and a wait for one of them.

numba compiles a kernel on its first call; a fresh install's first run would pay every kernel in
turn on one core. :func:`dynshape.ahead.build.compile_ahead` forks a process that builds
whole groups of kernels (:data:`PATH`, :data:`LINEAR`, :data:`CROSSING`, :data:`ROLLOUT`, :data:`TASK`,
:data:`PLANTS`) while this one plans,
and registers each group here with a claim and a "ready" event (:func:`expect`). Code that is about
to call a group's first kernel calls :func:`wait_for`, and whoever claims a group first builds it:
where that process has not started the group, this one claims it and compiles it at once (that
process then skips it); where it has, this one waits until the group is in numba's cache (then
loads the kernels from there instead of compiling them a second time on a shared core) or that
process has ended. Where nothing is registered, :func:`wait_for` returns at once. Either way the
kernels are the same code with the same results. This registry sits at the root, below every folder
that calls kernels, and holds no dynshape import; the builder, :mod:`dynshape.ahead.build`, sits above
them (it calls their kernels) and is imported only by the commands that start it.
"""

from __future__ import annotations

import os
import threading
import time
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event, Lock

__all__ = ["CROSSING", "LINEAR", "PATH", "PLANTS", "ROLLOUT", "TASK", "Group", "expect", "forget", "wait_for"]

#: Phase 2's compiled RK4 of the planar planner (:mod:`dynshape.planning.phase2`): the costliest single
#: kernel to compile (about 13 CPU-s), which the planner needs a few seconds into the first run.
PATH = "path"
#: The compiled rollout of the Monte Carlo (:class:`~dynshape.simulation.numba_engine.NumbaEngine`).
ROLLOUT = "rollout"
#: The bat-ball crossing of the hit prediction (:mod:`dynshape.analysis._crossing`) and the hit evaluator
#: (:mod:`dynshape.analysis._hit_kernel`).
CROSSING = "crossing"
#: The linear error prediction (:mod:`dynshape.analysis.covariance`, the hit prediction's timing flow).
LINEAR = "linear"

#: The task planner's compiled projection onto the target (:func:`dynshape.planning.project_within_limits`),
#: which the held-task section runs in forked workers (each would compile it on its own).
TASK = "task"
#: The Monte Carlo with a plant per trial (model-error ensembles: another path of the rollout kernel).
PLANTS = "plants"

#: A group's claim (acquired by whoever builds it) and its "ready" event (set by the builder when done).
Group = tuple[Lock, Event]

#: The longest wait [s] for one group (then this process compiles it itself).
TIMEOUT = 300.0

#: group -> (the pid that registered it, the building process, the group's claim and event).
_PENDING: dict[str, tuple[int, BaseProcess, Group]] = {}
#: Held while a thread waits: a second thread that reaches a group (phase 2's helper thread, a Monte
#: Carlo's workers) waits behind the first instead of finding the group gone and compiling it itself.
_WAITING = threading.Lock()


def _new_lock() -> None:  # a process forked while a thread waited must not inherit a held lock
    global _WAITING
    _WAITING = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_new_lock)


def expect(proc: BaseProcess, groups: dict[str, Group]) -> None:
    """Register ``proc`` as building the ``groups`` it claims (group name -> claim and event)."""
    for name, group in groups.items():
        _PENDING[name] = (os.getpid(), proc, group)


def forget() -> None:
    """Drop every registration (in the building process itself, which must not wait for itself)."""
    _PENDING.clear()


def wait_for(group: str) -> None:
    """Return at once where nothing builds ``group`` or its builder has not claimed it (this process
    then claims it and compiles it itself), or in a process other than the one that registered it (a
    forked worker cannot watch its parent's child); else once the group is built, its builder has
    ended or :data:`TIMEOUT` has passed. Threads of this process that reach the group meanwhile
    return with the first."""
    first = _PENDING.get(group)
    if first is None or first[0] != os.getpid():
        _PENDING.pop(group, None)
        return
    with _WAITING:  # the registration stays until the wait is over: a thread that finds it waits here
        entry = _PENDING.get(group)
        if entry is None:
            return
        _, proc, (claim, event) = entry
        if not claim.acquire(block=False):
            deadline = time.monotonic() + TIMEOUT
            while not event.wait(0.02) and proc.is_alive() and time.monotonic() < deadline:
                pass
        _PENDING.pop(group, None)
