"""Planning for the hit itself: the swing that maximises the predicted hit probability (DESIGN §7).

The paper's planner tunes u_max's alignment, a proxy; this one optimises what decides a hit, the
predicted P_hit of :func:`~dynshape.analysis.hit_prediction.predict_hit_from_nominal` under the
user's noise model, with the Monte Carlo as the judge. A candidate swing is a quintic in joint
space from rest to the hitting state, and the decision variables are

- the hitting configuration: the redundancy parameter r on the self-motion manifold at p_h and the
  IK branch (every family phase 1 finds is a seed). For an arm searched by phase 1's manifold
  method (r >= 2 redundant joints, e.g. 3-D tasks on 6- and 7-joint arms; its families have no
  scalar parameter) the branch is the phase-1 family and r the angle of the IK's free joint (joint
  0) on a one-parameter slice of the self-motion through that family: the other joints follow by
  joint-limit-aware minimum-norm Newton steps from the family's configuration;
- the path: the start configuration ``q_h + lam (q_0 - q_h)``, with q_0 the paper plan's start
  (lam = 1: the paper's start, smaller: a shorter path);
- the swing duration T, on the control grid;
- the null-space part of the hitting joint velocity, ``qd_h = J^+ pd_h + alpha n`` (n the unit
  null-space direction, for one redundant joint; with more, the last right singular vector of J).

Constraints: the torque limits over the swing (samples and held torques), the joint limits, the
asked hitting velocity (exact by construction). The search: the seeds of every family at a grid of
durations, then a Nelder-Mead polish of (r, lam, T, alpha) from the best; every evaluation is kept
in the history. Ties (P_hit saturates near 1) are broken by the smaller lateral spread at the ball.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from dynshape.analysis.hit_prediction import HitPrediction, predict_hit_from_nominal
from dynshape.analysis.hitting import BatBall, bat_and_ball
from dynshape.dynamics import Dynamics, canonical_sign
from dynshape.errors import DynshapeError, InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion, coast_after, sample_motion
from dynshape.planning.ik import TargetIK, default_ik
from dynshape.planning.phase1 import HitFamily
from dynshape.trajectory import QuinticTrajectory
from dynshape.validation import as_count

if TYPE_CHECKING:
    from dynshape.planning.result import HittingPlan

__all__ = ["VARIABLES", "RobustChoice", "optimise_hit"]

Array = NDArray[np.float64]
#: Swing durations [s] of the global stage (the paper's own is added), and the path scales tried
#: with the paper's family (the other families: its full path only).
DURATIONS = (0.12, 0.15, 0.18, 0.22, 0.27, 0.33)
PATH_SCALES = (1.0, 0.5, 0.2)
#: The decision variables, in the order of the search vector (r, lam, T, alpha).
VARIABLES = ("configuration", "path", "timing", "null_speed")
#: The fewest predictions a robust plan may spend (``budget``).
MIN_BUDGET = 8
_LAM = (0.15, 1.5)  # bounds of the path scale
_ALPHA = 4.0  # bound of |alpha| [rad/s]
_STEPS = np.array([0.15, -0.25, -0.03, 0.8])  # first polish steps: r [rad], lam, T [s], alpha [rad/s]


@dataclass(frozen=True)
class RobustChoice:
    """What the hit-probability planner chose, and how it got there.

    Attributes
    ----------
    parameter, branch
        The hitting configuration's redundancy parameter r [rad] and IK branch (for phase 1's
        manifold search: joint 0's angle [rad] and the phase-1 family; see the module docs).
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


