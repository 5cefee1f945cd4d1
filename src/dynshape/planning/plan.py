"""The dynamics-shaping planner's entry point: :func:`plan_hit`, and :func:`plan_from_trajectory`.

``plan_hit`` runs the three phases of the paper's section III and the braking: phase 1 finds every
solution family of hitting configurations, phase 2 traces a reference path from each one inside
the joint limits, the family whose path keeps u_max best aligned with it is chosen (docs/design.md §4),
phase 3 builds the swing along that path and braking stops the arm. :func:`plan_from_trajectory`
turns any swing (the comparison trajectories too) into the same result, a
:class:`~dynshape.planning.result.HittingPlan`, so that the simulator treats every plan alike.
"""

from __future__ import annotations

import functools
import itertools
import os
import threading
import time
import weakref
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis import BatBall, axis_angle
from dynshape.analysis.bat import BatSize
from dynshape.control import Controller, as_controller
from dynshape.cpus import available_threads
from dynshape.dynamics import Dynamics, continuous_sign
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm, ModelUncertainty
from dynshape.model.model_error import as_model_error
from dynshape.motion import DEFAULT_CONTROL_PERIOD, SampledMotion, sample_motion
from dynshape.noise import NoiseModel
from dynshape.planning.arm_record import PlannedArm
from dynshape.planning.braking import _braking_motion, _from_state
from dynshape.planning.details import PlanDetails
from dynshape.planning.ik import TargetIK, limit_violations
from dynshape.planning.phase1 import _hitting_configurations
from dynshape.planning.phase2 import ReferencePath, _reference_path, _with_peak
from dynshape.planning.phase3 import _hitting_joint_velocity, _swing_trajectory
from dynshape.planning.request import MIN_HIT_SPEED, HitRequest
from dynshape.planning.result import HittingPlan
from dynshape.planning.robust import MIN_BUDGET, robust_noise
from dynshape.planning.settings import MOVING_SPEED, PlannerSettings
from dynshape.planning.task_planner import DEFAULT_KNOTS, default_budget, plan_task_swing
from dynshape.task import HitTask
from dynshape.trajectory import JointTrajectory
from dynshape.validation import as_count, as_vector

__all__ = ["MIN_HIT_SPEED", "OBJECTIVES", "PLANNERS", "plan_from_trajectory", "plan_hit", "plan_task"]

Array = NDArray[np.float64]
#: The planners :func:`plan_hit` runs (its ``objective``): the paper's, and the robust one that
#: maximises the predicted hit probability.
PLANNERS = ("paper", "robust")
#: What :func:`plan_hit` accepts as ``objective``: :data:`PLANNERS` and ``'hit-probability'``, an
#: older name of ``'robust'``.
OBJECTIVES = (*PLANNERS, "hit-probability")
_ALIASES = {"hit-probability": "robust"}


