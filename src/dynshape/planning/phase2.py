"""Phase 2 (paper III-B): the reference path, traced backwards from the hitting configuration.

A virtual force along u_max pushes the task point away from the target,
``f = -k_s sgn(u_max . (p_h - p)) u_max`` (eq. (4)), through the torque
``tau = -C_p q' + J^T f`` (eq. (5)); the arm starts at rest at the hitting configuration and the
motion is integrated until ``|p_h - p| > max_distance`` or a joint reaches its limit: for planar
chains without in-plane gravity by compiled RK4 at a fixed step of 2 ms (the path moves on a time
scale of seconds; on the reference arm it agrees with RK45 at rtol 1e-12 to 1e-11 rad), for other
serial chains by a compiled Dormand-Prince 5(4) that takes SciPy RK45's steps
(:mod:`dynshape.planning._chain_integrators`; on the UR5 it agrees with SciPy's to 1e-14 rad), and
for arms the compiled chain does not cover by SciPy's RK45 itself, with tight tolerances.
At the start ``p = p_h`` and sgn(0) is broken so
that the path leaves p_h along ``-u_t``. Because the force follows u_max, u_max is (nearly)
tangent to the path.

Under gravity (docs/design.md §7) the torque also compensates it, ``tau = g(q) - C_p q' + J^T f``, and is
saturated at the torque limits (the path records its peak torque ratio; above 1 the arm could not
hold itself and the path sags). Every run ends, with its reason: ``'distance'``, ``'joint limit
<name>'``, ``'stall'`` (the task point, having moved, slowed below ``min_speed``: the force
reversed, e.g. where u_max turned across the way back, or gravity won) or ``'time'`` (``max_time``).
Arms without gravity give bit-identical paths to the paper's eq. (5).

The path is returned sampled uniformly in arc length; q between samples is the cubic Hermite
interpolant of (q, q'), used by phase 3 to place the via configurations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import RK45, solve_ivp
from scipy.interpolate import CubicHermiteSpline

from dynshape import ahead
from dynshape.analysis import axis_angle
from dynshape.dynamics import Dynamics, continuous_sign
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.planning import _chain_integrators as _chain
from dynshape.planning import _integrators as _fast
from dynshape.validation import as_array, as_count, as_nonnegative, as_positive, as_vector

__all__ = ["ReferencePath", "reference_path"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReferencePath:
    """The phase-2 path from the hitting configuration (first row) outwards (last row).

    Attributes
    ----------
    t
        Integration time (K,) [s] (the path's own clock; phase 3 retimes it).
    s
        Arc length of the task point from p_h (K,) [m], uniform; ``s[-1]`` is the length L.
    q, qd
        Configurations [rad] and joint velocities [rad/s] (K, n).
    p
        Task points (K, m) [m].
    u_max
        Unit u_max (K, m), sign continuous along the path.
    alignment
        Angle [rad] between u_max and the path tangent (K,); NaN where the arm is at rest.
    stop_reason
        ``'distance'``, ``'joint limit <name>'``, ``'stall'`` or ``'time'``.
    peak_torque_ratio
        Largest |tau_j| / tau_max,j of the commanded (unsaturated) torque at the samples (NaN
        when not recorded, e.g. a plan read from a file); above 1 the torque was saturated.
    """

    t: Array
    s: Array
    q: Array
    qd: Array
    p: Array
    u_max: Array
    alignment: Array
    stop_reason: str
    peak_torque_ratio: float = float("nan")

    def __post_init__(self) -> None:
        k = self.t.shape[0]
        if k < 2 or self.s.shape != (k,) or self.alignment.shape != (k,):
            raise InvalidInputError(f"a reference path needs >= 2 samples with t, s, alignment ({k},)")
        for name in ("q", "qd", "p", "u_max"):
            if getattr(self, name).ndim != 2 or getattr(self, name).shape[0] != k:
                raise InvalidInputError(f"`{name}` must have shape ({k}, ...)")

    @property
    def length(self) -> float:
        """Arc length L of the path in [m]."""
        return float(self.s[-1])

    @property
    def saturated(self) -> bool:
        """Whether the phase-2 torque hit a torque limit somewhere along the path."""
        return bool(self.peak_torque_ratio > 1.0)

    @property
    def mean_alignment(self) -> float:
        """Mean angle [rad] between u_max and the tangent, over the moving samples."""
        return float(np.nanmean(self.alignment))

    def configuration_at(self, distance: ArrayLike) -> Array:
        """Configurations (K, n) [rad] at arc lengths ``distance`` (K,) [m] from p_h along the path."""
        d = np.clip(np.atleast_1d(np.asarray(distance, float)), 0.0, self.length)
        t = np.interp(d, self.s, self.t)
        if np.any(np.diff(self.t) <= 0.0):  # SciPy's spline refuses it with its own message
            return CubicHermiteSpline(self.t, self.q, self.qd)(t)
        out = np.empty((t.size, self.q.shape[1]))  # the same interpolant, compiled
        x, q, qd = (np.ascontiguousarray(a, dtype=float) for a in (self.t, self.q, self.qd))
        _fast.hermite_dense(x, q, qd, t, out)
        return out


def reference_path(
    arm: Arm,
    q_hit: ArrayLike,
    direction: ArrayLike,
    *,
    gain: float = 0.2,
    damping: ArrayLike = (0.0, 0.0, 0.2),
    max_distance: float = 0.42,
    max_time: float = 60.0,
    min_speed: float = 1e-4,
    samples: int = 400,
    rtol: float | None = None,
    step: float = 2e-3,
) -> ReferencePath:
    """Integrate eqs. (4)-(5) from rest at ``q_hit`` (n,) [rad]; ``direction`` (m,) is ṗ_h or u_t.

    Parameters
    ----------
    gain
        k_s in [N].
    damping
        Diagonal of C_p (n,) in [N m s/rad].
    max_distance
        Stop when the task point is farther than this from p_h, in [m].
    max_time
        Stop after this integration time [s] (reason ``'time'``).
    min_speed
        Stop when the task speed, having exceeded it, falls below it again [m/s] (``'stall'``;
        arms with gravity or without the compiled path).
    samples
        Number of samples K, uniform in arc length.
    rtol
        Relative tolerance of the RK45 integrator (absolute 1e-12), for arms without the
        compiled path; default 1e-9, or 1e-6 under gravity, where every evaluation of eq. (2)
        costs n blocks (the UR5's path then moves by ~1e-9 rad and takes 0.3 s instead of 0.7 s).
    step
        Fixed step [s] of the compiled RK4 (planar chains without in-plane gravity).

    Raises
    ------
    InfeasibleError
        If the path ends (joint limit, stall) before it has any length.
    InvalidInputError
        Bad shapes or values; ``damping`` not one value per joint names the setting to change.
    """
    q0 = arm.check_q(q_hit, "q_hit")
    d = as_vector("direction", direction, arm.m)
    if np.linalg.norm(d) == 0:
        raise InvalidInputError("`direction` must be non-zero")
    return _reference_path(arm, q0, d / np.linalg.norm(d), gain=gain, damping=damping,
                           max_distance=max_distance, max_time=max_time, min_speed=min_speed,
                           samples=samples, rtol=rtol, step=step)


def _reference_path(
    arm: Arm, q0: Array, u_t: Array, *, gain: float = 0.2, damping: ArrayLike = (0.0, 0.0, 0.2),
    max_distance: float = 0.42, max_time: float = 60.0, min_speed: float = 1e-4, samples: int = 400,
    rtol: float | None = None, step: float = 2e-3, dyn: Dynamics | None = None, peak: bool = True,
) -> ReferencePath:
    """:func:`reference_path` from ``q0`` (n,) [rad] along the unit direction ``u_t`` (m,), both
    already checked (``u_t`` a :class:`~dynshape.planning.request.HitRequest`'s direction); ``dyn``
    the arm's :class:`~dynshape.dynamics.Dynamics` where the caller has one. ``peak`` False leaves
    the peak torque ratio NaN (the planner takes it, by :func:`_with_peak`, for the chosen family only)."""
    dyn = Dynamics(arm) if dyn is None else dyn
    k_s = as_positive("gain", gain)
    c_p = np.asarray(damping, dtype=float)
    if c_p.ndim != 1 or c_p.size != arm.n:
        raise InvalidInputError(
            f"`damping` (settings.path_damping) has {c_p.size} values, the arm has {arm.n} joints; "
            "use PlannerSettings.for_arm(arm)"
        )
    c_p = as_array("damping", c_p, shape=(arm.n,))
    for name, v in (("damping", c_p.min()),):
        as_nonnegative(name, v)
    r_max = as_positive("max_distance", max_distance)
    n = arm.n
    p_h = dyn.position(q0)
    t_max = as_positive("max_time", max_time)
    y0 = np.concatenate([q0, np.zeros(n)])
    arc: Arc | None = None
    if dyn.planar_u_max is not None:
        dense, t_end, reason, arc = _integrate_compiled(dyn, y0, p_h, u_t, k_s, c_p, r_max, t_max,
                                                        as_positive("step", step))
    else:
        tol = (1e-6 if arm.has_gravity else 1e-9) if rtol is None else as_positive("rtol", rtol)
        speed = as_positive("min_speed", min_speed)
        if dyn.chain_table is not None:
            dense, t_end, reason, arc = _integrate_chain(dyn, y0, p_h, u_t, k_s, c_p, r_max, t_max, tol,
                                                         speed)
        else:
            dense, t_end, reason = _integrate_scipy(dyn, y0, p_h, u_t, k_s, c_p, r_max, t_max, tol, speed)
    fine = np.linspace(0.0, t_end, 4000)
    if arc is not None:  # the dense output's q, its points and their chords (general chains: one pass)
        s_fine = arc(fine)
    else:
        y = dense(fine)
        pts = dyn.position(np.ascontiguousarray(y[:n].T))
        s_fine = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s_fine[-1] < 1e-6:
        raise InfeasibleError(f"phase 2 made no path from q_hit (it stopped at once: {reason})")
    s = np.linspace(0.0, s_fine[-1], as_count("samples", samples, minimum=2))
    t = np.interp(s, s_fine, fine)
    ys = dense(t)
    q, qd = ys[:n].T.copy(), ys[n:].T.copy()
    q[0], qd[0] = q0, 0.0
    p, jac, u = dyn.task_terms(q)
    u = continuous_sign(u)
    vel = np.einsum("kmn,kn->km", jac, qd)
    speed = np.linalg.norm(vel, axis=1)
    align = np.where(speed > 1e-9, axis_angle(u, vel), np.nan)
    ratio = _peak_ratio(dyn, q, qd, p, u, p_h, u_t, k_s, c_p, jac) if peak else float("nan")
    return ReferencePath(t=t, s=s, q=q, qd=qd, p=p, u_max=u, alignment=align, stop_reason=reason,
                         peak_torque_ratio=ratio)


def _with_peak(dyn: Dynamics, path: ReferencePath, u_t: Array, gain: float,
               damping: ArrayLike) -> ReferencePath:
    """``path`` (a :func:`_reference_path` of ``peak=False``) with its peak torque ratio, the numbers
    :func:`_reference_path` gives (the same task point at q_hit, Jacobians and sign-continuous u_max)."""
    q0 = path.q[0]
    ratio = _peak_ratio(dyn, path.q, path.qd, path.p, path.u_max, dyn.position(q0), u_t, float(gain),
                        np.asarray(damping, dtype=float), dyn.jacobian(path.q))
    return replace(path, peak_torque_ratio=ratio)


def _peak_ratio(dyn: Dynamics, q: Array, qd: Array, p: Array, u: Array, p_h: Array, u_t: Array,
                k_s: float, c_p: Array, jac: Array) -> float:
    """Largest |tau_j| / tau_max,j of the unsaturated phase-2 torque at the samples (K, n), ``jac``
    their Jacobians (K, m, n).

    Batched form of :func:`_torque`; f does not depend on the sign of u_max.
    """
    off = p_h - p
    x = np.where(np.linalg.norm(off, axis=1) > 1e-9, np.sum(u * off, axis=1), u @ u_t)
    f = -k_s * np.where(x >= 0, 1.0, -1.0)[:, None] * u
    tau = -c_p * qd + np.einsum("kmn,km->kn", jac, f)
    if dyn.arm.has_gravity:
        tau = tau + dyn.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))
    return float(np.max(np.abs(tau) / dyn.arm.torque_limits))


def _torque(dyn: Dynamics, q: Array, qd: Array, p_h: Array, u_t: Array, k_s: float,
            c_p: Array, gravity: bool, limits: Array) -> Array:
    """Phase-2 torque (n,) [N m] at one state: ``g(q) - C_p q' + J^T f``, saturated.

    Without gravity the g(q) term is left out (not added as zeros), and within the limits the
    clip returns its input, so the paper's eq. (5) is reproduced bit for bit.
    """
    u, _ = dyn.u_max(q)
    off = p_h - dyn.position(q)
    x = float(u @ off) if np.linalg.norm(off) > 1e-9 else float(u @ u_t)
    f = -k_s * (1.0 if x >= 0 else -1.0) * u
    tau = -c_p * qd + dyn.jacobian(q).T @ f
    if gravity:
        zero = np.zeros_like(q)
        tau = tau + dyn.inverse_dynamics(q, zero, zero)  # + g(q)
    return np.clip(tau, -limits, limits)


Dense = Callable[[Array], Array]
#: The arc length (K,) [m] of the task point at ascending times (K,) [s] from the first.
Arc = Callable[[Array], Array]


def _integrate_compiled(
    dyn: Dynamics, y0: Array, p_h: Array, u_t: Array, k_s: float, c_p: Array, r_max: float,
    t_max: float, step: float,
) -> tuple[Dense, float, str, Arc]:
    """Compiled RK4; dense output (2n, K) by cubic Hermite interpolation of the steps, and the task
    point's arc length along it."""
    chain, arm, n = dyn.planar_u_max, dyn.arm, dyn.n
    assert chain is not None
    steps = int(np.ceil(t_max / step))
    ys = np.empty((steps + 1, 2 * n))
    fs = np.empty((steps + 1, 2 * n))
    ahead.wait_for(ahead.PATH)  # a process compiling this kernel ahead (dynshape.ahead.build)
    rows, t_end, event = _fast.path_rk4(
        chain.table, chain.tip, chain.gravity, y0[:n].copy(), p_h, u_t, k_s, c_p, r_max,
        arm.lower_limits, arm.upper_limits, step, steps, ys, fs,
    )
    grid = step * np.arange(rows, dtype=float)
    grid[-1] = t_end
    if grid[-1] <= grid[-2]:  # the event fell on the previous grid point
        rows -= 1
        grid = grid[:-1]
    if rows < 2:
        raise InfeasibleError(f"phase 2 made no path from q_hit (it stopped at once: "
                              f"{_reason(arm, event)})")
    y, f = ys[:rows], fs[:rows]

    def dense(t: Array) -> Array:  # the cubic Hermite interpolant of the steps, compiled
        out = np.empty((t.size, 2 * n))
        _fast.hermite_dense(grid, y, f, np.ascontiguousarray(t, dtype=float), out)
        return out.T

    y_q, f_q = np.ascontiguousarray(y[:, :n]), np.ascontiguousarray(f[:, :n])

    def arc(t: Array) -> Array:  # the q columns alone (each column its own arithmetic: the same numbers)
        out = np.empty((t.size, n))
        _fast.hermite_dense(grid, y_q, f_q, np.ascontiguousarray(t, dtype=float), out)
        pts = dyn.position(out)
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])

    return dense, float(t_end), _reason(arm, event), arc


def _integrate_chain(
    dyn: Dynamics, y0: Array, p_h: Array, u_t: Array, k_s: float, c_p: Array, r_max: float,
    t_max: float, rtol: float, min_speed: float,
) -> tuple[Dense, float, str, Arc]:
    """Compiled Dormand-Prince 5(4) with RK45's step control and dense output (general chains), and
    the task point's arc length along it (:func:`~dynshape.planning._chain_integrators.path_arc`)."""
    arm, n = dyn.arm, dyn.n
    assert dyn.chain is not None and dyn.chain_table is not None
    args = _chain.chain_arguments(dyn.chain, dyn.chain_table)
    big = np.finfo(float).max  # continuous joints: no event
    lo = np.maximum(arm.lower_limits, -big)
    hi = np.minimum(arm.upper_limits, big)
    capacity = 4096
    while True:
        ts, hs = np.empty(capacity), np.empty(capacity)
        yold, qs = np.empty((capacity, 2 * n)), np.empty((capacity, 2 * n, RK45.P.shape[1]))
        steps, t_end, event, status = _chain.path_dp45(
            *args, arm.has_gravity, y0[:n].copy(), p_h, u_t, k_s, c_p, arm.torque_limits, r_max, lo, hi,
            min_speed, t_max, rtol, 1e-12, RK45.A, RK45.B, RK45.C, RK45.E, RK45.P, ts, hs, yold, qs,
        )
        if status != -2:
            break
        capacity *= 4
    if status < 0:
        raise InfeasibleError("phase 2's integrator failed (required step size is less than spacing "
                              "between numbers)")
    ts, hs, yold, qs = ts[:steps], hs[:steps], yold[:steps], qs[:steps]

    def dense(t: Array) -> Array:
        seg = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, steps - 1)
        x = (t - ts[seg]) / hs[seg]
        powers = np.cumprod(np.repeat(x[:, None], qs.shape[2], axis=1), axis=1)
        return (yold[seg] + hs[seg, None] * np.einsum("kij,kj->ki", qs[seg], powers)).T

    def arc(t: Array) -> Array:
        out = np.empty(t.size)
        _chain.path_arc(dyn.chain_table, ts, hs, yold, qs, np.ascontiguousarray(t, dtype=float), out)
        return out

    return dense, float(t_end), _reason(arm, event), arc


