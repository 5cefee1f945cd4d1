"""Compile ahead: the compiled kernels a run will need, built in a forked process while this one plans.

numba compiles on first call and holds one lock while it does, so a fresh install's first run pays
every kernel in turn on one core. :func:`compile_ahead` forks a process that calls, on tiny inputs,
the kernel groups of :mod:`dynshape.ahead` in the order this process reaches them: phase 2's RK4
(:func:`exercise_path`, the costliest kernel, needed right after phase 1, which this process compiles
meanwhile), the linear error prediction and the bat-ball crossing (:func:`exercise_linear`,
:func:`exercise_crossing`), which the robust planner evaluates, the compiled rollout of the arm's path
(:class:`~dynshape.simulation.numba_engine.NumbaEngine`, which every Monte Carlo runs; open loop and
under a controller), the task planner's projection (:func:`exercise_task`, which the held-task
section's forked workers would each compile) and the rollout with a plant per trial. numba writes
them to its on-disk cache while this process compiles the planner's other kernels;
:mod:`dynshape.ahead` sees to it that no group is compiled twice. With the cache warm the process only
loads the kernels and exits. The order and the split are measured (``benchmarks/cold_start.py``).
"""

from __future__ import annotations

import logging
import multiprocessing
from multiprocessing.process import BaseProcess

import numpy as np

from dynshape import ahead
from dynshape.analysis._crossing import BatView, evaluate_near
from dynshape.analysis._planar_nodes import nominal_pass
from dynshape.analysis._prediction_steps import sample_flow
from dynshape.analysis.bat import bat_and_ball
from dynshape.analysis.covariance import linearise_steps, predict_errors, rollout_from
from dynshape.analysis.hitting import evaluate_hits_at
from dynshape.control import Controller
from dynshape.cpus import available_threads
from dynshape.dynamics import Dynamics
from dynshape.model import Arm, ModelUncertainty
from dynshape.motion import SampledMotion
from dynshape.noise import GaussianWhiteNoise

__all__ = ["compile_ahead", "exercise_crossing", "exercise_linear", "exercise_path", "exercise_task"]

_log = logging.getLogger(__name__)

#: The groups in the order the child builds them: the order the parent (``dynshape reproduce``) reaches
#: them, phase 2's RK4 first (the parent compiles phase 1's kernels meanwhile).
_ORDER = (ahead.PATH, ahead.LINEAR, ahead.CROSSING, ahead.ROLLOUT, ahead.TASK, ahead.PLANTS)


def compile_ahead(arm: Arm) -> BaseProcess | None:
    """Start compiling ``arm``'s kernels in a forked daemon process; None where there is no second
    core or no ``fork``. The caller may ignore the process (it ends with this one at the latest)."""
    if available_threads() < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return None
    ctx = multiprocessing.get_context("fork")
    groups = {name: (ctx.Lock(), ctx.Event()) for name in _ORDER}
    proc = ctx.Process(target=_child, args=(arm, groups), daemon=True, name="dynshape-compile-ahead")
    proc.start()
    ahead.expect(proc, groups)
    return proc


def _child(arm: Arm, groups: dict[str, ahead.Group]) -> None:
    """The forked process: :func:`_compile` with its own signal handling.

    The fork inherits the command's handlers (SIGTERM raised as an exception, for its clean-up); this
    process has nothing to clean up: a SIGTERM (its parent ending early, e.g. on a bad input) ends it
    quietly, and Ctrl-C, which reaches the whole process group, is its parent's to report.
    """
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ahead.forget()
    _compile(arm, groups)


