"""Braking after the hit (paper III-C-2, eq. (7)): a saturated joint damper until the arm stops.

``tau = clip(-C_b q', -tau_max, tau_max)`` with ``C_b = diag(500, 250, 300)``, from the state at
the hit until the task speed falls below ``speed_tol`` (0.001 m/s). Under gravity the brake also
holds the arm up (docs/design.md §7): ``tau = clip(g(q) - C_b q', -tau_max, tau_max)``, so that it comes
to rest where it stopped instead of sinking at g / C_b; an arm whose gravity torque exceeds its
limits where it stops cannot be held, and braking ends with an error after ``max_time``. The
damper is stiff
(``M^-1 C_b`` reaches ~1.7e4 1/s), never integrated by a plain explicit update at the control
period:

- planar chains (:mod:`dynshape.dynamics.planar`): compiled RK4 in sub-steps of each control period
  short against the damper's fastest time constant (``h lambda_max <= 0.25`` at the start, RK4
  being stable to 2.78), the integral of the damper torque carried along so that its period
  average is exact to the integrator's accuracy;
- other serial chains: the same sub-stepped RK4, compiled over the general chain
  (:mod:`dynshape.planning._chain_integrators`);
- arms the compiled chain does not cover: an implicit method (SciPy ``Radau``), whose dense output
  gives the state on the control grid and the period average by composite Gauss-Legendre quadrature.

The period average is what a controller holds over each period.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import OptimizeResult  # solve_ivp returns a subclass

from dynshape.dynamics import Dynamics
from dynshape.errors import InvalidInputError, SimulationError
from dynshape.model import Arm
from dynshape.motion import DEFAULT_CONTROL_PERIOD, SampledMotion
from dynshape.paper import BRAKE_DAMPING, STOP_SPEED
from dynshape.planning import _chain_integrators as _chain
from dynshape.planning import _integrators as _fast
from dynshape.validation import as_array, as_positive

__all__ = ["brake_torque", "braking_motion", "damper_torque"]

Array = NDArray[np.float64]
Rhs = Callable[[float, Array], Array]
_SUB = 8  # quadrature sub-intervals per control period
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(4)
#: Compiled path: RK4 sub-step times the damper's fastest rate at the start of the braking.
_H_LAMBDA = 0.25


def damper_torque(qd: Array, damping: Array, limits: Array) -> Array:
    """Saturated damper torque (..., n) [N m] for joint velocities ``qd`` (..., n) [rad/s]."""
    return np.clip(-damping * qd, -limits, limits)


def brake_torque(dyn: Dynamics, q: Array, qd: Array, damping: Array, limits: Array) -> Array:
    """Brake torque (..., n) [N m] at states ``q``, ``qd`` (..., n): ``clip(g(q) - C_b qd)``.

    Without gravity it is :func:`damper_torque` (g(q) left out, not added as zeros).
    """
    if not dyn.arm.has_gravity:
        return damper_torque(qd, damping, limits)
    zero = np.zeros_like(q)
    return np.clip(dyn.inverse_dynamics(q, zero, zero) - damping * qd, -limits, limits)


def braking_motion(
    arm: Arm,
    q: ArrayLike,
    qd: ArrayLike,
    *,
    t_start: float = 0.0,
    damping: ArrayLike = BRAKE_DAMPING,
    speed_tol: float = STOP_SPEED,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    max_time: float = 5.0,
) -> SampledMotion:
    """Brake from ``q`` (n,) [rad], ``qd`` (n,) [rad/s] at ``t_start`` [s] until |ṗ| < ``speed_tol``.

    The motion ends at the first control-grid sample whose task speed is below ``speed_tol``
    [m/s]; an arm already that slow gives a single sample. Returned as the one sampled-motion
    record: ``t`` (K,) [s] uniform from ``t_start``; ``q``, ``qd``, ``qdd`` (K, n); ``tau`` (K, n)
    the damper torque at the samples and ``tau_hold`` (K, n) its average over each period
    [t_k, t_k+1) (the last row repeats ``tau``), in [N m].

    ``damping`` is C_b (n,) [N m s/rad]; the default is the paper's three-joint C_b, other arms
    take ``PlannerSettings.for_arm(arm).brake_damping``. The torque is ``clip(g(q) - C_b q')``
    (``g`` only under gravity), in [N m].

    Raises
    ------
    InvalidInputError
        Bad shapes or values; ``damping`` not one value per joint names the setting to change.
    SimulationError
        If the integrator fails or the arm has not stopped after ``max_time`` [s] (with the
        gravity torque against the limits where it ended, when that is why).
    """
    return _braking_motion(Dynamics(arm), q, qd, t_start=t_start, damping=damping, speed_tol=speed_tol,
                           control_period=control_period, max_time=max_time)


def _braking_motion(dyn: Dynamics, q: ArrayLike, qd: ArrayLike, *, t_start: float, damping: ArrayLike,
                    speed_tol: float, control_period: float, max_time: float) -> SampledMotion:
    """:func:`braking_motion` with the arm's :class:`~dynshape.dynamics.Dynamics` ``dyn``."""
    arm = dyn.arm
    n = arm.n
    q0 = arm.check_q(q)
    qd0 = as_array("qd", qd, shape=(n,))
    c_b = np.asarray(damping, dtype=float)
    if c_b.ndim != 1 or c_b.size != n:
        raise InvalidInputError(
            f"`damping` (settings.brake_damping) has {c_b.size} values, the arm has {n} joints; "
            "use PlannerSettings.for_arm(arm)"
        )
    c_b = as_array("damping", c_b, shape=(n,))
    tol = as_positive("speed_tol", speed_tol)
    dt = as_positive("control_period", control_period)
    limits = arm.torque_limits

    t_max = as_positive("max_time", max_time)
    if dyn.planar is not None:
        ts, ys, hold = _brake_compiled(dyn, q0, qd0, c_b, limits, tol, dt, t_max)
    elif dyn.chain_table is not None:
        ts, ys, hold = _brake_chain(dyn, q0, qd0, c_b, limits, tol, dt, t_max)
    else:
        ts, ys, hold = _brake_radau(dyn, q0, qd0, c_b, limits, tol, dt, t_max)
    qs, qds = ys[:n].T.copy(), ys[n:].T.copy()
    tau = brake_torque(dyn, qs, qds, c_b, limits)
    qdd = dyn.forward_dynamics(qs, qds, tau)
    tau_hold = tau.copy() if ts.size == 1 else np.vstack([hold, tau[-1:]])
    return SampledMotion(t=t_start + ts, q=qs, qd=qds, qdd=qdd, tau=tau, tau_hold=tau_hold,
                         control_period=dt)


def _from_state(dyn: Dynamics, motion: SampledMotion, q: Array, qd: Array,
                damping: ArrayLike) -> SampledMotion:
    """``motion`` (a :func:`_braking_motion`) with its first sample's state replaced by ``q``, ``qd``
    (n,) and that sample's torque and acceleration taken there, as :func:`_braking_motion` takes them
    (the same batched calls): the paper planner brakes from the exact hit state while the swing is
    timed, and lists the hit sample as the swing's sampling gives it, which differs from it by rounding
    (so the swing's samples up to the hit stay bit for bit what they were)."""
    c_b = np.asarray(damping, dtype=float)
    qs, qds = motion.q.copy(), motion.qd.copy()
    qs[0], qds[0] = q, qd
    tau = brake_torque(dyn, qs, qds, c_b, dyn.arm.torque_limits)
    qdd = dyn.forward_dynamics(qs, qds, tau)
    tau_hold = tau.copy() if motion.t.size == 1 else np.vstack([motion.tau_hold[:-1], tau[-1:]])
    return SampledMotion(t=motion.t, q=qs, qd=qds, qdd=qdd, tau=tau, tau_hold=tau_hold,
                         control_period=motion.control_period)


def _brake_compiled(
    dyn: Dynamics, q0: Array, qd0: Array, c_b: Array, limits: Array, tol: float, dt: float,
    t_max: float,
) -> tuple[Array, Array, Array]:
    """(grid (K,), states (2n, K), period averages (K - 1, n)) by compiled sub-stepped RK4."""
    chain = dyn.planar
    assert chain is not None
    n_sub = _sub_steps(dyn, q0, c_b, dt)
    periods = int(np.ceil(t_max / dt - 1e-9))
    ys = np.empty((periods + 1, 2 * dyn.n))
    hold = np.empty((periods, dyn.n))
    rows = _fast.brake_rk4(chain.table, chain.tip, chain.gravity, dyn.arm.has_gravity, q0, qd0, c_b,
                           limits, dt, n_sub, tol, periods, ys, hold)
    if rows < 0:
        raise SimulationError(f"braking did not stop the arm within {t_max:g} s"
                              f"{_held(dyn, ys[-1, :dyn.n], limits)}")
    return dt * np.arange(rows), ys[:rows].T, hold[: rows - 1]


def _brake_chain(
    dyn: Dynamics, q0: Array, qd0: Array, c_b: Array, limits: Array, tol: float, dt: float,
    t_max: float,
) -> tuple[Array, Array, Array]:
    """The same for a general serial chain (:mod:`dynshape.planning._chain_integrators`)."""
    assert dyn.chain is not None and dyn.chain_table is not None
    n_sub = _sub_steps(dyn, q0, c_b, dt)
    periods = int(np.ceil(t_max / dt - 1e-9))
    ys = np.empty((periods + 1, 2 * dyn.n))
    hold = np.empty((periods, dyn.n))
    rows = _chain.brake_rk4(*_chain.chain_arguments(dyn.chain, dyn.chain_table), dyn.arm.has_gravity,
                            q0, qd0, c_b, limits, dt, n_sub, tol, periods, ys, hold)
    if rows < 0:
        raise SimulationError(f"braking did not stop the arm within {t_max:g} s"
                              f"{_held(dyn, ys[-1, :dyn.n], limits)}")
    return dt * np.arange(rows), ys[:rows].T, hold[: rows - 1]


def _sub_steps(dyn: Dynamics, q0: Array, c_b: Array, dt: float) -> int:
    """RK4 sub-steps per control period: h lambda_max <= :data:`_H_LAMBDA` at the start."""
    rate = float(np.max(np.linalg.eigvals(np.linalg.solve(dyn.mass_matrix(q0), np.diag(c_b))).real))
    return max(1, int(np.ceil(dt * rate / _H_LAMBDA)))


def _brake_radau(
    dyn: Dynamics, q0: Array, qd0: Array, c_b: Array, limits: Array, tol: float, dt: float,
    t_max: float,
) -> tuple[Array, Array, Array]:
    """The same by SciPy Radau with Pinocchio (any arm)."""
    n = dyn.n
    gravity = dyn.arm.has_gravity
    model = dyn.arm.model
    data = model.createData()
    zero = np.zeros(n)

    def torque(qv: Array, qdv: Array) -> tuple[Array, Array]:
        """(saturated torque, its unsaturated value)."""
        raw = -c_b * qdv
        if gravity:
            raw = raw + dyn.inverse_dynamics(qv, zero, zero)
        return np.clip(raw, -limits, limits), raw

    def rhs(_t: float, y: Array) -> Array:
        tau, _ = torque(y[:n], y[n:])
        return np.concatenate([y[n:], dyn.forward_dynamics(y[:n], y[n:], tau)])

    def jac(_t: float, y: Array) -> Array:
        qv, qdv = y[:n], y[n:]
        tau, raw = torque(qv, qdv)
        d_q, d_v, d_tau = dyn.forward_dynamics_derivatives(qv, qdv, tau)
        free = np.abs(raw) < limits  # unsaturated joints feel the brake
        out = np.zeros((2 * n, 2 * n))
        out[:n, n:] = np.eye(n)
        out[n:, :n] = d_q
        if gravity:  # d tau / dq = G(q) on the unsaturated joints
            grad = np.array(pin.computeGeneralizedGravityDerivatives(model, data, qv), dtype=float)
            out[n:, :n] += d_tau @ (free[:, None] * grad)
        out[n:, n:] = d_v - d_tau * (c_b * free)[None, :]
        return out

    def speed(y: Array) -> float:
        return float(np.linalg.norm(dyn.jacobian(y[:n]) @ y[n:]))

    def slow(_t: float, y: Array) -> float:
        return speed(y) - 0.5 * tol

    slow.terminal = True  # type: ignore[attr-defined]
    y0 = np.concatenate([q0, qd0])
    if speed(y0) < tol:
        return np.array([0.0]), y0[:, None], np.zeros((0, n))
    sol = solve_ivp(rhs, (0.0, t_max), y0, method="Radau", rtol=1e-6, atol=1e-10,
                    dense_output=True, events=slow, jac=jac)
    if sol.status < 0 or not len(sol.t_events[0]):
        raise SimulationError(f"braking did not stop the arm within {t_max:g} s ({sol.message})"
                              f"{_held(dyn, sol.y[:n, -1], limits)}")
    grid = dt * np.arange(int(np.floor(sol.t[-1] / dt + 1e-9)) + 1)
    if grid[-1] < sol.t[-1] - 1e-12:
        grid = np.append(grid, grid[-1] + dt)
    ys = _extend(sol, grid, rhs)
    below = [i for i in range(grid.size) if speed(ys[:, i]) < tol]
    stop = below[0] if below else grid.size - 1
    ts, ys = grid[: stop + 1], ys[:, : stop + 1]
    return ts, ys, _period_average(dyn, sol, ts, dt, c_b, limits, rhs)


def _held(dyn: Dynamics, q: Array, limits: Array) -> str:
    """Why an arm under gravity may not stop: its gravity torque beyond the limits at ``q``."""
    if not dyn.arm.has_gravity:
        return ""
    ratio = np.abs(dyn.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))) / limits
    j = int(np.argmax(ratio))
    if ratio[j] <= 1.0:
        return ""
    return (f"; holding the arm up there needs {ratio[j]:.2f} times the torque limit of joint "
            f"'{dyn.arm.joint_names[j]}'")


