"""What the planners record besides the motion: :class:`PlanDetails` (phases 1-3) and
:class:`RobustChoice` (the robust planner's choice).

Plain frozen values, read by the plan (:mod:`~dynshape.planning.result`) and its file codec
(:mod:`~dynshape.planning.plan_file`); built by :func:`~dynshape.planning.plan.plan_hit` and
:func:`~dynshape.planning.robust.optimise_hit`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError
from dynshape.planning.phase1 import Phase1Result
from dynshape.planning.phase2 import ReferencePath
from dynshape.planning.phase3 import SwingTrajectory

__all__ = ["PlanDetails", "RobustChoice", "TaskChoice"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlanDetails:
    """What phases 1-3 produced, for inspection and the paper's figures 5 and 6.

    ``family_alignment`` (F,) mean angle [rad] between u_max and the phase-2 path of each
    family (NaN outside the joint limits); ``chosen`` the index of the family used; ``seconds``
    wall time per stage (``phase1``, ``phase2``, ``phase3``, ``braking``, ``total``).
    """

    phase1: Phase1Result
    family_alignment: Array
    chosen: int
    reference: ReferencePath
    swing: SwingTrajectory
    seconds: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.family_alignment.shape != (len(self.phase1.families),):
            raise InvalidInputError("`family_alignment` needs one value per phase-1 family")


@dataclass(frozen=True)
class RobustChoice:
    """What the robust planner chose, and how it got there.

    Attributes
    ----------
    parameter, branch
        The hitting configuration's redundancy parameter r [rad] and IK branch (for phase 1's
        manifold search: joint 0's angle [rad] and the phase-1 family; see
        :mod:`~dynshape.planning.robust`).
    path_scale
        lam: the start is ``q_h + lam (q_0 - q_h)`` with q_0 the paper plan's start.
    duration
        Swing duration T [s].
    null_speed
        alpha [rad/s], the null-space part of the hitting joint velocity.
    q_start, q_hit, qd_hit
        The swing's boundary: start (at rest), hitting configuration and joint velocity (n,) each.
    predicted_hit_probability
        The objective at the choice.
    prediction_valid
        The prediction's verdict there.
    history
        Every evaluation (E, 7): r, branch, lam, T, alpha, P_hit (-1 infeasible), lateral std [m].
    """

    parameter: float
    branch: int
    path_scale: float
    duration: float
    null_speed: float
    q_start: Array
    q_hit: Array
    qd_hit: Array
    predicted_hit_probability: float
    prediction_valid: bool
    history: Array


@dataclass(frozen=True)
class TaskChoice:
    """What the task planner chose (:mod:`~dynshape.planning.task_planner`), and how it got there.

    Attributes
    ----------
    q_start, qd_start
        The swing's start state (n,) [rad], [rad/s]: the task's, or the planner's choice.
    q_hit, qd_hit, qdd_hit
        The hitting state (n,) [rad], [rad/s], [rad/s^2].
    shape
        The B-spline perturbation's coefficients (knots, n) [rad]
        (:class:`~dynshape.planning.swing.ShapedSwing`).
    duration
        Swing duration T [s], the hit time.
    run_up
        The task point's path length from the start to the hit [m].
    predicted_contact, predicted_direction, predicted_success
        P(contact), P(ball within the tolerance | contact), P(contact and within), predicted.
    prediction_valid
        The prediction's verdict there.
    duration_curve
        (D, 2): duration [s] and the best predicted success the search found there.
    history
        Every evaluation (E, 8): T [s], run-up [m], P(contact), P(direction), P(success), the
        constraint violation (0: feasible), prediction valid (0/1), objective.
    seconds
        Wall time of the search [s].
    """

    q_start: Array
    qd_start: Array
    q_hit: Array
    qd_hit: Array
    qdd_hit: Array
    shape: Array
    duration: float
    run_up: float
    predicted_contact: float
    predicted_direction: float
    predicted_success: float
    prediction_valid: bool
    duration_curve: Array
    history: Array
    seconds: float = float("nan")

    @property
    def predicted_hit_probability(self) -> float:
        """P(contact), under the robust planner's older name."""
        return self.predicted_contact

    @property
    def knots(self) -> int:
        """Interior knots of the swing's B-spline."""
        return int(self.shape.shape[0])