def plan_hit(
    arm: Arm,
    target: ArrayLike,
    velocity: ArrayLike,
    *,
    method: str = "auto",
    seed: int | np.random.Generator = 0,
    k: str | float | ArrayLike = "auto",
    control_period: float = DEFAULT_CONTROL_PERIOD,
    settings: PlannerSettings | None = None,
    ik: TargetIK | None = None,
    objective: str = "paper",
    noise: NoiseModel | None = None,
    bat: BatSize | None = None,
    geometry: BatBall | None = None,
    budget: int | None = None,
) -> HittingPlan:
    """Plan the hit of ``target`` (m,) [m] with task velocity ``velocity`` (m,) [m/s].

    ``method`` is phase 1's search (``'auto'``, ``'scan'``, ``'random'`` or ``'manifold'``, with
    ``seed``; ``'auto'`` scans the reference arm's closed form and searches the self-motion
    manifold of any other arm, see :mod:`~dynshape.planning.phase1`); ``k`` is eq. (6)'s
    vector (``'auto'``, a scalar or (n,)); ``ik`` overrides the redundancy parametrisation.
    ``settings`` default :meth:`PlannerSettings.for_arm(arm) <PlannerSettings.for_arm>` (the
    paper's values on the reference arm).

    ``objective`` is the planner: ``'paper'`` (default: the paper's three phases, u_max along the
    path; the plan is named ``'shaped'``) or ``'robust'`` (``'hit-probability'`` is accepted for
    it): the task planner (:func:`plan_task`) on the task of this target and velocity with
    nothing else held (it chooses the start, at least :data:`~dynshape.task.DEFAULT_MIN_RUN_UP`
    behind the hit, and the duration), under ``noise`` (a
    noise model for ``arm.n`` joints the prediction takes, required: white, signal-dependent, gain
    error or their sum, :func:`~dynshape.planning.robust.robust_noise`) at a bat and ball
    of ``bat``'s sizes (a :class:`~dynshape.analysis.bat.BatSize`, default the paper's; an older
    ``geometry``, a :class:`~dynshape.analysis.BatBall`, gives its sizes), within ``budget``
    predictions (default :func:`~dynshape.planning.task_planner.default_budget`). The paper's plan
    seeds it where the paper's planner succeeds; where it does not, the task planner plans alone.

    Everything asked is checked here, once (a :class:`~dynshape.planning.request.HitRequest`),
    before any phase runs.

    Raises
    ------
    InvalidInputError
        Bad shapes, NaN, a zero velocity, an unknown method or objective, settings sized for
        another arm, a noise that is not Gaussian white noise for the arm's joints.
    InfeasibleError
        A target out of reach, no hitting configuration, or a speed beyond the torque limits.
    """
    planner = _planner(objective)
    if geometry is not None:
        if bat is not None:
            raise InvalidInputError("give the bat's and ball's sizes once: `bat` (a BatSize), not also "
                                    "`geometry`")
        if not isinstance(geometry, BatBall):
            raise InvalidInputError(f"`geometry` must be a BatBall, got {type(geometry).__name__}")
        bat = geometry.size
    if planner == "paper" and (noise is not None or bat is not None):
        raise InvalidInputError("`noise` and `bat` (or `geometry`) apply to objective='robust' only")
    settings = _settings(arm, settings)
    request = HitRequest.for_arm(arm, target, velocity, noise=noise, bat=bat)
    model = robust_noise(request.noise, arm, control_period) if planner == "robust" else None
    if model is not None:
        budget = as_count("budget", default_budget(arm) if budget is None else budget, minimum=MIN_BUDGET)
    if not isinstance(seed, np.random.Generator):
        seed = as_count("seed", seed, minimum=0)
    if model is None:
        return _paper_plan(arm, request, method, seed, k, control_period, settings, ik)
    try:
        paper = _paper_plan(arm, request, method, seed, k, control_period, settings, ik)
    except InfeasibleError:  # a seed, not a gate (docs/design.md §8)
        paper = None
    task = HitTask.for_arm(arm, request.target, request.velocity,
                           bat=request.bat if request.bat is not None else BatSize())
    return _plan_task(arm, task, model, budget=budget, seed=seed if isinstance(seed, int) else 0,
                      control_period=control_period, settings=settings, knots=DEFAULT_KNOTS, paper=paper)


def _paper_plan(arm: Arm, request: HitRequest, method: str, seed: int | np.random.Generator,
                k: str | float | ArrayLike, control_period: float, settings: PlannerSettings,
                ik: TargetIK | None) -> HittingPlan:
    """The paper's three phases and the braking, for a request already checked."""
    clock = time.perf_counter()
    p_h, v, u_t = request.target, request.velocity, request.direction
    dyn = Dynamics(arm)  # one for every phase (each would build its own)
    phase1 = _hitting_configurations(
        arm, p_h, u_t, method=method, ik=ik, eps=settings.eps, step_ratio=settings.step_ratio,
        max_iterations=settings.max_iterations, runs=settings.runs, seed=seed, dyn=dyn,
    )
    t1 = time.perf_counter()
    paths = _reference_paths(arm, phase1.families, u_t, settings, dyn)
    if not paths:
        where = "; ".join(f"family {i + 1}: {', '.join(limit_violations(arm, f.q))}"
                          for i, f in enumerate(phase1.families))
        raise InfeasibleError(
            f"every hitting configuration phase 1 found is outside the joint limits ({where})")
    align = np.array([paths[i].mean_alignment if i in paths else np.nan
                      for i in range(len(phase1.families))])
    chosen = int(np.nanargmin(align))
    # the peak torque ratio of the chosen path only (the others are not kept)
    paths[chosen] = _with_peak(dyn, paths[chosen], u_t, settings.gain, settings.path_damping)
    t2 = time.perf_counter()
    # the swing ends at the family's configuration with eq. (6)'s velocity: the braking from there
    # needs neither the swing nor its duration (it is autonomous), so on two cores it runs on the
    # helper thread while phase 3 times the swing and the swing is sampled
    q_hit = paths[chosen].q[0]
    qd_hit, kv = _hitting_joint_velocity(arm, q_hit, v, k=k, dyn=dyn)
    brake = functools.partial(_braking_motion, damping=settings.brake_damping, speed_tol=settings.stop_speed,
                              control_period=control_period, max_time=5.0, t_start=0.0)
    ahead = (_helper_pool().submit(brake, _helper_dynamics(arm), q_hit, qd_hit)
             if available_threads() >= 2 else None)
    try:
        swing = _swing_trajectory(arm, paths[chosen], v, k=k, n_via=settings.n_via,
                                  control_period=control_period, dyn=dyn, hit=(qd_hit, kv))
    except BaseException:
        if ahead is not None:
            ahead.cancel()
        raise
    t3 = time.perf_counter()
    plan = _plan_from_swing(arm, swing.trajectory, "shaped", p_h, v, control_period, settings, dyn,
                            stop=ahead.result if ahead is not None else lambda: brake(dyn, q_hit, qd_hit))
    t4 = time.perf_counter()
    seconds = {"phase1": t1 - clock, "phase2": t2 - t1, "phase3": t3 - t2, "braking": t4 - t3,
               "total": t4 - clock}
    details = PlanDetails(phase1=phase1, family_alignment=align, chosen=chosen,
                          reference=paths[chosen], swing=swing, seconds=seconds)
    return replace(plan, details=details)


