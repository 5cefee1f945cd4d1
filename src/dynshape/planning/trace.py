"""Path tracing: a joint motion whose task point follows a given path exactly, with the redundancy
chosen so that u_max lies along the path's tangent (the paper's future work; docs/design.md §8, issue 25).

For an arm with one redundant joint for its task (n = m + 1), a configuration on the path point
p(t) is fixed by one **redundancy coordinate** r, the angle of a free joint (the shoulder by default,
theta_1 in the paper), and the solution family (the elbow branch, held by continuity). The traced
motion is ``q(t) = IK(p(t), r(sigma(t)))`` with ``r(sigma)`` a smooth degree-5 spline of the arc length:
the task point is on the path at every evaluation (a Newton projection to 1e-12 m), and

    [J; e_r^T] q'  = [p';  r']               [J; e_r^T] q'' = [p'' - J' q';  r'']

give q' and q'' exactly (J' q' by a central difference of J along q'). Three ways to choose r(sigma)
(``method``):

- ``'shaped'`` — the paper's criterion: at stations along the path, the angle between u_max and the
  tangent on a grid of r on every branch; a dynamic programme (Viterbi) picks the chain of
  least ``sum sin^2(angle) + smoothness * sum |dq|^2`` (one branch, no jump), each station is
  refined to the zero of the angle nearby, and a least-squares spline through them is r(sigma).
  Then, with a noise model, CMA-ES perturbs the spline's coefficients to lower the predicted
  cross-track spread (the second objective: the linear covariance of
  :func:`~dynshape.analysis.predict_errors`), keeping the torques and speeds within the limits and the
  mean angle within ``alignment_slack`` of the aligned one. It starts from the better of the aligned
  spline and minimum-norm IK fitted by the same spline (where u_max cannot follow the tangent, as for
  a 3-D path with one redundant joint, the latter can be better), and from the latter alone where no
  aligned motion keeps within the limits. Last, a small seeded Monte Carlo (``check_trials``) picks
  among every smoothing level within the limits, minimum-norm IK and the CMA-ES result the one of
  least simulated cross-track spread (mean plus worst): where the aligned trace's along-track slip is
  large, on a curved path, the spread it adds is second order and the linear prediction misses it;
- ``'min-norm'`` — minimum-norm IK, ``dq/dsigma = J^+ dp/dsigma`` integrated (RK4, projected onto the
  path) from the start configuration, no null-space term;
- ``'manipulability'`` — the dynamic programme with ``-log sqrt(det J J^T)`` as the station cost
  (the configuration of greatest manipulability along the path, smoothly).

Without a start configuration the min-norm trace starts at the configuration of greatest
manipulability on the path's first point. The motion is checked against the joint, velocity and torque
limits (:class:`~dynshape.errors.InfeasibleError` naming the joint and the time).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cma
import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline, make_interp_spline, make_lsq_spline

from dynshape.analysis import axis_angle, predict_errors
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.motion import DEFAULT_CONTROL_PERIOD, SampledMotion, sample_motion
from dynshape.path import PathRequest
from dynshape.planning import _trace_redundancy as _r
from dynshape.planning.arm_record import PlannedArm
from dynshape.planning.trace_check import simulate_trace
from dynshape.planning.trace_file import TraceFile
from dynshape.trajectory import JointTrajectory

__all__ = ["METHODS", "PathTrace", "cross_track", "trace_path"]

Array = NDArray[np.float64]
#: The redundancy resolutions.
METHODS = ("shaped", "min-norm", "manipulability")
_DEGREE = 5
#: Factors on ``smoothness`` tried in turn until the motion keeps within the torque, speed and joint limits.
_ESCALATION = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)


@dataclass(frozen=True)
class PathTrace(TraceFile):
    """A traced path (module docs): the sampled motion, what it achieves and the prediction.

    Attributes
    ----------
    method
        One of :data:`METHODS`.
    joint_names
        (n,).
    nominal
        The motion on the control grid (t, q, qd, qdd, tau, tau_hold, control_period), K samples.
    path
        The request.
    p, tangent
        The path point (K, m) [m] and unit tangent (K, m) at the samples.
    arc_length
        (K,) [m].
    u_max
        Eq. (2)'s u_max at the samples (K, m).
    alignment
        Sign-free angle between u_max and the tangent (K,) [rad].
    predicted_across, predicted_along
        Predicted standard deviation of the error across and along the tangent (K,) [m] (NaN without
        a noise model).
    predicted_covariance
        Predicted task-error covariance (K, m, m) [m^2] (NaN without a noise model).
    free_joint
        The joint whose angle is the redundancy coordinate.
    tracking_error
        Largest distance of the motion's task point from the path on the control grid [m].
    seconds
        Planning time [s].
    arm
        The arm traced for (its record).
    """

    method: str
    joint_names: tuple[str, ...]
    nominal: SampledMotion
    path: PathRequest
    p: Array
    tangent: Array
    arc_length: Array
    u_max: Array
    alignment: Array
    predicted_across: Array
    predicted_along: Array
    predicted_covariance: Array
    free_joint: int
    tracking_error: float
    seconds: float
    arm: PlannedArm | None = None

    def summary(self) -> dict[str, float | str | None]:
        """Alignment [deg] (mean, max), predicted cross/along-track std [mm] (mean, worst), timing."""
        def stat(x: Array, f) -> float | None:
            x = x[np.isfinite(x)]
            return float(f(x)) if x.size else None

        return {"method": self.method, "path": self.path.describe(),
                "alignment_mean_deg": stat(np.rad2deg(self.alignment), np.mean),
                "alignment_max_deg": stat(np.rad2deg(self.alignment), np.max),
                "cross_track_std_mm_mean": stat(1e3 * self.predicted_across, np.mean),
                "cross_track_std_mm_worst": stat(1e3 * self.predicted_across, np.max),
                "along_track_std_mm_mean": stat(1e3 * self.predicted_along, np.mean),
                "along_track_std_mm_worst": stat(1e3 * self.predicted_along, np.max),
                "tracking_error_mm": 1e3 * self.tracking_error, "seconds": self.seconds}


def cross_track(covariance: Array, tangent: Array) -> tuple[Array, Array]:
    """(across, along) standard deviations (K,) [m] of task-error covariances (K, m, m) [m^2] about
    unit tangents (K, m): along = sqrt(t^T S t), across = sqrt(trace S - t^T S t)."""
    along = np.einsum("ki,kij,kj->k", tangent, covariance, tangent)
    across = np.trace(covariance, axis1=1, axis2=2) - along
    return np.sqrt(np.maximum(across, 0.0)), np.sqrt(np.maximum(along, 0.0))


# -- the traced trajectory ----------------------------------------------------------------------------
class _Traced(JointTrajectory):
    """q(t) = IK(p(t), r(sigma(t))) near the seed table (module docs)."""

    def __init__(self, dyn: Dynamics, path: PathRequest, r: BSpline, seeds: BSpline, free: int) -> None:
        self.dyn, self.path, self.r, self.seeds, self.free = dyn, path, r, seeds, free
        self.t_start, self.t_end, self.n = 0.0, path.duration, dyn.n

    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        p, v, a, s = self.path.evaluate(t)
        sig, sd, sdd = s[:, 0], s[:, 1], s[:, 2]
        r, r1, r2 = self.r(sig), self.r(sig, 1), self.r(sig, 2)
        rd, rdd = r1 * sd, r2 * sd**2 + r1 * sdd
        q = _newton(self.dyn, self.seeds(sig), p, r, self.free, t)
        A = self._system(q)
        cond = np.linalg.cond(A)
        if not np.all(cond < 1e8):
            k = int(np.argmax(np.where(np.isfinite(cond), cond, np.inf)))
            name = self.dyn.arm.joint_names[self.free]
            raise InfeasibleError(f"the trace passes a singularity of the arm with {name} as the redundancy "
                                  f"coordinate at t = {t[k]:.4f} s")
        qd = np.linalg.solve(A, np.concatenate([v, rd[:, None]], axis=1)[..., None])[..., 0]
        eps = 1e-6 / np.maximum(1.0, np.linalg.norm(qd, axis=1))[:, None]
        dj = (self.dyn.jacobian(q + eps * qd) - self.dyn.jacobian(q - eps * qd)) / (2 * eps[..., None])
        jdqd = np.einsum("kmn,kn->km", dj, qd)
        qdd = np.linalg.solve(A, np.concatenate([a - jdqd, rdd[:, None]], axis=1)[..., None])[..., 0]
        return q, qd, qdd

    def _system(self, q: Array) -> Array:
        A = np.zeros((q.shape[0], self.n, self.n))
        A[:, :-1, :] = self.dyn.jacobian(q)
        A[:, -1, self.free] = 1.0
        return A


def _newton(dyn: Dynamics, q: Array, target: Array, r: Array, free: int, t: Array) -> Array:
    """Configurations (K, n) with task point ``target`` (K, m) and joint ``free`` at ``r`` (K,), by
    Newton steps from ``q`` (K, n)."""
    q = q.copy()
    q[:, free] = r
    n = q.shape[1]
    for _ in range(20):
        err = target - dyn.position(q).reshape(target.shape)
        norm = np.linalg.norm(err, axis=1)
        if np.max(norm) < 1e-12:
            return q
        A = np.zeros((q.shape[0], n, n))
        A[:, :-1, :] = dyn.jacobian(q)
        A[:, -1, free] = 1.0
        rhs = np.concatenate([err, np.zeros((q.shape[0], 1))], axis=1)
        try:
            step = np.linalg.solve(A, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.einsum("kij,kj->ki", np.linalg.pinv(A), rhs)
        big = np.max(np.abs(step), axis=1, keepdims=True)
        q += step * np.minimum(1.0, 0.3 / np.maximum(big, 1e-300))
    k = int(np.argmax(norm))
    raise InfeasibleError(f"the path cannot be followed at t = {t[k]:.4f} s: the arm does not reach "
                          f"{np.round(target[k], 4).tolist()} m with joint {free} at "
                          f"{np.rad2deg(r[k]):.1f} deg (a singular or out-of-reach point)")


# -- the entry point -------------------------------------------------------------------------------------
def trace_path(
    arm: Arm, path: PathRequest, noise: object | None = None, *, method: str = "shaped",
    control_period: float = DEFAULT_CONTROL_PERIOD, free_joint: int | None = None, stations: int = 41,
    grid: int = 721, knots: int = 8, smoothness: float = 0.01, refine_evaluations: int = 48,
    alignment_slack: float = np.deg2rad(2.0), check_trials: int = 200, seed: int = 0,
) -> PathTrace:
    """Trace ``path`` with ``arm`` by ``method`` (module docs).

    Parameters
    ----------
    arm
        The robot; one redundant joint for its task (n = m + 1).
    path
        The path and its timing.
    noise
        The torque noise of the prediction (e.g. a :class:`~dynshape.noise.GaussianWhiteNoise`), or
        ``None`` (no prediction, no second objective).
    method
        One of :data:`METHODS`.
    control_period
        In [s].
    free_joint
        The joint whose angle is the redundancy coordinate r (default: the first joint with which
        the path's first point is reachable).
    stations, grid, knots, smoothness
        The programme's stations along the path, grid points of r, the spline's interior knots and
        the weight of joint travel against the station cost.
    refine_evaluations
        Evaluations of the CMA-ES stage of ``'shaped'`` (0: none).
    alignment_slack
        How much the CMA-ES stage may raise the mean u_max-tangent angle [rad].
    check_trials
        Trials of the small Monte Carlo that picks the shaped trace among its candidates (0: none;
        the linear prediction alone decides).
    seed
        Seed of the CMA-ES stage and of the small Monte Carlo.

    Raises
    ------
    InvalidInputError
        Another method, an arm without exactly one redundant joint, a path for another arm.
    InfeasibleError
        A path no continuous motion follows, or one that needs more torque or speed than the limits.
    """
    start_clock = time.perf_counter()
    if method not in METHODS:
        raise InvalidInputError(f"`method` must be one of {', '.join(METHODS)}, got {method!r}")
    if not isinstance(path, PathRequest):
        raise InvalidInputError(f"`path` must be a PathRequest, got {type(path).__name__}")
    if arm.n != arm.m + 1:
        raise InvalidInputError(
            f"path tracing needs exactly one redundant joint (n = m + 1); the arm has {arm.n} joints for "
            f"{arm.m} task coordinates (lock {arm.n - arm.m - 1} joint(s) with --lock)" if arm.n > arm.m else
            f"path tracing needs a redundant arm; this one has {arm.n} joints for {arm.m} task coordinates")
    if free_joint is not None and not 0 <= free_joint < arm.n:
        raise InvalidInputError(f"`free_joint` must be in 0..{arm.n - 1}, got {free_joint}")
    path.check_arm(arm)
    dyn = Dynamics(arm)
    if free_joint is None:
        free_joint = _r.choose_free_joint(arm, dyn, path)
    L = path.length
    if method == "min-norm":
        q0 = (path.start if path.start is not None
              else _r.start_of_greatest_manipulability(arm, dyn, path, free_joint))
        sig, qs = _r.min_norm(arm, dyn, path, np.asarray(q0, float), max(200, 4 * stations))
        r_spline = make_interp_spline(sig, qs[:, free_joint], k=_DEGREE)
        seeds = make_interp_spline(sig, qs, k=1)
        build = _Builder(arm, dyn, path, seeds, free_joint, control_period, noise)
        motion, pred = build(r_spline)
    else:
        sig = np.linspace(0.0, L, stations)
        Q, tangents, rs = _r.stations(arm, dyn, path, sig, free_joint, grid)
        cost = _r.node_costs(dyn, Q, tangents, method)
        if path.start is not None:  # the start fixes the first station
            d = np.linalg.norm(np.nan_to_num(Q[0], nan=1e9) - path.start, axis=-1)
            cost[0][d > np.min(d) + 1e-9] = np.inf
        inner = np.linspace(0.0, L, knots + 2)[1:-1]
        tk = np.concatenate([np.zeros(_DEGREE + 1), inner, np.full(_DEGREE + 1, L)])
        failure: Exception | None = None
        second = method == "shaped" and noise is not None and refine_evaluations > 0
        checked = second and check_trials > 0
        levels: list[tuple] = []  # every smoothing level within the limits (with a check), else the first
        last_idx = None
        for factor in _ESCALATION:  # the least smoothing whose motion keeps within the limits
            b, idx = _r.viterbi(Q, cost, smoothness * factor, window=max(1, grid // 36))
            if last_idx is not None and np.array_equal(idx, last_idx):
                continue
            last_idx = idx
            r_st = _r.refine(arm, dyn, path, sig, tangents, rs[idx], rs[1] - rs[0], method, free_joint, b)
            qs = Q[np.arange(stations), b, idx]
            w = np.ones(stations)
            if path.start is not None:
                r_st[0], w[0] = path.start[free_joint], 1e3
            r_spline = make_lsq_spline(sig, r_st, tk, k=_DEGREE, w=w)
            build = _Builder(arm, dyn, path, make_interp_spline(sig, qs, k=1), free_joint, control_period,
                             noise)
            try:
                motion, pred = build(r_spline)
                build.check_limits(motion)
            except (InfeasibleError, InvalidInputError) as exc:
                failure = exc
                continue
            levels.append((build, r_spline, motion, pred))
            if not checked:
                break
        if levels:
            failure = None
            build, r_spline, motion, pred = levels[0]
        # minimum-norm IK in the same spline: where u_max cannot follow the tangent it may be better, and
        # where no aligned motion keeps within the limits the second objective starts from it alone
        alt = _min_norm_candidate(arm, dyn, path, free_joint, tk, control_period, noise, stations) \
            if second else None
        if failure is not None and alt is None:
            raise InfeasibleError(str(failure)) from None
        if second:
            candidates = ([] if failure is not None else [(build, r_spline, motion, pred)]) + (
                [alt] if alt is not None else [])
            best = _second_objective(candidates, refine_evaluations, alignment_slack, seed)
            build, r_spline, motion, pred = (
                _checked(arm, noise, [*levels, *([alt] if alt is not None else []), best], check_trials, seed)
                if checked else best)
    build.check_limits(motion)
    return build.result(method, motion, pred, time.perf_counter() - start_clock)


class _Builder:
    """The motion and prediction of one r(sigma), and the :class:`PathTrace` of the chosen one."""

    def __init__(self, arm: Arm, dyn: Dynamics, path: PathRequest, seeds: BSpline, free: int, dt: float,
                 noise: object | None) -> None:
        self.arm, self.dyn, self.path, self.seeds, self.free, self.dt, self.noise = (
            arm, dyn, path, seeds, free, dt, noise)
        t = np.arange(round(path.duration / dt) + 1) * dt
        p, _, _, s = path.evaluate(t)
        self.sigma = s[:, 0]
        self.p = p
        self.tangent = path.at_length(self.sigma)[1]

    def __call__(self, r: BSpline) -> tuple[SampledMotion, object | None]:
        motion = sample_motion(self.arm, _Traced(self.dyn, self.path, r, self.seeds, self.free),
                               control_period=self.dt)
        pred = None if self.noise is None else predict_errors(self.arm, motion, self.noise)
        return motion, pred

    def alignment(self, motion: SampledMotion) -> tuple[Array, Array]:
        u, _ = self.dyn.u_max(motion.q)
        n = min(len(u), len(self.tangent))
        return u, axis_angle(u[:n], self.tangent[:n])

    def excess(self, motion: SampledMotion) -> float:
        """Largest torque or speed over its limit, relative (0 when within all of them)."""
        tau = np.max(np.abs(motion.tau) / self.arm.torque_limits)
        vel = np.max(np.abs(motion.qd) / self.arm.velocity_limits)
        return max(0.0, float(tau) - 1.0, float(vel) - 1.0)

    def check_limits(self, motion: SampledMotion) -> None:
        for what, x, lim, unit in (("torque", motion.tau, self.arm.torque_limits, "N m"),
                                   ("speed", motion.qd, self.arm.velocity_limits, "rad/s")):
            ratio = np.abs(x) / lim
            if np.max(ratio) > 1.0:
                k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
                raise InfeasibleError(
                    f"the path is too fast for the arm: {self.arm.joint_names[j]} needs a {what} of "
                    f"{abs(x[k, j]):.3g} {unit} at t = {motion.t[k]:.3f} s, over its limit {lim[j]:.3g} "
                    f"{unit}; "
                    "give a longer duration or a lower speed")

    def result(self, method: str, motion: SampledMotion, pred, seconds: float) -> PathTrace:
        k = motion.t.size
        u, angle = self.alignment(motion)
        err = float(np.max(np.linalg.norm(self.dyn.position(motion.q) - self.p[:k], axis=1)))
        if pred is None:
            across = along = np.full(k, np.nan)
            cov = np.full((k, self.arm.m, self.arm.m), np.nan)
        else:
            cov = pred.task_covariance
            across, along = cross_track(cov, self.tangent[:k])
        return PathTrace(method=method, joint_names=self.arm.joint_names, nominal=motion, path=self.path,
                         p=self.p[:k], tangent=self.tangent[:k], arc_length=self.sigma[:k], u_max=u,
                         alignment=angle, predicted_across=across, predicted_along=along,
                         predicted_covariance=cov, free_joint=self.free, tracking_error=err, seconds=seconds,
                         arm=PlannedArm.of(self.arm))


def _checked(arm: Arm, noise: object, candidates: list, trials: int, seed: int) -> tuple:
    """The candidate (builder, r, motion, prediction) of least simulated cross-track spread, mean plus
    worst along the path, in a ``trials``-trial Monte Carlo (the same noise draws for each): the linear
    prediction does not see the spread that a large along-track slip adds on a curved path."""
    def spread(c: tuple) -> float:
        errors = simulate_trace(arm, c[0].result("shaped", c[2], c[3], 0.0), noise, trials=trials, seed=seed,
                                progress=False)
        return float(np.mean(errors.std_across) + np.max(errors.std_across))

    return min(candidates, key=spread)


def _min_norm_candidate(arm: Arm, dyn: Dynamics, path: PathRequest, free: int, knots: Array, dt: float,
                        noise: object, stations: int) -> tuple | None:
    """(builder, r, motion, prediction) of minimum-norm IK fitted by the spline on ``knots``, or
    ``None`` where it fails or leaves the limits."""
    try:
        q_start = _r.start_of_greatest_manipulability(arm, dyn, path, free)
        sig, q = _r.min_norm(arm, dyn, path, q_start, max(200, 4 * stations))
        r = make_lsq_spline(sig, q[:, free], knots, k=_DEGREE)
        build = _Builder(arm, dyn, path, make_interp_spline(sig, q, k=1), free, dt, noise)
        motion, pred = build(r)
        build.check_limits(motion)
    except (InfeasibleError, InvalidInputError, np.linalg.LinAlgError):
        return None
    return build, r, motion, pred


def _second_objective(candidates: list, budget: int, slack: float, seed: int) -> tuple:
    """CMA-ES on r's coefficients: least mean predicted cross-track variance, within the limits and
    ``slack`` of the aligned spline's mean angle (module docs), from the best of ``candidates``
    ((builder, r, motion, prediction), the aligned one first). Returns the best (builder, r, motion,
    prediction) found."""
    first = candidates[0][0]
    base_angle = float(np.mean(first.alignment(candidates[0][2])[1]))

    def score(mot: SampledMotion, prd) -> float:
        across, _ = cross_track(prd.task_covariance, first.tangent[: mot.t.size])
        value = float(np.mean(across**2))
        over = max(0.0, float(np.mean(first.alignment(mot)[1])) - base_angle - slack)
        return value * (1.0 + 100.0 * first.excess(mot) + 10.0 * over / slack)

    scored = [(score(c[2], c[3]), *c) for c in candidates]
    best = min(scored, key=lambda c: c[0])
    _, build, r, _, _ = best
    coef0 = r.c.copy()
    es = cma.CMAEvolutionStrategy(np.zeros(coef0.size), 0.02,
                                  {"seed": seed + 1, "popsize": 8, "maxfevals": budget, "verbose": -9})
    while not es.stop():
        xs = es.ask()
        values = []
        for x in xs:
            cand = BSpline(r.t, coef0 + np.asarray(x), r.k)
            try:
                mot, prd = build(cand)
                v = score(mot, prd)
            except (InfeasibleError, InvalidInputError, np.linalg.LinAlgError):
                v, mot, prd = np.inf, None, None
            values.append(v if np.isfinite(v) else 1e9 * best[0])
            if v < best[0]:
                best = (v, build, cand, mot, prd)
        es.tell(xs, values)
    return best[1], best[2], best[3], best[4]