class _Problem:
    """Builds and scores candidate swings; remembers every evaluation."""

    def __init__(self, arm: Arm, target: Array, velocity: Array, noise: object, template: BatBall | None,
                 q_start: Array, control_period: float, ik: TargetIK, near: dict[int, Array],
                 manifold: bool = False) -> None:
        self.arm, self.target, self.velocity, self.noise = arm, target, velocity, noise
        self.template, self.q_start, self.dt, self.ik, self.near = template, q_start, control_period, ik, near
        self.manifold = manifold
        self.dyn = Dynamics(arm)
        self.history: list[list[float]] = []
        self.best: tuple[float, tuple, HitPrediction | None] = (-np.inf, (), None)

    def swing(self, r: float, branch: int, lam: float, T: float, alpha: float
              ) -> tuple[QuinticTrajectory, SampledMotion, Array, Array, Array] | None:
        """The candidate's swing, or None where it leaves the reachable set or the limits."""
        arm = self.arm
        if self.manifold:  # a slice through the phase-1 family `branch` (module docs)
            q_h = self.ik.solve(r, 0, near=self.near[branch])
        else:
            q_h = self.ik.solve(r, branch, near=self.near.get(branch))
        if not np.all(np.isfinite(q_h)) or not arm.within_limits(q_h):
            return None
        jac = self.dyn.jacobian(q_h)
        pinv = np.linalg.pinv(jac)
        null = np.eye(arm.n) - pinv @ jac
        qd_h = pinv @ self.velocity
        if arm.n > arm.m:
            n_dir = canonical_sign(np.linalg.svd(jac)[2][-1])
            qd_h = qd_h + alpha * (null @ n_dir)
        q0 = q_h + lam * (self.q_start - q_h)
        if not arm.within_limits(q0):
            return None
        steps = max(2, round(T / self.dt))
        traj = QuinticTrajectory.from_boundary(q0, q_h, steps * self.dt, qdf=qd_h)
        try:
            nominal = sample_motion(arm, traj, control_period=self.dt)
        except InvalidInputError:  # the swing leaves the joint limits
            return None
        return traj, nominal, q0, q_h, qd_h

    def score(self, x: ArrayLike, branch: int) -> float:
        """The objective to maximise at (r, lam, T, alpha): P_hit minus a tie-breaking spread term."""
        r, lam, T, alpha = (float(v) for v in x)
        lam = float(np.clip(lam, *_LAM))
        T = float(np.clip(T, 4 * self.dt, 2.0))
        alpha = float(np.clip(alpha, -_ALPHA, _ALPHA))
        built = self.swing(r, branch, lam, T, alpha)
        if built is None:
            self.history.append([r, branch, lam, T, alpha, -1.0, np.nan])
            return -1.0
        nominal, q_h = built[1], built[3]
        peak = np.maximum(np.abs(nominal.tau).max(axis=0), np.abs(nominal.tau_hold[:-1]).max(axis=0))
        over = float(np.max(peak / self.arm.torque_limits))
        if over > 1.0:
            self.history.append([r, branch, lam, T, alpha, -1.0, np.nan])
            return -over
        geo = self._geometry(q_h)
        try:
            pred = predict_hit_from_nominal(self.arm, coast_after(nominal), nominal.t.size - 1, geo,
                                            self.noise)
        except DynshapeError:
            self.history.append([r, branch, lam, T, alpha, -1.0, np.nan])
            return -1.0
        spread = float(np.hypot(pred.lateral_offset_std, pred.lateral_offset_mean))
        reach = geo.bat_width / 2 + geo.ball_radius
        value = pred.hit_probability - 1e-3 * (spread / reach if np.isfinite(spread) else 1.0)
        self.history.append([r, branch, lam, T, alpha, pred.hit_probability, spread])
        if value > self.best[0]:
            self.best = (value, (r, branch, lam, T, alpha), pred)
        return value

    def _geometry(self, q_h: Array) -> BatBall:
        t = self.template
        if t is None:
            return bat_and_ball(self.arm, q_h, self.velocity, target=self.target)
        return bat_and_ball(self.arm, q_h, self.velocity, target=self.target, ball_diameter=2 * t.ball_radius,
                            bat_width=t.bat_width, bat_thickness=t.bat_thickness)