_HELPER: list = []  # [(process id, the one-thread pool)] of _reference_paths' second core
_HELPER_LOCK = threading.Lock()
#: The helper thread's own Dynamics of each arm (a Dynamics is not thread-safe), used only there.
_HELPER_DYNAMICS: weakref.WeakKeyDictionary[Arm, Dynamics] = weakref.WeakKeyDictionary()


def _helper_pool() -> ThreadPoolExecutor:
    """One worker thread, made once per process (a forked child makes its own)."""
    with _HELPER_LOCK:
        if not _HELPER or _HELPER[0][0] != os.getpid():
            pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dynshape-phase2")
            _HELPER[:] = [(os.getpid(), pool)]
        return _HELPER[0][1]


def _helper_dynamics(arm: Arm) -> Dynamics:
    """The helper thread's Dynamics of ``arm`` (made here, on the caller's thread, once per arm)."""
    with _HELPER_LOCK:
        if arm not in _HELPER_DYNAMICS:
            _HELPER_DYNAMICS[arm] = Dynamics(arm)
        return _HELPER_DYNAMICS[arm]


def _reference_paths(arm: Arm, families: tuple, u_t: Array, settings: PlannerSettings,
                     dyn: Dynamics) -> dict[int, ReferencePath]:
    """Phase 2's path of every family within the joint limits, by index; on two cores or more the
    families are shared with one helper thread (the integrators release the GIL), each family's
    path the same whichever thread traces it. The first failing family's error is raised, as in
    order. *Chosen*: two threads, the planner's own, not the Monte Carlo's pool (a plan is made
    inside no Monte Carlo); on one core, in order."""
    jobs = [i for i, f in enumerate(families) if f.within_limits]

    def trace(i: int, d: Dynamics) -> ReferencePath:
        return _reference_path(arm, families[i].q, u_t, gain=settings.gain, damping=settings.path_damping,
                               max_distance=settings.max_distance, dyn=d, peak=False)

    if len(jobs) < 2 or available_threads() < 2:
        return {i: trace(i, dyn) for i in jobs}
    helper_dyn = _helper_dynamics(arm)
    results: dict[int, tuple[bool, object]] = {}
    ticket = itertools.count()  # next() is atomic under the GIL: each family taken once

    def drain(d: Dynamics) -> None:
        while (k := next(ticket)) < len(jobs):
            try:
                results[jobs[k]] = (True, trace(jobs[k], d))
            except Exception as err:  # raised below, in the families' order
                results[jobs[k]] = (False, err)

    helper = _helper_pool().submit(drain, helper_dyn)
    drain(dyn)
    helper.result()
    out: dict[int, ReferencePath] = {}
    for i in jobs:
        ok, value = results[i]
        if not ok:
            raise value  # type: ignore[misc]
        out[i] = value  # type: ignore[assignment]
    return out