def _integrate_scipy(
    dyn: Dynamics, y0: Array, p_h: Array, u_t: Array, k_s: float, c_p: Array, r_max: float,
    t_max: float, rtol: float, min_speed: float,
) -> tuple[Dense, float, str]:
    """SciPy RK45 with Pinocchio (any arm)."""
    arm, n = dyn.arm, dyn.n
    lo, hi = arm.lower_limits, arm.upper_limits
    gravity, limits = arm.has_gravity, arm.torque_limits

    def rhs(_t: float, y: Array) -> Array:
        q, qd = y[:n], y[n:]
        tau = _torque(dyn, q, qd, p_h, u_t, k_s, c_p, gravity, limits)
        return np.concatenate([qd, dyn.forward_dynamics(q, qd, tau)])

    def far(_t: float, y: Array) -> float:
        return float(np.linalg.norm(dyn.position(y[:n]) - p_h) - r_max)

    def stall(_t: float, y: Array) -> float:
        return float(np.linalg.norm(dyn.task_velocity(y[:n], y[n:])) - min_speed)

    stall.direction = -1.0  # type: ignore[attr-defined]  # speeding up from rest is no stall
    events = [far]
    for j in range(n):
        events.append(lambda _t, y, j=j: float(hi[j] - y[j]))
        events.append(lambda _t, y, j=j: float(y[j] - lo[j]))
    events.append(stall)
    for ev in events:
        ev.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, t_max), y0, method="RK45", rtol=rtol, atol=1e-12, events=events,
                    dense_output=True)
    if sol.status < 0:
        raise InfeasibleError(f"phase 2's integrator failed ({sol.message})")
    hit = [i for i, te in enumerate(sol.t_events) if len(te)]
    return sol.sol, float(sol.t[-1]), _reason(arm, hit[0] if hit else -1)


def _reason(arm: Arm, event: int) -> str:
    """Stop reason of event index ``event`` (0 distance, 1 + 2j or 2 + 2j joint j, 1 + 2n stall,
    -1 time)."""
    if event < 0:
        return "time"
    if event == 0:
        return "distance"
    if event == 1 + 2 * arm.n:
        return "stall"
    return f"joint limit {arm.joint_names[(event - 1) // 2]}"