def optimise_hit(
    arm: Arm,
    paper: HittingPlan,
    noise: object,
    *,
    geometry: BatBall | None = None,
    budget: int = 60,
    free: tuple[str, ...] = VARIABLES,
) -> tuple[QuinticTrajectory, RobustChoice]:
    """The swing that maximises the predicted P_hit of ``paper``'s task under ``noise`` (module docs).

    Parameters
    ----------
    arm
        The robot (a planar or a 3-D task).
    paper
        The paper's plan for the same target and velocity: its phase-1 families seed the search
        and its start is the path's reference.
    noise
        A :class:`~dynshape.noise.GaussianWhiteNoise` for ``arm.n`` joints.
    geometry
        Bat and ball sizes (its mounting is rebuilt for every candidate so that the bat faces the
        hitting direction at the candidate's own hitting configuration); default the paper's.
    budget
        Predictions the search may spend (the global stage takes 7 x 3 on the paper's family and
        7 on each other one; the rest polishes).
    free
        The decision variables the search may change, from :data:`VARIABLES`; the others stay at
        the paper's (its family and parameter, its start, its duration, no null-space speed), so
        that the gain of each one freed alone can be measured.

    Raises
    ------
    InfeasibleError
        If no candidate respects the limits.
    """
    details = paper.details
    if details is None:
        raise InvalidInputError("`paper` must be a shaped plan from plan_hit (it seeds the search)")
    count = as_count("budget", budget, minimum=MIN_BUDGET)
    unknown = sorted(set(free) - set(VARIABLES))
    if unknown or not free:
        raise InvalidInputError(f"`free` must name some of {', '.join(VARIABLES)}, got {list(free)}")
    ik = default_ik(arm, paper.target)
    families = [f for f in details.phase1.families if f.within_limits]
    near = {f.branch: f.q for f in families}
    chosen = details.phase1.families[details.chosen]
    manifold = not np.isfinite(chosen.parameter)  # phase 1's manifold search: no scalar parameter

    def parameter(f: HitFamily) -> float:
        return float(f.q[ik.free_joint]) if manifold else f.parameter

    if manifold:
        near[chosen.branch] = chosen.q
    prob = _Problem(arm, paper.target, paper.hit_velocity, noise, geometry, paper.q[0].copy(),
                    paper.control_period, ik, near, manifold)
    scales = PATH_SCALES if "path" in free else (1.0,)
    seeds = [(parameter(chosen), chosen.branch, scales)]
    if "configuration" in free:
        seeds += [(parameter(f), f.branch, scales[:1]) for f in families if f is not chosen]
    own = round(paper.swing_duration, 3)
    durations = sorted({*DURATIONS, own}) if "timing" in free else [own]
    best_seed, best_value = None, -np.inf
    for r, b, scales in seeds:
        for lam in scales:
            for T in durations:
                value = prob.score([r, lam, T, 0.0], b)
                if value > best_value:
                    best_seed, best_value = (r, b, lam, T), value
    if best_seed is None or (best_value <= -1.0 + 1e-12 and prob.best[2] is None):
        raise InfeasibleError("no swing to the target respects the torque and joint limits")
    r0, b0, lam0, T0 = best_seed
    left = max(0, count - len(prob.history))
    mask = np.array([name in free for name in VARIABLES])
    if left:
        x0 = np.array([r0, lam0, T0, 0.0])

        def objective(y: Array) -> float:
            x = x0.copy()
            x[mask] = y
            return -prob.score(x, b0)

        minimize(objective, x0[mask], method="Nelder-Mead",
                 options={"maxfev": left, "initial_simplex": _simplex(x0[mask], _STEPS[mask]),
                          "xatol": 1e-4, "fatol": 1e-7})
    _, (r, b, lam, T, alpha), pred = prob.best
    built = prob.swing(r, b, lam, T, alpha)
    assert built is not None and pred is not None
    traj, _, q0, q_h, qd_h = built
    choice = RobustChoice(
        parameter=r, branch=b, path_scale=lam, duration=traj.duration, null_speed=alpha, q_start=q0,
        q_hit=q_h, qd_hit=qd_h, predicted_hit_probability=pred.hit_probability,
        prediction_valid=pred.valid, history=np.array(prob.history, dtype=float),
    )
    return traj, choice


def _simplex(x0: Array, steps: Array) -> Array:
    """The first simplex of the polish: one step along each free variable."""
    return np.vstack([x0] + [x0 + steps[i] * np.eye(x0.size)[i] for i in range(x0.size)])