def plan_task(
    arm: Arm,
    task: HitTask,
    noise: NoiseModel,
    *,
    budget: int | None = None,
    seed: int = 0,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    settings: PlannerSettings | None = None,
    knots: int = DEFAULT_KNOTS,
    paper: HittingPlan | None = None,
    model_error: ModelUncertainty | None = None,
    controller: Controller | None = None,
) -> HittingPlan:
    """The most reliable hit of ``task`` under ``noise``: the task planner
    (:mod:`~dynshape.planning.task_planner`, docs/design.md §8).

    It maximises the predicted success (contact, and the ball within ``task.direction_tolerance``)
    over a boundary quintic plus a B-spline of ``knots`` interior knots, from the task's start
    (or its own), within the task's hit time or window, respecting the joint, velocity and torque
    limits, the run-up and the clearance, in ``budget`` predictions (default
    :func:`~dynshape.planning.task_planner.default_budget`: 250 for a planar task of a held duration,
    800 for one whose duration is free, 300 in 3-D),
    seeded by ``seed``. ``paper``,
    the paper's plan of the same target and velocity where the caller has it, seeds the search
    with its hitting configuration (and, where the task leaves the start free, its start). The plan
    is named ``'robust'``; its :attr:`~dynshape.planning.HittingPlan.robust` is the
    :class:`~dynshape.planning.details.TaskChoice`. ``model_error``: a
    :class:`~dynshape.model.ModelUncertainty`, under which the success is predicted (a plant per
    trial: its mean and spread; docs/design.md §8). ``controller``: a feedback
    :class:`~dynshape.control.Controller` the arm runs, under which the success is predicted (the
    feedforward is each candidate's own torque, the gains are given; default ``None``: open loop).

    Raises
    ------
    InvalidInputError
        A ``task`` that is no :class:`~dynshape.task.HitTask` or does not fit ``arm``, a noise that
        is not Gaussian white noise for the arm's joints, a bad budget, seed or knots.
    InfeasibleError
        A target out of reach, or no swing within the constraints.
    """
    if not isinstance(task, HitTask):
        raise InvalidInputError(f"`task` must be a dynshape.task.HitTask, got {type(task).__name__}")
    task.check(arm)
    model = robust_noise(noise, arm, control_period)
    if paper is not None and (not isinstance(paper, HittingPlan) or paper.joint_names != arm.joint_names):
        raise InvalidInputError("`paper` must be the paper's HittingPlan of this arm, or None")
    count = default_budget(arm, task) if budget is None else budget
    return _plan_task(arm, task, model, budget=as_count("budget", count, minimum=MIN_BUDGET),
                      seed=as_count("seed", seed, minimum=0), control_period=control_period,
                      settings=_settings(arm, settings), knots=as_count("knots", knots, maximum=32),
                      paper=paper, model_error=as_model_error(model_error),
                      controller=as_controller(controller, arm))


def _plan_task(arm: Arm, task: HitTask, noise: NoiseModel, *, budget: int, seed: int, control_period: float,
               settings: PlannerSettings, knots: int, paper: HittingPlan | None,
               model_error: ModelUncertainty | None = None,
               controller: Controller | None = None) -> HittingPlan:
    """:func:`plan_task` for inputs already checked."""
    seed_swing = None if paper is None else paper.nominal.window(0, paper.hit_index + 1)
    swing, choice = plan_task_swing(arm, task, noise, budget=budget, seed=seed, control_period=control_period,
                                    knots=knots, settings=settings, paper=seed_swing, model_error=model_error,
                                    controller=controller)
    plan = _plan_from_swing(arm, swing, "robust", task.target, task.velocity, control_period, settings)
    return replace(plan, robust=choice, task=task)


def _planner(objective: str) -> str:
    """The planner ``objective`` names (:data:`PLANNERS`; ``'hit-probability'`` is ``'robust'``)."""
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise InvalidInputError(f"unknown objective {objective!r}; choose one of {', '.join(PLANNERS)} "
                                "('hit-probability' is another name of 'robust')")
    return _ALIASES.get(objective, objective)


def _settings(arm: Arm, settings: PlannerSettings | None) -> PlannerSettings:
    """``settings`` checked against ``arm``, or sized for it (:meth:`PlannerSettings.for_arm`)."""
    if settings is None:
        return PlannerSettings.for_arm(arm)
    if not isinstance(settings, PlannerSettings):
        raise InvalidInputError(f"`settings` must be a PlannerSettings, got {type(settings).__name__}")
    return settings.check(arm)


