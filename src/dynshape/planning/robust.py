"""The robust planner: the swing that maximises the predicted hit probability (docs/design.md §7).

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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from dynshape.analysis import HitPrediction, predict_hit_from_nominal
from dynshape.analysis.bat import BatBall, BatSize, plan_bat
from dynshape.dynamics import Dynamics, canonical_sign
from dynshape.errors import InfeasibleError, InvalidInputError, SimulationError
from dynshape.model import Arm
from dynshape.motion import SampledMotion, coast_after, sample_motion
from dynshape.noise import GaussianWhiteNoise, NoiseModel, SignalDependentNoise, as_noise, noise_parts
from dynshape.planning.details import RobustChoice
from dynshape.planning.ik import TargetIK, default_ik
from dynshape.planning.phase1 import HitFamily
from dynshape.planning.result import HittingPlan
from dynshape.trajectory import QuinticTrajectory
from dynshape.validation import as_count

__all__ = ["MIN_BUDGET", "VARIABLES", "RobustChoice", "optimise_hit", "robust_noise"]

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


class _Problem:
    """Builds and scores candidate swings; remembers every evaluation."""

    def __init__(self, arm: Arm, target: Array, velocity: Array, noise: NoiseModel,
                 bat: BatSize | None, q_start: Array, control_period: float, ik: TargetIK,
                 near: dict[int, Array], manifold: bool = False) -> None:
        self.arm, self.target, self.velocity, self.noise = arm, target, velocity, noise
        self.bat, self.q_start, self.dt, self.ik, self.near = bat, q_start, control_period, ik, near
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
        try:  # the inputs were checked at the door: what fails here is this candidate's
            pred = predict_hit_from_nominal(self.arm, coast_after(nominal), nominal.t.size - 1, geo,
                                            self.noise)
        except (InfeasibleError, SimulationError):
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
        return plan_bat(self.arm, q_h, self.velocity, self.target, self.bat)


def robust_noise(noise: object, arm: Arm, control_period: float) -> NoiseModel:
    """``noise`` checked for the robust planner on ``arm``: a noise model the linear prediction takes
    (:class:`~dynshape.noise.GaussianWhiteNoise`, :class:`~dynshape.noise.SignalDependentNoise`,
    :class:`~dynshape.noise.GainError` or a :class:`~dynshape.noise.NoiseSum` of them) for ``arm.n``
    joints, not zero on every joint, whose sample period, where longer than ``control_period`` [s],
    is a whole number of control periods.

    Raises
    ------
    InvalidInputError
        Naming ``noise``, what is wrong and what is allowed.
    """
    if noise is None:
        raise InvalidInputError("the robust planner (objective='robust') needs `noise`, a "
                                f"GaussianWhiteNoise for the arm's {arm.n} joints")
    model = as_noise(noise, arm.n)  # type: ignore[arg-type]
    stream, spread = noise_parts(model)
    if stream is not None and not isinstance(stream, (GaussianWhiteNoise, SignalDependentNoise)):
        raise InvalidInputError(f"`noise` must be a GaussianWhiteNoise, SignalDependentNoise, GainError or a "
                                f"NoiseSum of them for the robust planner (its prediction is linear in "
                                f"Gaussian noise), got {type(stream).__name__}")
    if not _noisy(stream, spread):
        raise InvalidInputError("`noise` has zero variance on every joint: every swing then hits or "
                                "misses for sure, so there is nothing to optimise; give a variance > 0 "
                                "N^2 m^2 on some joint, or plan with objective='paper'")
    period = getattr(stream, "period", None)
    ratio = 0.0 if period is None else period / control_period
    if ratio > 1.0 + 1e-9 and abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise InvalidInputError(f"`noise` has sample period {period:g} s; longer than the control "
                                f"period ({control_period:g} s) it must be a whole number of them")
    return model


def _noisy(stream: NoiseModel | None, spread: Array | None) -> bool:
    """Whether a checked model moves the arm at all (some variance, k or gain spread > 0)."""
    if spread is not None and np.any(spread > 0):
        return True
    if isinstance(stream, GaussianWhiteNoise):
        return bool(np.any(stream.variance > 0))
    if isinstance(stream, SignalDependentNoise):
        return bool(np.any(stream.floor_variance > 0) or np.any(stream.k > 0))
    return False


def optimise_hit(
    arm: Arm,
    paper: HittingPlan,
    noise: NoiseModel,
    *,
    bat: BatSize | None = None,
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
        The noise model for ``arm.n`` joints (:func:`robust_noise` says which ones).
    bat
        The bat's and ball's sizes (:class:`~dynshape.analysis.bat.BatSize`; the bat is mounted for
        every candidate so that it faces the hitting direction at the candidate's own hitting
        configuration); default the paper's.
    geometry
        Older form of ``bat``: a :class:`~dynshape.analysis.BatBall` whose sizes are taken.
    budget
        Predictions the search may spend (the global stage takes 7 x 3 on the paper's family and
        7 on each other one; the rest polishes).
    free
        The decision variables the search may change, from :data:`VARIABLES`; the others stay at
        the paper's (its family and parameter, its start, its duration, no null-space speed), so
        that the gain of each one freed alone can be measured.

    Raises
    ------
    InvalidInputError
        A ``noise`` the prediction cannot take for ``arm.n`` joints (:func:`robust_noise`), a
        ``paper`` that is no shaped plan for ``arm``, a bad ``budget`` or ``free``.
    InfeasibleError
        If no candidate respects the limits.
    """
    if not isinstance(paper, HittingPlan) or paper.details is None:
        raise InvalidInputError("`paper` must be a shaped plan from plan_hit (it seeds the search)")
    if tuple(paper.joint_names) != arm.joint_names:
        raise InvalidInputError(f"`paper` is a plan for joints {list(paper.joint_names)}, the arm has "
                                f"{list(arm.joint_names)}")
    model = robust_noise(noise, arm, paper.control_period)
    if geometry is not None:
        if bat is not None:
            raise InvalidInputError("give the bat's and ball's sizes once: `bat`, not also `geometry`")
        if not isinstance(geometry, BatBall):
            raise InvalidInputError(f"`geometry` must be a BatBall, got {type(geometry).__name__}")
        bat = geometry.size
    if bat is not None and not isinstance(bat, BatSize):
        raise InvalidInputError(f"`bat` must be a BatSize or None, got {type(bat).__name__}")
    count = as_count("budget", budget, minimum=MIN_BUDGET)
    return _optimise_hit(arm, paper, model, bat, count, free)


def _optimise_hit(arm: Arm, paper: HittingPlan, noise: NoiseModel, bat: BatSize | None, count: int,
                  free: tuple[str, ...] = VARIABLES) -> tuple[QuinticTrajectory, RobustChoice]:
    """:func:`optimise_hit` for inputs already checked (``noise`` by :func:`robust_noise`, ``count``
    the budget)."""
    details = paper.details
    assert details is not None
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
    prob = _Problem(arm, paper.target, paper.hit_velocity, noise, bat, paper.q[0].copy(),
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
