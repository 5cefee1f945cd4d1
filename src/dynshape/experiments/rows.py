"""What one row of a study or a map reports: a plan judged by the Monte Carlo, or why there is none.

Each planner's (or comparison's) row is independent (docs/design.md §8 "Rows"): it holds a hit rate
only when its plan was made **and** keeps the arm's limits; otherwise it holds one line saying why
not — the planner's own error, the plan it depends on being infeasible, or the measured excess of a
limit (:func:`limit_breaches`).

The limit rule (:func:`limit_breaches`), checked on the plan's nominal motion from its first sample
through the end of braking, against the arm it is judged on:

- **torque**: ``|tau|`` and the held ``tau_hold`` over the swing (the samples before the hit, as
  :func:`~dynshape.planning.verify.verify_plan` checks them; braking's damper is saturated at the
  limits by construction) at most the URDF ``effort`` times ``1 + 1e-9``;
- **joint velocity**: ``|qd|`` at every sample at most the URDF ``velocity`` times ``1 + 1e-9``
  (a joint whose URDF gives no positive, finite velocity has none to break);
- **joint limits**: ``q`` at every sample within ``[lower, upper]`` widened by 1e-9 rad.

The tolerances are those of :data:`~dynshape.planning.verify.DEFAULT_TOLERANCES` (rounding only):
a plan over a limit by any measurable amount is infeasible. The reason names the worst joint of
each kind, e.g. ``"torque 8.85x the limit on shoulder_lift_joint"``.
"""

from __future__ import annotations

import numpy as np

from dynshape.analysis.hitting import HitOutcome
from dynshape.experiments.experiment import outcome_stats
from dynshape.model import Arm
from dynshape.planning import HittingPlan

__all__ = [
    "JOINT_TOLERANCE",
    "RATIO_TOLERANCE",
    "breach_reason",
    "depends_on_paper",
    "limit_breaches",
    "row_stats",
]

#: Relative excess over a torque or velocity limit that still counts as within it (rounding).
RATIO_TOLERANCE = 1e-9
#: Excess [rad] beyond a joint limit that still counts as within it (rounding).
JOINT_TOLERANCE = 1e-9


def limit_breaches(arm: Arm, plan: HittingPlan) -> tuple[str, ...]:
    """Every limit ``plan`` breaks on ``arm`` (module docs), one phrase per kind with its worst joint
    and the measured excess; empty when the plan keeps every limit."""
    names = arm.joint_names
    out: list[str] = []
    h = plan.hit_index
    swing_tau = np.abs(np.vstack([plan.tau[:h], plan.tau_hold[:h]])) if h > 0 else np.zeros((1, arm.n))
    torque = swing_tau.max(axis=0) / arm.torque_limits
    j = int(np.argmax(torque))
    if torque[j] > 1.0 + RATIO_TOLERANCE:
        out.append(f"torque {torque[j]:.3g}x the limit on {names[j]} "
                   f"({swing_tau.max(axis=0)[j]:.4g} N m, limit {arm.torque_limits[j]:.4g})")
    limits = arm.velocity_limits
    given = np.isfinite(limits) & (limits > 0)
    if given.any():
        peak = np.abs(plan.qd).max(axis=0)
        ratio = np.where(given, peak / np.where(given, limits, 1.0), 0.0)
        j = int(np.argmax(ratio))
        if ratio[j] > 1.0 + RATIO_TOLERANCE:
            out.append(f"joint velocity {ratio[j]:.3g}x the limit on {names[j]} "
                       f"({peak[j]:.4g} rad/s, limit {limits[j]:.4g})")
    over = np.maximum(plan.q - arm.upper_limits, arm.lower_limits - plan.q).max(axis=0)
    j = int(np.argmax(over))
    if over[j] > JOINT_TOLERANCE:
        lo, hi = np.rad2deg(arm.lower_limits[j]), np.rad2deg(arm.upper_limits[j])
        out.append(f"joint limit: {names[j]} {np.rad2deg(over[j]):.3g} deg beyond [{lo:.4g}, {hi:.4g}] deg")
    return tuple(out)


def breach_reason(arm: Arm, plan: HittingPlan) -> str | None:
    """The row's reason when ``plan`` breaks a limit on ``arm`` (its :func:`limit_breaches` joined
    by ``"; "``), ``None`` when it keeps them all."""
    found = limit_breaches(arm, plan)
    return "; ".join(found) if found else None


def depends_on_paper(name: str) -> str:
    """The reason of a comparison ``name`` built from the paper's plan when that plan is infeasible
    (the paper's own row says why)."""
    built = {"baseline": "from the paper plan's start and swing duration",
             "hit-config-only": "to the paper plan's hitting state, from its start",
             }.get(name, "from the paper plan")
    return f"built {built}, and the paper plan is infeasible"


def row_stats(outcome: HitOutcome, tolerance: float) -> dict[str, object]:
    """:func:`~dynshape.experiments.experiment.outcome_stats` of a row's trials, with success judged
    at ``tolerance`` [rad] (contact and the ball within it; ``"success_rate"``)."""
    return outcome_stats(outcome, tolerance=tolerance)
