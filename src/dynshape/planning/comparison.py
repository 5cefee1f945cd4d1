"""The comparison trajectories of docs/design.md §4, exported exactly like the shaped plan.

- ``fig3``: the paper's Fig. 3 quintic, q0 = (26.85, 118.0, 16.25) deg to
  q_f = (64.34, 70.35, -95.07) deg in 0.3 s, rest to rest (section II-B);
- ``baseline``: the paper's IV-B comparison, a joint-space quintic from the shaped plan's initial
  configuration to q_f ending with ``qd = J^+ ṗ_h`` (and zero acceleration), in the shaped plan's
  swing duration;
- ``hit-config-only`` (an ablation): a quintic from the same start straight to the shaped plan's
  hitting configuration and hitting joint velocity (zero final acceleration), no via points.

q_f as printed maps onto p_h only to about 1e-5 m; ``baseline`` uses q_f moved onto the shaped
plan's target by minimum-norm Newton steps (it moves by less than 0.01 deg). For an arm without the
paper's q_f, :func:`baseline_configuration` gives docs/design.md §7's: the configuration on the target nearest
the middle of the joint ranges, inside the limits. Each comparison is followed by the same braking as
the shaped plan.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.paper import FIG3_DURATION, FIG3_Q0_DEG, FIG3_QF_DEG
from dynshape.planning.ik import project_to_target
from dynshape.planning.plan import _plan_from_swing, _settings
from dynshape.planning.result import HittingPlan
from dynshape.planning.settings import PlannerSettings
from dynshape.trajectory import QuinticTrajectory

__all__ = ["COMPARISONS", "baseline_configuration", "comparison_plan", "fig3_trajectory"]

#: Names accepted by :func:`comparison_plan`.
COMPARISONS = ("fig3", "baseline", "hit-config-only")


def baseline_configuration(arm: Arm, target: ArrayLike, *, seeds: ArrayLike | None = None) -> np.ndarray:
    """docs/design.md §7's baseline end for an arm without the paper's q_f: the configuration (n,) [rad] on
    ``target`` (m,) [m] nearest (Euclidean, in joint space) the middle of the joint ranges (0 for an
    unbounded joint), inside the joint limits.

    SLSQP minimises ``|q - middle|^2`` with the task equality constraint and the limits as bounds,
    started at the middle and at each of ``seeds`` (k, n) [rad] (e.g. the shaped hitting
    configuration); the nearest converged solution is returned.

    Raises ``InfeasibleError`` when no start converges onto the target.
    """
    from scipy.optimize import minimize

    dyn = Dynamics(arm)
    p = np.asarray(target, dtype=float)
    lo, hi, middle = arm.lower_limits, arm.upper_limits, arm.range_middle
    bounds = [(a if np.isfinite(a) else None, b if np.isfinite(b) else None) for a, b in zip(lo, hi)]
    starts = [middle] + ([] if seeds is None else [arm.check_q(s, "seed") for s in np.atleast_2d(seeds)])
    best: np.ndarray | None = None
    for q0 in starts:
        res = minimize(
            lambda q: 0.5 * float(np.sum((q - middle) ** 2)), q0, jac=lambda q: q - middle,
            bounds=bounds, method="SLSQP", options={"maxiter": 200, "ftol": 1e-14},
            constraints=[{"type": "eq", "fun": lambda q: dyn.position(q) - p, "jac": dyn.jacobian}],
        )
        q = np.clip(res.x, lo, hi)
        if np.linalg.norm(dyn.position(q) - p) > 1e-6:
            continue
        try:
            q = project_to_target(arm, q, p)
        except InvalidInputError:
            continue
        nearer = best is None or np.sum((q - middle) ** 2) < np.sum((best - middle) ** 2)
        if arm.within_limits(q) and nearer:
            best = q
    if best is None:
        raise InfeasibleError(f"no configuration inside the joint limits puts the task point on "
                              f"{np.round(p, 4).tolist()} m (the baseline's end)")
    return best


def fig3_trajectory(
    *, q0: ArrayLike | None = None, qf: ArrayLike | None = None, duration: float = FIG3_DURATION
) -> QuinticTrajectory:
    """The Fig. 3 rest-to-rest quintic; ``q0``, ``qf`` (n,) [rad] default to the paper's."""
    a = np.deg2rad(FIG3_Q0_DEG) if q0 is None else np.asarray(q0, float)
    b = np.deg2rad(FIG3_QF_DEG) if qf is None else np.asarray(qf, float)
    return QuinticTrajectory.from_boundary(a, b, duration)


def comparison_plan(
    arm: Arm,
    name: str,
    shaped: HittingPlan,
    *,
    q_final: ArrayLike | None = None,
    settings: PlannerSettings | None = None,
) -> HittingPlan:
    """The comparison ``name`` (one of :data:`COMPARISONS`) for the shaped plan ``shaped``.

    ``q_final`` (n,) [rad] replaces the paper's q_f for ``fig3`` and ``baseline`` (other arms).
    ``settings`` (the braking's) default ``PlannerSettings.for_arm(arm)``.
    """
    if name not in COMPARISONS:
        raise InvalidInputError(f"unknown comparison '{name}'; choose one of {', '.join(COMPARISONS)}")
    if not isinstance(shaped, HittingPlan) or tuple(shaped.joint_names) != arm.joint_names:
        raise InvalidInputError("`shaped` must be a HittingPlan for the arm's joints "
                                f"({', '.join(arm.joint_names)})")
    settings = _settings(arm, settings)
    dt = shaped.control_period
    qf = np.deg2rad(FIG3_QF_DEG) if q_final is None else arm.check_q(q_final, "q_final")
    if qf.size != arm.n and name != "hit-config-only":
        raise InvalidInputError(f"the paper's q_f has 3 joints, the arm has {arm.n}: give `q_final` "
                                "(e.g. baseline_configuration(arm, target))")
    if name == "fig3":
        traj = fig3_trajectory(qf=qf)
        return _plan_from_swing(arm, traj, name, arm.position(qf), np.zeros(arm.m), dt, settings)
    start, duration = shaped.q[0], shaped.swing_duration
    if name == "baseline":
        end = project_to_target(arm, qf, shaped.target)
        qd_end = np.linalg.pinv(arm.jacobian(end)) @ shaped.hit_velocity
    else:
        end, qd_end = shaped.q[shaped.hit_index], shaped.qd[shaped.hit_index]
    traj = QuinticTrajectory.from_boundary(start, end, duration, qdf=qd_end)
    # the shaped plan's target and velocity were checked when it was planned (or read)
    return _plan_from_swing(arm, traj, name, shaped.target, shaped.hit_velocity, dt, settings)
