"""A loaded plan's stored motion checked against itself (:meth:`~dynshape.planning.plan_file.PlanFile.load`;
docs/guide/errors.md "Plan files"; issue 26): an edited or damaged file is refused naming the check.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dynshape.errors import InvalidInputError

__all__ = ["LOAD_TOLERANCES", "check_consistent"]


#: Tolerances of :func:`check_consistent` (issue 26). Every plan the planners write passes them by
#: orders of magnitude (measured: a hit within 1e-15 m, torques within 1e-13 N m, the trapezoid rule
#: within 1/10 of its bound); an edited file fails them.
LOAD_TOLERANCES = {
    # [m] the tip at t_hit vs the stored target: loose, as a plan kept with --allow-failed-checks
    # may miss by more than verify's 0.1 mm
    "hit_position": 1e-2,
    "task_points": 1e-6,  # [m] the stored task points p vs the tip at the stored q
    "hit_velocity": 1e-6,  # relative: the stored achieved velocity vs J(q) qd at t_hit
    "torques": 1e-6,  # times the largest torque limit [N m]: stored tau vs inverse dynamics of q, qd, qdd
}


def check_consistent(plan: Any, src: Path | str) -> None:
    """Raise :class:`InvalidInputError` naming the first check a loaded plan's stored motion fails
    against itself (docs/guide/errors.md "Plan files"): ``q`` against ``qd`` and ``qdd`` (the
    trapezoid rule, within ``h^2 max|qdd|`` per period), and, with the arm the plan records, the
    tip at ``t_hit`` against ``target``, ``p`` against the tip at ``q``, ``achieved_velocity``
    against ``J(q) qd`` at the hit, ``tau`` against the inverse dynamics of ``q, qd, qdd``
    (:data:`LOAD_TOLERANCES`). A plan that records no arm gets the first check only."""
    tol = LOAD_TOLERANCES
    bad = f"'{src}' is not a consistent plan"
    edited = "the file was edited or damaged"
    n = plan.nominal
    h = float(n.control_period)
    step = np.abs(np.diff(n.q, axis=0) - 0.5 * h * (n.qd[1:] + n.qd[:-1]))
    bound = h * h * float(np.max(np.abs(n.qdd))) + 1e-9
    if float(step.max()) > bound:
        k = int(np.unravel_index(int(np.argmax(step)), step.shape)[0])
        raise InvalidInputError(f"{bad}: `q` disagrees with its velocities `qd` at t = {n.t[k]:g} s (a step "
                                f"off by {float(step.max()):.3g} rad, at most {bound:.3g} allowed); {edited}")
    if plan.arm is None:
        return
    try:
        arm = plan.arm.build()
    except Exception:  # a record that no longer builds is reported where the arm is used
        return
    if arm.joint_names != tuple(plan.joint_names) or arm.m != plan.target.size:
        raise InvalidInputError(f"{bad}: its arm record has joints "
                                f"{list(arm.joint_names)} and {arm.m} task axes, its motion joints "
                                f"{list(plan.joint_names)} and {plan.target.size}")
    k = int(plan.hit_index)
    miss = float(np.linalg.norm(arm.position(n.q[k]) - plan.target))
    if not miss <= tol["hit_position"]:
        raise InvalidInputError(f"{bad}: the tip at t_hit is {miss:.3g} m from the stored `target` (at most "
                                f"{tol['hit_position']:g} m allowed); {edited}")
    points = float(np.max(np.linalg.norm(np.array([arm.position(q) for q in n.q]) - plan.p, axis=1)))
    if not points <= tol["task_points"]:
        raise InvalidInputError(f"{bad}: the stored task points `p` are up to {points:.3g} m from the tip at "
                                f"`q` (at most {tol['task_points']:g} m allowed); {edited}")
    v = arm.jacobian(n.q[k]) @ n.qd[k]
    v_err = float(np.linalg.norm(v - plan.achieved_velocity)) / max(float(np.linalg.norm(v)), 1e-3)
    if not v_err <= tol["hit_velocity"]:
        raise InvalidInputError(f"{bad}: the stored `achieved_velocity` is off J(q) qd at t_hit by "
                                f"{v_err:.3g} (relative; at most {tol['hit_velocity']:g}); {edited}")
    limit = tol["torques"] * max(1.0, float(np.max(arm.torque_limits)))
    off = float(np.max(np.abs(arm.inverse_dynamics_batch(n.q, n.qd, n.qdd) - n.tau)))
    if not off <= limit:
        raise InvalidInputError(f"{bad}: the stored torques `tau` are off the inverse dynamics of its motion "
                                f"by {off:.3g} N m (at most {limit:.3g} N m allowed); {edited}")
