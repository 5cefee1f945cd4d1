"""The dynamics-shaping planner's entry point: :func:`plan_hit`, and :func:`plan_from_trajectory`.

``plan_hit`` runs the three phases of the paper's section III and the braking: phase 1 finds every
solution family of hitting configurations, phase 2 traces a reference path from each one inside
the joint limits, the family whose path keeps u_max best aligned with it is chosen (DESIGN §4),
phase 3 builds the swing along that path and braking stops the arm. :func:`plan_from_trajectory`
turns any swing (the comparison trajectories too) into the same result, a
:class:`~dynshape.planning.result.HittingPlan`, so that the simulator treats every plan alike.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis import BatBall, axis_angle
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.motion import DEFAULT_CONTROL_PERIOD, SampledMotion, sample_motion
from dynshape.planning.braking import braking_motion
from dynshape.planning.ik import TargetIK, limit_violations
from dynshape.planning.phase1 import hitting_configurations
from dynshape.planning.phase2 import reference_path
from dynshape.planning.phase3 import swing_trajectory
from dynshape.planning.result import HittingPlan, PlanDetails
from dynshape.planning.robust import optimise_hit
from dynshape.planning.settings import MOVING_SPEED, PlannerSettings
from dynshape.trajectory import JointTrajectory
from dynshape.validation import as_count, as_vector

__all__ = ["MIN_HIT_SPEED", "OBJECTIVES", "plan_from_trajectory", "plan_hit"]

Array = NDArray[np.float64]
#: What :func:`plan_hit` can optimise.
OBJECTIVES = ("paper", "hit-probability")


#: Slowest hitting speed [m/s] :func:`plan_hit` accepts: the swing's duration grows as 1/speed and
#: the alignment check is undefined where the task speed is below 0.05 m/s.
MIN_HIT_SPEED = 0.1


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
    noise: object | None = None,
    geometry: BatBall | None = None,
    budget: int = 60,
) -> HittingPlan:
    """Plan the hit of ``target`` (m,) [m] with task velocity ``velocity`` (m,) [m/s].

    ``method`` is phase 1's search (``'auto'``, ``'scan'``, ``'random'`` or ``'manifold'``, with
    ``seed``; ``'auto'`` scans the reference arm's closed form and searches the self-motion
    manifold of any other arm, see :mod:`~dynshape.planning.phase1`); ``k`` is eq. (6)'s
    vector (``'auto'``, a scalar or (n,)); ``ik`` overrides the redundancy parametrisation.
    ``settings`` default :meth:`PlannerSettings.for_arm(arm) <PlannerSettings.for_arm>` (the
    paper's values on the reference arm).

    ``objective`` is ``'paper'`` (default: the paper's three phases, u_max along the path; the plan
    is named ``'shaped'``) or ``'hit-probability'``: the swing that maximises the predicted hit
    probability under ``noise`` (a :class:`~dynshape.noise.GaussianWhiteNoise`, required) at a bat
    and ball of ``geometry``'s sizes (default the paper's), within ``budget`` predictions
    (:func:`~dynshape.planning.robust.optimise_hit`; named ``'robust'``, its choice in ``robust``).

    Raises
    ------
    InvalidInputError
        Bad shapes, NaN, a zero velocity, an unknown method, settings sized for another arm.
    InfeasibleError
        A target out of reach, no hitting configuration, or a speed beyond the torque limits.
    """
    if objective not in OBJECTIVES:
        raise InvalidInputError(f"unknown objective '{objective}'; choose one of {', '.join(OBJECTIVES)}")
    if objective == "hit-probability" and noise is None:
        raise InvalidInputError("the 'hit-probability' objective needs `noise` (e.g. GaussianWhiteNoise)")
    if objective == "paper" and (noise is not None or geometry is not None):
        raise InvalidInputError("`noise` and `geometry` apply to objective='hit-probability' only")
    clock = time.perf_counter()
    settings = _settings(arm, settings)
    p_h, v = _check_request(arm, target, velocity)
    if not isinstance(seed, np.random.Generator):
        seed = as_count("seed", seed, minimum=0)
    phase1 = hitting_configurations(
        arm, p_h, v, method=method, ik=ik, eps=settings.eps, step_ratio=settings.step_ratio,
        max_iterations=settings.max_iterations, runs=settings.runs, seed=seed,
    )
    t1 = time.perf_counter()
    paths = {i: reference_path(arm, f.q, v, gain=settings.gain, damping=settings.path_damping,
                               max_distance=settings.max_distance)
             for i, f in enumerate(phase1.families) if f.within_limits}
    if not paths:
        where = "; ".join(f"family {i + 1}: {', '.join(limit_violations(arm, f.q))}"
                          for i, f in enumerate(phase1.families))
        raise InfeasibleError(
            f"every hitting configuration phase 1 found is outside the joint limits ({where})")
    align = np.array([paths[i].mean_alignment if i in paths else np.nan
                      for i in range(len(phase1.families))])
    chosen = int(np.nanargmin(align))
    t2 = time.perf_counter()
    swing = swing_trajectory(arm, paths[chosen], v, k=k, n_via=settings.n_via,
                             control_period=control_period)
    t3 = time.perf_counter()
    plan = plan_from_trajectory(arm, swing.trajectory, name="shaped", target=p_h, hit_velocity=v,
                                control_period=control_period, settings=settings)
    t4 = time.perf_counter()
    seconds = {"phase1": t1 - clock, "phase2": t2 - t1, "phase3": t3 - t2, "braking": t4 - t3,
               "total": t4 - clock}
    details = PlanDetails(phase1=phase1, family_alignment=align, chosen=chosen,
                          reference=paths[chosen], swing=swing, seconds=seconds)
    paper = _with_details(plan, details)
    if objective == "paper":
        return paper
    best, choice = optimise_hit(arm, paper, noise, geometry=geometry, budget=budget)
    robust = plan_from_trajectory(arm, best, name="robust", target=p_h, hit_velocity=v,
                                  control_period=control_period, settings=settings)
    return replace(robust, robust=choice)


def _settings(arm: Arm, settings: PlannerSettings | None) -> PlannerSettings:
    """``settings`` checked against ``arm``, or sized for it (:meth:`PlannerSettings.for_arm`)."""
    if settings is None:
        return PlannerSettings.for_arm(arm)
    if not isinstance(settings, PlannerSettings):
        raise InvalidInputError(f"`settings` must be a PlannerSettings, got {type(settings).__name__}")
    return settings.check(arm)


def _check_request(arm: Arm, target: ArrayLike, velocity: ArrayLike) -> tuple[Array, Array]:
    p_h = as_vector("target", target, arm.m)
    v = as_vector("velocity", velocity, arm.m)
    if not np.linalg.norm(v) > 0:
        raise InvalidInputError("`velocity` must be non-zero: it sets the hitting direction")
    speed = float(np.linalg.norm(v))
    if speed < MIN_HIT_SPEED:
        raise InvalidInputError(
            f"`velocity` has speed {speed:.3g} m/s; the planner needs at least {MIN_HIT_SPEED:g} m/s "
            "(slower swings take ever longer and their path alignment is undefined below 0.05 m/s)"
        )
    base, radius = arm.reach()
    dist = float(np.linalg.norm(p_h - base))
    if dist > radius:
        raise InfeasibleError(
            f"target {np.round(p_h, 4).tolist()} m is outside the workspace: it is {dist:.3f} m "
            f"from the arm's base, and the arm reaches at most {radius:.3f} m"
        )
    return p_h, v


def _with_details(plan: HittingPlan, details: PlanDetails) -> HittingPlan:
    return replace(plan, details=details)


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
    <PlannerSettings.for_arm>`) and compensates gravity (:func:`braking_motion`).
    """
    settings = _settings(arm, settings)
    p_h = as_vector("target", target, arm.m)
    v = as_vector("hit_velocity", hit_velocity, arm.m)
    steps = swing.duration / control_period
    if abs(steps - round(steps)) > 1e-6:
        raise InvalidInputError(
            f"the swing lasts {swing.duration:g} s, not a whole number of control periods "
            f"({control_period:g} s)"
        )
    nt = sample_motion(arm, swing, control_period=control_period)
    stop = braking_motion(arm, nt.q[-1], nt.qd[-1], t_start=float(nt.t[-1]),
                          damping=settings.brake_damping, speed_tol=settings.stop_speed,
                          control_period=control_period)
    q = np.vstack([nt.q[:-1], stop.q])
    qd = np.vstack([nt.qd[:-1], stop.qd])
    qdd = np.vstack([nt.qdd[:-1], stop.qdd])
    dyn = Dynamics(arm)
    nominal = SampledMotion(
        t=np.concatenate([nt.t[:-1], stop.t]), q=q, qd=qd, qdd=qdd, tau=dyn.inverse_dynamics(q, qd, qdd),
        tau_hold=np.vstack([nt.tau_hold[:-1], stop.tau_hold]), control_period=float(control_period),
    )
    hit = nt.t.size - 1
    swing_peak = np.maximum(np.abs(nt.tau).max(axis=0), np.abs(nt.tau_hold[:-1]).max(axis=0))
    vel = dyn.task_velocity(q, qd)
    moving = (np.linalg.norm(vel, axis=1) > MOVING_SPEED) & (np.arange(q.shape[0]) <= hit)
    u = dyn.u_max_along(q)
    return HittingPlan(
        name=name, joint_names=arm.joint_names, target=p_h, hit_velocity=v, t_hit=float(nominal.t[hit]),
        nominal=nominal, p=dyn.position(q), u_max=u, alignment=np.where(moving, axis_angle(u, vel), np.nan),
        peak_torque_ratio=swing_peak / arm.torque_limits, achieved_velocity=vel[hit],
    )