def plan_from_trajectory(
    arm: Arm,
    swing: JointTrajectory,
    *,
    name: str,
    target: ArrayLike,
    hit_velocity: ArrayLike,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    settings: PlannerSettings | None = None,
) -> HittingPlan:
    """Sample ``swing`` (hit at its end), brake after it, and export it as a :class:`HittingPlan`.

    The swing's duration must be a whole number of control periods. ``target`` (m,) [m] and
    ``hit_velocity`` (m,) [m/s] are what the swing was asked to do (recorded, not enforced).
    The braking takes ``settings`` (default :meth:`PlannerSettings.for_arm(arm)
    <PlannerSettings.for_arm>`) and compensates gravity (:func:`braking_motion`). The plan records
    ``arm`` (:attr:`HittingPlan.arm`).
    """
    p_h = as_vector("target", target, arm.m)
    v = as_vector("hit_velocity", hit_velocity, arm.m)
    return _plan_from_swing(arm, swing, name, p_h, v, control_period, _settings(arm, settings))


def _plan_from_swing(arm: Arm, swing: JointTrajectory, name: str, p_h: Array, v: Array,
                     control_period: float, settings: PlannerSettings,
                     dyn: Dynamics | None = None,
                     stop: Callable[[], SampledMotion] | None = None) -> HittingPlan:
    """:func:`plan_from_trajectory` for ``p_h`` (m,), ``v`` (m,) and ``settings`` already checked;
    ``dyn`` the arm's :class:`~dynshape.dynamics.Dynamics` where the caller has one. ``stop``: the
    braking from the swing's end state (called once the swing is sampled), which the caller made from
    its own, exact end state with its clock at 0 (the paper planner's, docs/design.md §8); without it
    the braking starts from the swing's last sample."""
    steps = swing.duration / control_period
    if abs(steps - round(steps)) > 1e-6:
        raise InvalidInputError(
            f"the swing lasts {swing.duration:g} s, not a whole number of control periods "
            f"({control_period:g} s)"
        )
    dyn = Dynamics(arm) if dyn is None else dyn
    nt = sample_motion(arm, swing, control_period=control_period, dyn=dyn)
    head = nt.window(0, -1)  # the swing up to the hit (its last sample is braking's first)
    # the swing's rows of the plan's per-sample terms, while the braking (if it runs on the helper
    # thread) finishes: each row is its own evaluation, so the rows are the ones of one call on all
    early = _sample_terms(dyn, head.q, head.qd, head.qdd) if stop is not None else None
    if stop is None:
        braking = _braking_motion(dyn, nt.q[-1], nt.qd[-1], t_start=float(nt.t[-1]),
                                  damping=settings.brake_damping, speed_tol=settings.stop_speed,
                                  control_period=control_period, max_time=5.0)
    else:  # its clock from the swing's last sample (t_start + ts, as _braking_motion adds it), its
        # first sample the swing's last
        braking = stop()
        braking = replace(_from_state(dyn, braking, nt.q[-1], nt.qd[-1], settings.brake_damping),
                          t=float(nt.t[-1]) + braking.t)
    # then braking; tau is inverse dynamics throughout (braking's own is the damper torque)
    joined = SampledMotion.concatenate(head, braking)
    q, qd = joined.q, joined.qd
    if early is None:
        tau, vel, pos, raw = _sample_terms(dyn, q, qd, joined.qdd)
    else:
        late = _sample_terms(dyn, braking.q, braking.qd, braking.qdd)
        tau, vel, pos, raw = (np.concatenate([a, b]) for a, b in zip(early, late))
    nominal = replace(joined, tau=tau, control_period=float(control_period))
    hit = nt.t.size - 1
    swing_peak = np.maximum(np.abs(nt.tau).max(axis=0), np.abs(nt.tau_hold[:-1]).max(axis=0))
    moving = (np.linalg.norm(vel, axis=1) > MOVING_SPEED) & (np.arange(q.shape[0]) <= hit)
    u = continuous_sign(raw)  # Dynamics.u_max_along
    return HittingPlan(
        name=name, joint_names=arm.joint_names, target=p_h, hit_velocity=v, t_hit=float(nominal.t[hit]),
        nominal=nominal, p=pos, u_max=u, alignment=np.where(moving, axis_angle(u, vel), np.nan),
        peak_torque_ratio=swing_peak / arm.torque_limits, achieved_velocity=vel[hit], arm=PlannedArm.of(arm),
    )


def _sample_terms(dyn: Dynamics, q: Array, qd: Array, qdd: Array) -> tuple[Array, Array, Array, Array]:
    """(inverse dynamics tau, task velocity, task point, u_max in the canonical sign) at the samples
    (K, n) of a plan, each row evaluated on its own."""
    return (dyn.inverse_dynamics(q, qd, qdd), dyn.task_velocity(q, qd), dyn.position(q), dyn.u_max(q)[0])
