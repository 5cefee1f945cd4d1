"""Compile ahead: the compiled kernels a run will need, built in a forked process while this one plans.

numba compiles on first call and holds one lock while it does, so a fresh install's first run pays
every kernel in turn on one core. :func:`compile_ahead` forks a process that calls, on tiny inputs,
first the compiled rollout of the arm's path (:class:`~dynshape.simulation.numba_engine.NumbaEngine`,
which every Monte Carlo runs), then the linear error prediction
(:func:`~dynshape.analysis.covariance.predict_errors`) and the bat-ball crossing of the hit
prediction (:class:`~dynshape.analysis._crossing.BatView`), which the hit-probability planner
evaluates: numba writes them to its on-disk cache. This process compiles the planner's kernels
meanwhile and, at the first call of each group, waits for that process (:mod:`dynshape.ahead`) and
loads the group from the cache instead of compiling it a second time on a shared core. The rollout
comes first because the planner's first kernels (positions, Jacobians, the mass matrix) are the
prediction's too: by the time that process gets to the prediction, this one has them in the cache.
With the cache warm the process only loads the kernels and exits.
"""

from __future__ import annotations

import logging
import multiprocessing
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event

import numpy as np

from dynshape import ahead
from dynshape.model import Arm

__all__ = ["compile_ahead"]

_log = logging.getLogger(__name__)


def compile_ahead(arm: Arm) -> BaseProcess | None:
    """Start compiling ``arm``'s kernels in a forked daemon process; None where there is no second
    core or no ``fork``. The caller may ignore the process (it ends with this one at the latest)."""
    from dynshape.simulation.mujoco_engine import available_threads

    if available_threads() < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return None
    ctx = multiprocessing.get_context("fork")
    ready = {ahead.ROLLOUT: ctx.Event(), ahead.PREDICTION: ctx.Event()}
    proc = ctx.Process(target=_child, args=(arm, ready), daemon=True, name="dynshape-compile-ahead")
    proc.start()
    ahead.expect(proc, ready)
    return proc


def _child(arm: Arm, ready: dict[str, Event]) -> None:
    """The forked process: :func:`_compile` with its own signal handling.

    The fork inherits the command's handlers (SIGTERM raised as an exception, for its clean-up); this
    process has nothing to clean up: a SIGTERM (its parent ending early, e.g. on a bad input) ends it
    quietly, and Ctrl-C, which reaches the whole process group, is its parent's to report.
    """
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ahead.forget()
    _compile(arm, ready)


def _compile(arm: Arm, ready: dict[str, Event] | None = None) -> None:
    """Call each group's kernels once on 10 ms at rest (results discarded; built by hand, not by the
    planner, which this process's parent is running at the same time), setting the group's event of
    ``ready`` after it."""
    from dynshape.analysis.warm import exercise_prediction
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.nominal import NominalTorque
    from dynshape.simulation.numba_engine import NumbaEngine

    n = arm.n
    zeros = np.zeros((11, n))
    q = zeros + np.clip(0.0, arm.lower_limits, arm.upper_limits)
    nominal = NominalTorque(t=np.linspace(0.0, 0.01, 11), q=q, qd=zeros, qdd=zeros, tau=zeros,
                            tau_hold=zeros, control_period=1e-3)
    noise = GaussianWhiteNoise.isotropic(1.0, n)
    groups = ((ahead.ROLLOUT, lambda: NumbaEngine(arm).rollout_sampled(nominal, noise, seed=0, trials=1)),
              (ahead.PREDICTION, lambda: exercise_prediction(arm, nominal)))
    for group, build in groups:
        try:
            build()
        except Exception:  # only a head start: the run compiles whatever is missing itself
            _log.debug("compile ahead failed: %s", group, exc_info=True)
        if ready is not None:
            ready[group].set()
