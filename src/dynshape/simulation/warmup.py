"""Compile ahead: the compiled kernels a run will need, built in a forked process while this one plans.

numba compiles on first call and holds one lock while it does, so a fresh install's first run pays
every kernel in turn on one core. :func:`compile_ahead` forks a process that calls, on a tiny input,
the linear error prediction (:func:`~dynshape.analysis.covariance.predict_errors`, which the
hit-probability planner evaluates) and the compiled rollout of the arm's path
(:class:`~dynshape.simulation.numba_engine.NumbaEngine`, which every Monte Carlo runs): numba writes
them to its on-disk cache and this process loads them from there when it gets to them, instead of
compiling them on the same core as its planning. The prediction's kernels come first (the planner
needs them first), the rollout last; the engine's first kernel call waits for that process
(:func:`~dynshape.simulation.numba_engine.add_kernel_builder`) rather than compile the same kernel a
second time on a shared core.
Nothing else is shared (a kernel that process did not build, this one compiles itself: same code,
same result). With the cache warm the process only loads the kernels and exits.
"""

from __future__ import annotations

import logging
import multiprocessing
from multiprocessing.process import BaseProcess

import numpy as np

from dynshape.model import Arm

__all__ = ["compile_ahead"]

_log = logging.getLogger(__name__)


def compile_ahead(arm: Arm) -> BaseProcess | None:
    """Start compiling ``arm``'s kernels in a forked daemon process; None where there is no second
    core or no ``fork``. The caller may ignore the process (it ends with this one at the latest)."""
    from dynshape.simulation.mujoco_engine import available_threads
    from dynshape.simulation.numba_engine import add_kernel_builder

    if available_threads() < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return None
    proc = multiprocessing.get_context("fork").Process(target=_child, args=(arm,), daemon=True,
                                                       name="dynshape-compile-ahead")
    proc.start()
    add_kernel_builder(proc)
    return proc


def _child(arm: Arm) -> None:
    """The forked process: :func:`_compile` with its own signal handling.

    The fork inherits the command's handlers (SIGTERM raised as an exception, for its clean-up); this
    process has nothing to clean up: a SIGTERM (its parent ending early, e.g. on a bad input) ends it
    quietly, and Ctrl-C, which reaches the whole process group, is its parent's to report.
    """
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _compile(arm)


def _compile(arm: Arm) -> None:
    """Call each kernel once on 10 ms at rest (results discarded; built by hand, not by the planner's
    dynamics, which this process's parent is compiling at the same time)."""
    from dynshape.analysis.covariance import linearise_steps, predict_errors, rollout_from
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.nominal import NominalTorque
    from dynshape.simulation.numba_engine import NumbaEngine

    try:
        n = arm.n
        zeros = np.zeros((11, n))
        q = zeros + np.clip(0.0, arm.lower_limits, arm.upper_limits)
        nominal = NominalTorque(t=np.linspace(0.0, 0.01, 11), q=q, qd=zeros, qdd=zeros, tau=zeros,
                                tau_hold=zeros, control_period=1e-3)
        noise = GaussianWhiteNoise.isotropic(1.0, n)
        steps = linearise_steps(arm, nominal)
        predict_errors(arm, nominal, noise, steps=steps)
        rollout_from(arm, nominal, 0, np.concatenate([q[0], zeros[0]]), steps)
        NumbaEngine(arm).rollout_sampled(nominal, noise, seed=0, trials=1)
    except Exception:  # only a head start: the run compiles whatever is missing itself
        _log.debug("compile ahead failed", exc_info=True)