def _extend(sol: OptimizeResult, grid: Array, rhs: Rhs) -> Array:
    """States (2n, K) at ``grid``; a point past the solver's end is taken by one implicit step."""
    inside = grid <= sol.t[-1] + 1e-12
    ys = np.empty((sol.y.shape[0], grid.size))
    ys[:, inside] = sol.sol(np.minimum(grid[inside], sol.t[-1]))
    for i in np.flatnonzero(~inside):
        more = solve_ivp(rhs, (sol.t[-1], grid[i]), sol.y[:, -1], method="Radau",
                         rtol=1e-10, atol=1e-12)
        ys[:, i] = more.y[:, -1]
    return ys


def _period_average(
    dyn: Dynamics, sol: OptimizeResult, ts: Array, dt: float, c_b: Array, limits: Array, rhs: Rhs
) -> Array:
    """Average brake torque over each [t_k, t_k + dt), (K - 1, n)."""
    n = c_b.size
    edges = ts[:-1, None] + dt * np.arange(_SUB)[None, :] / _SUB
    nodes = (edges[..., None] + 0.5 * dt / _SUB * (1.0 + _NODES)).ravel()
    inside = nodes <= sol.t[-1]
    y = np.empty((2 * n, nodes.size))
    y[:, inside] = sol.sol(nodes[inside])
    if np.any(~inside):
        last = np.flatnonzero(~inside)
        more = solve_ivp(rhs, (sol.t[-1], nodes[last[-1]]), sol.y[:, -1], method="Radau",
                         rtol=1e-10, atol=1e-12, dense_output=True)
        y[:, last] = more.sol(nodes[last])
    tau = brake_torque(dyn, np.ascontiguousarray(y[:n].T), np.ascontiguousarray(y[n:].T), c_b,
                       limits).reshape(ts.size - 1, _SUB, 4, n)
    return np.einsum("g,ksgn->kn", _WEIGHTS, tau) / (2.0 * _SUB)

