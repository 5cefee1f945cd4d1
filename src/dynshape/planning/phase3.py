"""Phase 3 (paper III-C-1): the swing, a clamped cubic spline through via configurations.

- **Via configurations**: ``n_via`` (9) points equally spaced in task-space arc length along the
  reference path, reversed (the first is the path's far end p_0, the last the hitting
  configuration).
- **Hitting joint velocity**, eq. (6): ``qd_h = J^+ ṗ_h + (I - J^+ J) k``. ``k='auto'`` takes the
  null-space part of the reference path's own joint-space tangent at the hit, scaled to the
  hitting speed: ``k = |ṗ_h| w`` with ``w = M^-1 J^T u / |J M^-1 J^T u|`` the direction in which
  the phase-2 path leaves the hitting configuration (reversed), so the swing arrives moving the
  way the path does (the paper: "adjust k to reduce the change of the angular velocity").
  An explicit ``k`` is a scalar (meaning ``k * ones(n)``, the paper's ``k = -7``) or a vector (n,).
- **Via times** ``t_i = T sqrt(sigma_i / L)`` (constant tangential acceleration from rest, sigma_i
  the distance from p_0 along the path) and T the shortest duration on the control grid at which
  the nominal torque (at every sample and every period average) stays within the limits. The
  search starts at ``T = 2 L / |ṗ_h|``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.motion import DEFAULT_CONTROL_PERIOD
from dynshape.planning import _timing_kernel as _timing
from dynshape.planning.phase2 import ReferencePath
from dynshape.trajectory import CubicSplineTrajectory
from dynshape.validation import as_count, as_positive, as_vector

__all__ = ["SwingTrajectory", "hitting_joint_velocity", "swing_trajectory", "torque_ratio"]

Array = NDArray[np.float64]
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


@dataclass(frozen=True)
class SwingTrajectory:
    """Phase 3's swing from rest at p_0 to the hit at ``duration``.

    Attributes: ``trajectory`` the spline; ``via_q`` (V, n) [rad]; ``via_times`` (V,) [s];
    ``via_distance`` (V,) [m] from p_0 along the reference path; ``qd_hit`` (n,) [rad/s];
    ``k`` (n,) the vector of eq. (6) that was used; ``peak_ratio`` (n,) max |tau| / limit per
    joint over the swing; ``timing_evaluations`` durations tried by the search.
    """

    trajectory: CubicSplineTrajectory
    via_q: Array
    via_times: Array
    via_distance: Array
    qd_hit: Array
    k: Array
    peak_ratio: Array
    timing_evaluations: int

    def __post_init__(self) -> None:
        v, n = self.via_q.shape
        if self.via_times.shape != (v,) or self.via_distance.shape != (v,):
            raise InvalidInputError(f"`via_times` and `via_distance` must have shape ({v},)")
        for name in ("qd_hit", "k", "peak_ratio"):
            if getattr(self, name).shape != (n,):
                raise InvalidInputError(f"`{name}` must have shape ({n},)")

    @property
    def duration(self) -> float:
        """T, the hitting time, in [s]."""
        return float(self.via_times[-1])


def hitting_joint_velocity(
    arm: Arm, q_hit: ArrayLike, hit_velocity: ArrayLike, *, k: str | float | ArrayLike = "auto"
) -> tuple[Array, Array]:
    """Eq. (6): ``(qd_h (n,) [rad/s], k (n,))`` at ``q_hit`` (n,) for ``hit_velocity`` (m,) [m/s]."""
    q = arm.check_q(q_hit, "q_hit")
    return _hitting_joint_velocity(arm, q, as_vector("hit_velocity", hit_velocity, arm.m), k=k)


def _hitting_joint_velocity(arm: Arm, q: Array, v: Array, *, k: str | float | ArrayLike,
                            dyn: Dynamics | None = None) -> tuple[Array, Array]:
    """:func:`hitting_joint_velocity` for ``q`` (n,) and ``v`` (m,) already checked."""
    dyn = Dynamics(arm) if dyn is None else dyn
    jac = dyn.jacobian(q)
    pinv = np.linalg.pinv(jac)
    null = np.eye(arm.n) - pinv @ jac
    if isinstance(k, str):
        if k != "auto":
            raise InvalidInputError(f"`k` must be 'auto', a number or a vector of {arm.n}, got '{k}'")
        u, _ = dyn.u_max(q)
        u = u if u @ v >= 0 else -u
        w = np.linalg.solve(dyn.mass_matrix(q), jac.T @ u)
        kv = np.linalg.norm(v) * w / np.linalg.norm(jac @ w)
    else:
        arr = np.asarray(k, dtype=float)
        kv = as_vector("k", np.full(arm.n, float(arr)) if arr.ndim == 0 else arr, arm.n)
    return pinv @ v + null @ kv, kv


def torque_ratio(dyn: Dynamics, traj: CubicSplineTrajectory, dt: float) -> Array:
    """Max |tau| / limit per joint (n,) over the samples and 4-node period averages on the grid."""
    t = traj.t_start + dt * np.arange(round(traj.duration / dt) + 1)
    mids = 0.5 * (t[:-1] + t[1:])
    nodes = np.clip((mids[:, None] + 0.5 * dt * _GL_NODES).ravel(), traj.t_start, traj.t_end)
    tt = np.concatenate([t, nodes])
    s = traj.evaluate(tt)
    tau = dyn.inverse_dynamics(s.q, s.qd, s.qdd)
    avg = tau[t.size:].reshape(mids.size, 4, -1)
    hold = 0.5 * np.einsum("g,kgn->kn", _GL_WEIGHTS, avg)
    peak = np.maximum(np.abs(tau[: t.size]).max(axis=0), np.abs(hold).max(axis=0))
    return peak / dyn.arm.torque_limits


def swing_trajectory(
    arm: Arm,
    path: ReferencePath,
    hit_velocity: ArrayLike,
    *,
    k: str | float | ArrayLike = "auto",
    n_via: int = 9,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    max_duration_factor: float = 4.0,
) -> SwingTrajectory:
    """The swing along ``path`` ending at its first configuration with ``hit_velocity`` (m,) [m/s].

    Parameters
    ----------
    k
        ``'auto'``, a scalar or a vector (n,) for eq. (6) (see the module docs).
    n_via
        Number of via configurations, p_0 and the hit included (>= 2).
    control_period
        Grid of the duration search and of the torque check, in [s].
    max_duration_factor
        The durations searched lie between ``2 L / |ṗ_h|`` divided and multiplied by this.

    Raises
    ------
    InfeasibleError
        If no duration up to the longest tried keeps the torques within the limits; the message
        gives the smallest excess found and a hitting speed that would roughly fit.
    """
    v = as_vector("hit_velocity", hit_velocity, arm.m)
    if float(np.linalg.norm(v)) == 0:
        raise InvalidInputError("`hit_velocity` must be non-zero")
    return _swing_trajectory(arm, path, v, k=k, n_via=n_via, control_period=control_period,
                             max_duration_factor=max_duration_factor)


def _swing_trajectory(
    arm: Arm, path: ReferencePath, v: Array, *, k: str | float | ArrayLike = "auto", n_via: int = 9,
    control_period: float = DEFAULT_CONTROL_PERIOD, max_duration_factor: float = 4.0,
    dyn: Dynamics | None = None, hit: tuple[Array, Array] | None = None,
) -> SwingTrajectory:
    """:func:`swing_trajectory` for a non-zero hitting velocity ``v`` (m,) [m/s] already checked (a
    :class:`~dynshape.planning.request.HitRequest`'s); ``dyn`` the arm's
    :class:`~dynshape.dynamics.Dynamics` where the caller has one; ``hit`` eq. (6)'s (qd_h, k) at
    ``path.q[0]`` where the caller has them (:func:`_hitting_joint_velocity` of the same ``k``)."""
    speed = float(np.linalg.norm(v))
    dt = as_positive("control_period", control_period)
    count = as_count("n_via", n_via, minimum=2)
    dyn = Dynamics(arm) if dyn is None else dyn
    big_l = path.length
    dist = big_l * np.linspace(0.0, 1.0, count)  # from p_0
    via = path.configuration_at(big_l - dist)
    via[-1] = path.q[0]
    shape = np.sqrt(dist / big_l)
    qd_hit, kv = _hitting_joint_velocity(arm, path.q[0], v, k=k, dyn=dyn) if hit is None else hit
    zero = np.zeros(arm.n)
    ratios: dict[int, Array] = {}
    swings: dict[int, CubicSplineTrajectory] = {}  # the ones tried, the chosen one is returned
    timing = _compiled_timing(dyn, via, zero, qd_hit, dt)

    partial: set[int] = set()  # durations whose ratios stopped early (above 1, lower bounds)

    def ratio(steps: int, exact: bool = True) -> float:
        if steps not in ratios or (exact and steps in partial):
            partial.discard(steps)
            if timing is not None:
                ratios[steps] = timing(steps * dt * shape, np.inf if exact else 1.0)
                if not exact and ratios[steps].max() > 1.0:
                    partial.add(steps)
            else:
                swings[steps] = CubicSplineTrajectory.through(steps * dt * shape, via, zero, qd_hit)
                ratios[steps] = torque_ratio(dyn, swings[steps], dt)
        return float(ratios[steps].max())

    n0 = max(count, round(2.0 * big_l / speed / dt))
    n_max = int(np.ceil(as_positive("max_duration_factor", max_duration_factor) * n0))
    n_min = max(count, int(np.floor(n0 / as_positive('max_duration_factor', max_duration_factor))))
    best = _shortest_feasible(ratio, n0, n_min, n_max)
    if best is None:
        worst = min(ratios, key=lambda s: ratios[s].max())
        r = ratios[worst]
        j = int(np.argmax(r))
        fit = speed / np.sqrt(r.max())
        raise InfeasibleError(
            f"hitting speed {speed:g} m/s is beyond the torque limits: the best swing duration "
            f"({worst * dt:.3f} s, searched {n_min * dt:.3f}-{n_max * dt:.3f} s) still needs "
            f"{r.max():.2f} x the limit of {arm.joint_names[j]} ({arm.torque_limits[j]:g} N m); "
            f"a hitting speed of about {np.floor(fit * 100) / 100:.2f} m/s would fit"
        )
    if best not in swings:
        swings[best] = CubicSplineTrajectory.through(best * dt * shape, via, zero, qd_hit)
    return SwingTrajectory(
        trajectory=swings[best], via_q=via, via_times=best * dt * shape, via_distance=dist,
        qd_hit=qd_hit, k=kv, peak_ratio=ratios[best], timing_evaluations=len(ratios),
    )


def _compiled_timing(dyn: Dynamics, via: Array, qd_start: Array, qd_end: Array,
                     dt: float) -> Callable[[Array, float], Array] | None:
    """:func:`torque_ratio` of the clamped spline through ``via`` at the given times (V,), its
    duration a whole number of control periods ``dt``, compiled (:mod:`dynshape.planning._timing_kernel`,
    the SciPy spline's numbers to rounding): whole for planar chains, the spline's samples for other
    serial chains (their inverse dynamics batched, :meth:`Dynamics.inverse_dynamics`); ``None`` for
    arms without either. Its second argument: a planar chain's search may stop once a ratio passes
    it (the ratios then lower bounds; ``inf``: the whole grid)."""
    chain = dyn.planar
    if chain is None and dyn.chain is None:
        return None
    y = np.ascontiguousarray(via, dtype=float)
    v0 = np.ascontiguousarray(qd_start, dtype=float)
    v1 = np.ascontiguousarray(qd_end, dtype=float)
    limits = np.ascontiguousarray(dyn.arm.torque_limits, dtype=float)
    coeffs = np.empty((4, y.shape[0] - 1, y.shape[1]))

    def timing(times: Array, bound: float) -> Array:
        x = np.ascontiguousarray(times, dtype=float)
        _timing.clamped_spline(x, y, v0, v1, coeffs)
        out = np.empty(y.shape[1])
        steps = round((x[-1] - x[0]) / dt)
        if chain is not None:
            _timing.peak_ratio(chain.table, chain.gravity, x, coeffs, dt, steps, _GL_NODES, _GL_WEIGHTS,
                               limits, bound, out)
            return out
        # torque_ratio's samples and nodes, in its order
        t = x[0] + dt * np.arange(steps + 1)
        mids = 0.5 * (t[:-1] + t[1:])
        nodes = np.clip((mids[:, None] + 0.5 * dt * _GL_NODES).ravel(), x[0], x[-1])
        tt = np.concatenate([np.minimum(t, x[-1]), nodes])
        q, qd, qdd = (np.empty((tt.size, y.shape[1])) for _ in range(3))
        _timing.spline_states(x, coeffs, tt, q, qd, qdd)
        tau = dyn.inverse_dynamics(q, qd, qdd)
        hold = 0.5 * np.einsum("g,kgn->kn", _GL_WEIGHTS, tau[t.size:].reshape(mids.size, 4, -1))
        peak = np.maximum(np.abs(tau[: t.size]).max(axis=0), np.abs(hold).max(axis=0))
        return peak / limits

    return timing


def _shortest_feasible(
    ratio: Callable[..., float], n0: int, n_min: int, n_max: int
) -> int | None:
    """Smallest step count N with ratio(N) <= 1 near n0: gallop down from a feasible N, then bisect.

    If n0 itself is infeasible, the feasible N (if any) is looked for around the N in
    [n_min, n_max] that minimises the ratio (bounded scalar minimisation on the grid). ``ratio(N,
    exact)``: with ``exact`` False it may return any value above 1 for an infeasible N.
    """
    good = n0
    if ratio(n0) > 1.0:
        res = minimize_scalar(lambda x: ratio(round(x)), bounds=(n_min, n_max),
                              method="bounded", options={"xatol": 0.5})
        good = round(res.x)
        if ratio(good) > 1.0:
            return None
    # from here on only ratio(N) <= 1 is asked: an infeasible N's ratio may stop at its first excess
    step = 1
    while good - step >= n_min and ratio(good - step, False) <= 1.0:
        good, step = good - step, step * 2
    bad = good - step
    if bad < n_min:
        if ratio(n_min, False) <= 1.0:
            return n_min
        bad = n_min
    while good - bad > 1:  # ratio(bad) > 1 >= ratio(good)
        mid = (good + bad) // 2
        if ratio(mid, False) <= 1.0:
            good = mid
        else:
            bad = mid
    return good
