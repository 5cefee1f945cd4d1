"""Where the task planner starts (:mod:`~dynshape.planning.task_planner`): its seeds.

Hitting configurations (the paper plan's, phase 1's families, the IK solutions nearest a fixed
start, the most manipulable of a seeded limit-respecting spread, the rest of it), starts, the
velocity-limit-weighted hitting velocity, a kinematic screen where no seed keeps the limits, and the
paper's own swing fitted by the quintic and the B-spline (docs/design.md §8). Seeds, never gates.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion
from dynshape.planning.ik import project_within_limits
from dynshape.planning.phase1 import _hitting_configurations
from dynshape.planning.settings import PlannerSettings
from dynshape.planning.swing import DEGREE, ShapedSwing, swing_knots
from dynshape.task import HitTask

__all__ = ["IK_SPREAD", "LIMIT_MARGIN", "MAX_Q_SEEDS", "fitted_seed", "hit_seeds", "screened_seeds",
           "start_seed", "within_velocity_limits"]

Array = NDArray[np.float64]
#: Every sample stays this far [rad] inside the joint limits.
LIMIT_MARGIN = float(np.deg2rad(1.0))
#: Random configurations projected onto the target for the IK seeds.
IK_SPREAD = 48
#: Distinct hitting configurations seeded (besides those nearest a fixed start).
MAX_Q_SEEDS = 6
#: Durations of the kinematic screen (:func:`screened_seeds`).
SCREEN_DURATIONS = 8


def hit_seeds(arm: Arm, task: HitTask, settings: PlannerSettings, seed: int,
               extra: list[Array], *, limit: int = MAX_Q_SEEDS) -> list[Array]:
    """Hitting configurations to start from: ``extra`` (e.g. the paper plan's), phase 1's families
    when it succeeds, where the task fixes the start the IK solutions nearest it (from the start and
    from seeded steps around it; always kept, beyond ``limit``), the IK solution of the largest
    directional velocity manipulability |J^T u_t| from a seeded spread over the joint ranges, and
    the rest of that spread; ``limit`` distinct ones at most besides the start's."""
    found = [q for q in extra]
    reserved: list[Array] = []  # the IK solutions nearest a fixed start: kept beyond ``limit``
    rng = np.random.default_rng(seed)
    try:
        phase1 = _hitting_configurations(arm, task.target, task.direction, eps=settings.eps,
                                         step_ratio=settings.step_ratio,
                                         max_iterations=settings.max_iterations, runs=settings.runs,
                                         seed=seed)
        found += [f.q for f in phase1.families if f.within_limits]
    except (InfeasibleError, InvalidInputError):
        pass  # a seed, not a gate: the paper's phase 1 fails most tasks on 3-D arms
    if task.fixes_start:
        steps = np.repeat([0.0, 0.3, 0.8], IK_SPREAD // 3 + 1)[:IK_SPREAD, None]
        around = np.clip(task.start + steps * rng.normal(size=(IK_SPREAD, arm.n)), arm.lower_limits,
                         arm.upper_limits)
        near, ok = project_within_limits(arm, around, task.target)
        near = near[ok]
        reserved = list(near[np.argsort(np.abs(near - task.start).max(axis=1))][:3])
        found += reserved
    lo = np.where(np.isfinite(arm.lower_limits), arm.lower_limits, -np.pi)
    hi = np.where(np.isfinite(arm.upper_limits), arm.upper_limits, np.pi)
    spread = rng.uniform(lo, hi, size=(IK_SPREAD, arm.n))
    q, ok = project_within_limits(arm, spread, task.target)
    ik = q[ok]
    dyn = Dynamics(arm)
    if ik.size:
        gain = np.array([np.linalg.norm(dyn.jacobian(qi).T @ task.direction) for qi in ik])
        order = np.argsort(-gain)
        found.append(ik[order[0]])  # the most manipulable
        found += list(ik[order[1:]])
    distinct: list[Array] = []
    for qi in found:
        if arm.within_limits(qi) and all(np.max(np.abs(qi - d)) > 0.3 for d in distinct):
            distinct.append(np.asarray(qi, float))
        if len(distinct) >= limit:
            break
    for qi in reserved:  # a 7-joint arm's eight phase-1 families must not crowd out the start's own
        if arm.within_limits(qi) and all(np.max(np.abs(qi - d)) > 0.3 for d in distinct):
            distinct.append(np.asarray(qi, float))
    return distinct


def screened_seeds(arm: Arm, task: HitTask, prob: object, settings: PlannerSettings, seed: int,
                    bounds: tuple[float, float]) -> list[dict]:
    """Where no seed's plain swing keeps the joint and velocity limits and the run-up: up to
    :data:`MAX_Q_SEEDS` seeds that do, from every distinct IK solution of the seeded spread
    (:func:`hit_seeds` unlimited) at :data:`SCREEN_DURATIONS` durations in ``bounds``, each at its
    shortest passing duration (a check of the kinematics only: no prediction is spent)."""
    grid = [bounds[0]] if bounds[0] == bounds[1] else list(np.geomspace(bounds[0], bounds[1],
                                                                        SCREEN_DURATIONS))
    out: list[dict] = []
    for q_h in hit_seeds(arm, task, settings, seed, [], limit=4 * IK_SPREAD):
        init = within_velocity_limits(arm, q_h, task.velocity)
        for T in grid:
            candidate = {"q_hit": q_h, "start": start_seed(arm, task, q_h, T, None), "duration": float(T),
                         **({"init": init} if init else {})}
            if prob.timed(float(T)).plain_ok(candidate):
                out.append(candidate)
                break
        if len(out) >= MAX_Q_SEEDS:
            break
    return out


def within_velocity_limits(arm: Arm, q_h: Array, velocity: Array) -> dict[str, Array]:
    """Where the minimum-norm hitting velocity ``J^+ v`` at ``q_h`` breaks a joint velocity limit, the
    null-space part that turns it into the velocity-limit-weighted one (``W J^T (J W J^T)^-1 v``,
    W = diag(limits^2): each joint moves in proportion to what its motor may) as the seed's
    ``null``; else nothing."""
    jac = Dynamics(arm).jacobian(q_h)
    plain = np.linalg.pinv(jac) @ velocity
    if np.all(np.abs(plain) <= arm.velocity_limits):
        return {}
    weight = np.where(np.isfinite(arm.velocity_limits), arm.velocity_limits, 1e3) ** 2
    weighted = weight * (jac.T @ np.linalg.solve((jac * weight) @ jac.T, velocity))
    return {"null": weighted - plain}


def start_seed(arm: Arm, task: HitTask, q_h: Array, T: float, paper_start: Array | None) -> Array:
    """Where a swing of duration ``T`` to ``q_h`` may start: the task's start where it fixes one,
    else the paper plan's start when given (with the paper's hitting configuration), else a run-up
    behind the hit (the joint motion that would bring the
    task point to the hit at constant velocity in ``T / 2``), inside the limits."""
    if task.fixes_start:
        return task.start
    if paper_start is not None:
        return paper_start
    dyn = Dynamics(arm)
    back = np.linalg.pinv(dyn.jacobian(q_h)) @ task.velocity * (T / 2)
    return np.clip(q_h - back, arm.lower_limits + LIMIT_MARGIN, arm.upper_limits - LIMIT_MARGIN)


def fitted_seed(arm: Arm, task: HitTask, paper: SampledMotion, bounds: tuple[float, float],
                 knots: int) -> dict | None:
    """The paper plan's swing as a seed: its start, hitting state and duration, the null-space part
    of its hitting velocity, and the B-spline that fits the rest of it (least squares on its
    samples); ``None`` where the task does not allow its start or duration."""
    T = float(paper.t[-1] - paper.t[0])
    if task.fixes_start and not (np.allclose(task.start, paper.q[0], atol=1e-9)
                                 and np.allclose(task.start_velocity, paper.qd[0], atol=1e-9)):
        return None
    if not bounds[0] - 1e-9 <= T <= bounds[1] + 1e-9:
        return None
    t = paper.t - paper.t[0]
    base = ShapedSwing.from_quintic(paper.q[0], paper.qd[0], paper.q[-1], paper.qd[-1], paper.qdd[-1], T,
                                    knots)
    rest = paper.q - base.evaluate(t).q
    design = BSpline.design_matrix(np.clip(t / T, 0.0, 1.0), swing_knots(knots), DEGREE).toarray()
    design = design[:, 3:-3]  # the free coefficients: the first and last three are zero
    shape = np.linalg.lstsq(design, rest, rcond=None)[0]
    jac = Dynamics(arm).jacobian(paper.q[-1])
    null = paper.qd[-1] - np.linalg.pinv(jac) @ task.velocity
    return {"q_hit": paper.q[-1], "start": paper.q[0], "duration": T,
            "init": {"null": null, "qdd_hit": paper.qdd[-1], "shape": shape.ravel()}}