def _compile(arm: Arm, groups: dict[str, ahead.Group] | None = None) -> None:
    """Build each group of :data:`_ORDER` on 10 ms at rest, built by hand, not by the planner, which
    this process's parent is running meanwhile; with ``groups``, only those this process claims
    first, setting each one's event when done."""
    from dynshape.simulation.numba_engine import NumbaEngine

    n = arm.n
    zeros = np.zeros((11, n))
    q = zeros + np.clip(0.0, arm.lower_limits, arm.upper_limits)
    nominal = SampledMotion(t=np.linspace(0.0, 0.01, 11), q=q, qd=zeros, qdd=zeros, tau=zeros,
                            tau_hold=zeros, control_period=1e-3)
    noise = GaussianWhiteNoise.isotropic(1.0, n)
    pd = Controller.pd(np.ones(n), np.ones(n))  # the closed-loop kernel: reproduce's "closed loop" runs it

    def rollouts() -> None:
        engine = NumbaEngine(arm)
        engine.rollout_sampled(nominal, noise, seed=0, trials=1)
        engine.rollout_sampled(nominal, noise, seed=0, trials=1, controller=pd)

    def plants() -> None:  # model-error ensembles: the kernel's path with a plant per trial
        NumbaEngine(arm).rollout_sampled(nominal, noise, seed=0, trials=1,
                                         model_error=ModelUncertainty(mass=0.1))

    build = {ahead.PATH: lambda: exercise_path(arm),
             ahead.LINEAR: lambda: exercise_linear(arm, nominal),
             ahead.CROSSING: lambda: exercise_crossing(arm, nominal),
             ahead.ROLLOUT: rollouts,
             ahead.TASK: lambda: exercise_task(arm),
             ahead.PLANTS: plants}
    for name in _ORDER:
        claim, ready = groups[name] if groups is not None else (None, None)
        if claim is not None and not claim.acquire(block=False):
            continue  # the parent got there first and compiles it itself
        try:
            build[name]()
        except Exception:  # only a head start: the run compiles whatever is missing itself
            _log.debug("compile ahead failed: %s", name, exc_info=True)
        if ready is not None:
            ready.set()


def exercise_path(arm: Arm) -> None:
    """Phase 2's compiled RK4 and its dense output on a planar chain, two steps from the middle of the
    limits (:data:`dynshape.ahead.PATH`); nothing on another chain (its phase 2 is another kernel).
    The arguments have the types :mod:`dynshape.planning.phase2` passes (each other type would be
    another compile); no other kernel is called (the parent compiles those meanwhile)."""
    from dynshape.dynamics.planar import _read
    from dynshape.planning import _integrators

    # the planar chain's table as Dynamics(arm).planar_u_max holds it, without that one's check
    # against Pinocchio, which compiles four kernels the parent is compiling at the same moment
    chain = _read(arm)
    if chain is None or chain.has_gravity:
        return
    n = arm.n
    q0 = np.clip(np.zeros(n), arm.lower_limits, arm.upper_limits)
    ys, fs = np.empty((3, 2 * n)), np.empty((3, 2 * n))
    rows, _, _ = _integrators.path_rk4(chain.table, chain.tip, chain.gravity, q0, np.full(arm.m, 0.5),
                                       np.eye(arm.m)[0], 1.0, np.ones(n), 0.01, arm.lower_limits,
                                       arm.upper_limits, 1e-3, 2, ys, fs)
    grid = 1e-3 * np.arange(rows, dtype=float)
    _integrators.hermite_dense(grid, ys[:rows], fs[:rows], grid.copy(), np.empty((rows, 2 * n)))


def exercise_task(arm: Arm) -> None:
    """The task planner's projection of a configuration onto a target (:data:`dynshape.ahead.TASK`)."""
    from dynshape.planning import project_within_limits

    q0 = np.clip(np.zeros((1, arm.n)), arm.lower_limits, arm.upper_limits)
    project_within_limits(arm, q0, Dynamics(arm).position(q0)[0] + 0.01)


def exercise_linear(arm: Arm, nominal: SampledMotion) -> None:
    """The linear error prediction along ``nominal`` and the hit prediction's timing flow
    (:data:`dynshape.ahead.LINEAR`)."""
    steps = linearise_steps(arm, nominal)
    errors = predict_errors(arm, nominal, GaussianWhiteNoise.isotropic(1.0, arm.n), steps=steps)
    sample_flow(errors, len(nominal.t) // 2, np.zeros(2 * arm.n))
    rollout_from(arm, nominal, 0, np.concatenate([nominal.q[0], nominal.qd[0]]), steps)


def exercise_crossing(arm: Arm, nominal: SampledMotion) -> None:
    """The bat-ball crossing along ``nominal``, a ball just off its start, and the hit evaluator
    (:data:`dynshape.ahead.CROSSING`)."""
    q = nominal.q
    dyn = Dynamics(arm)
    geometry = bat_and_ball(arm, q[0], np.eye(arm.m)[0], target=dyn.position(q[:1])[0] + 0.01)
    view = BatView.of(dyn, geometry)
    a, d = view.track(q, np.zeros_like(q), np.zeros(1))
    view.local(q)
    view.gradients(q[:1])
    if view.bases is not None:  # the planar compiled view: the hit prediction's noise-free pass
        nominal_pass(view, q, nominal.t)
    evaluate_near(nominal.t, a, d)
    evaluate_hits_at(arm, geometry, nominal.t, q[None], dyn.position(q)[None])  # the hit evaluator
