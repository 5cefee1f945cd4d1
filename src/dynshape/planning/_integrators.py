"""Compiled integrators of the planner for planar chains (:mod:`dynshape.dynamics.planar`).

- :func:`path_rk4` (from :mod:`dynshape.planning._planar_flat`; :func:`path_rk4_reference` the
  same steps through the helpers) — phase 2's eqs. (4)-(5), classical RK4 at a fixed step, with the terminal
  events (distance, joint limits) located inside the last step on its cubic Hermite interpolant
  (:func:`dynshape.planning._events.first_event`, the search both integrators share);
- :func:`brake_rk4` (likewise, :func:`brake_rk4_reference`) — the saturated damper of the braking
  (with gravity compensation ``g(q) - C_b q'`` when asked), RK4 in sub-steps short against the
  damper's fastest time constant (RK4 is stable for h lambda < 2.78; the caller picks the
  sub-step), with the period integral of the brake torque carried as extra states (its period
  average is what a controller holds).

Both move the arm with its joint friction and armature, which the planar table carries and
:func:`~dynshape.dynamics.planar.rnea` and :func:`~dynshape.dynamics.planar.mass` add
(``docs/design.md §8``). Inputs are trusted float64 arrays; the Python wrappers in the phase modules
validate.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.lane_math import chol, chol_subst, rk4_increment
from dynshape.dynamics.planar import jac, kin, mass, newton_euler, subst_row, u_of
from dynshape.planning._events import first_event, hermite, planar_events
from dynshape.planning._planar_flat import brake_rk4, path_rk4

__all__ = ["brake_rk4", "brake_rk4_reference", "brake_torque", "hermite_dense", "path_rk4",
           "path_rk4_reference"]

_NO_TIP = np.zeros(3)  # the dynamics do not need the task point
#: The kernels' options: numpy's error model (no exception checks on divisions), nothing else changed.
_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}


# -- the planar dynamics of :mod:`dynshape.dynamics.planar`, inlined here: the integrators call them
# ~1e4 times a plan, where the call itself (a dozen array arguments) cost as much as the 3-joint body.
# The state and scratch are copied into plain arrays rather than passed as row views (``W[3]``,
# ``y[:n]``); measured alone that made little difference (numba prunes most of their reference counts):
# the planar recursion's speed-up came from :func:`~dynshape.dynamics.planar.newton_euler`.
@njit(inline="always", **_OPT)
def _fd(P, g, Org, E, qd, tau, M, W, qdd):
    """:func:`dynshape.dynamics.planar.fd`, inlined."""
    n = qd.shape[0]
    newton_euler(P, g, Org, E, qd, qdd, True, False, W, qdd)  # h(q, qd)
    for i in range(n):
        qdd[i] = tau[i] - qdd[i]
    mass(P, Org, E, M)
    chol(M)
    chol_subst(M, qdd)


@njit(inline="always", **_OPT)
def _u_max(P, Org, E, J, M, X, u):
    """:func:`dynshape.dynamics.planar.u_max`, inlined."""
    n = J.shape[1]
    mass(P, Org, E, M)
    chol(M)
    for r in range(2):
        for i in range(n):
            X[r, i] = J[r, i]
        subst_row(M, X, r)
    return u_of(X, u)


@njit(inline="always", **_OPT)
def _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, y, dy, Org, E, J, M, X, W, u, q, qd, acc):
    """Phase 2's derivative dy (2n,) at y (2n,); q, qd, acc (n,) scratch (copies, not views)."""
    n = c_p.shape[0]
    for i in range(n):
        q[i] = y[i]
        qd[i] = y[n + i]
    kin(P, tip, q, Org, E)
    jac(tip, Org, J)
    _u_max(P, Org, E, J, M, X, u)
    offx = p_h[0] - Org[n, 0]
    offy = p_h[1] - Org[n, 1]
    if math.sqrt(offx * offx + offy * offy) > 1e-9:
        x = u[0] * offx + u[1] * offy
    else:
        x = u[0] * u_t[0] + u[1] * u_t[1]
    fs = -k_s if x >= 0.0 else k_s
    newton_euler(P, g, Org, E, qd, qd, True, False, W, acc)  # h(q, qd); M's factor is _u_max's
    for i in range(n):
        acc[i] = -c_p[i] * qd[i] + (J[0, i] * u[0] + J[1, i] * u[1]) * fs - acc[i]
    chol_subst(M, acc)
    for i in range(n):
        dy[i] = qd[i]
        dy[n + i] = acc[i]


@njit(**_OPT)
def path_rk4_reference(P, tip, g, q0, p_h, u_t, k_s, c_p, r_max, lo, hi, h, max_steps, Y, F):
    """:func:`path_rk4` through the helpers (the tests' reference, bit for bit).

    Integrate phase 2 from rest at q0 with step h [s] for at most max_steps steps.

    Fills Y, F (max_steps + 1, 2n) with the states and their derivatives on the grid; returns
    (number of grid rows used, end time [s], index of the event that stopped it, -1 for time).
    The last row is the state at the event.
    """
    n = q0.shape[0]
    ns = 2 * n
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    J = np.empty((2, n))
    M = np.empty((n, n))
    X = np.empty((2, n))
    W = np.empty((3, n))
    u = np.empty(2)
    q = np.empty(n)
    qd = np.empty(n)
    acc = np.empty(n)
    y0 = np.empty(ns)  # the step's ends and their derivatives (copies of the rows of Y, F)
    f0 = np.empty(ns)
    y1 = np.empty(ns)
    f1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    tmp = np.empty(ns)
    ev0 = np.empty(1 + 2 * n)
    ev1 = np.empty(1 + 2 * n)
    evm = np.empty(1 + 2 * n)
    for i in range(n):
        y0[i] = q0[i]
        y0[n + i] = 0.0
    _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, y0, f0, Org, E, J, M, X, W, u, q, qd, acc)
    for i in range(ns):
        Y[0, i] = y0[i]
        F[0, i] = f0[i]
    for i in range(n):
        q[i] = y0[i]
    planar_events(P, tip, p_h, r_max, lo, hi, q, Org, E, ev0)
    for k in range(max_steps):
        for i in range(ns):
            tmp[i] = y0[i] + 0.5 * h * f0[i]
        _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, tmp, k2, Org, E, J, M, X, W, u, q, qd, acc)
        for i in range(ns):
            tmp[i] = y0[i] + 0.5 * h * k2[i]
        _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, tmp, k3, Org, E, J, M, X, W, u, q, qd, acc)
        for i in range(ns):
            tmp[i] = y0[i] + h * k3[i]
        _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, tmp, k4, Org, E, J, M, X, W, u, q, qd, acc)
        for i in range(ns):
            y1[i] = y0[i] + rk4_increment(h, f0[i], k2[i], k3[i], k4[i])
        _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, y1, f1, Org, E, J, M, X, W, u, q, qd, acc)
        for i in range(n):
            q[i] = y1[i]
        planar_events(P, tip, p_h, r_max, lo, hi, q, Org, E, ev1)
        seg = (P, tip, p_h, r_max, lo, hi, Org, E, y0, f0, y1, f1, h)
        first, s_first = first_event(ev0, ev1, False, seg, None, tmp, evm)
        if first >= 0:
            hermite(y0, f0, y1, f1, h, s_first, tmp)
            _path_rhs(P, tip, g, p_h, u_t, k_s, c_p, tmp, f1, Org, E, J, M, X, W, u, q, qd, acc)
            for i in range(ns):
                Y[k + 1, i] = tmp[i]
                F[k + 1, i] = f1[i]
            return k + 2, (k + s_first) * h, first
        for i in range(ns):
            Y[k + 1, i] = y1[i]
            F[k + 1, i] = f1[i]
            y0[i] = y1[i]
            f0[i] = f1[i]
        for e in range(ev0.shape[0]):
            ev0[e] = ev1[e]
    return max_steps + 1, max_steps * h, -1


@njit(inline="always", **_OPT)
def brake_torque(P, g, comp, c_b, limits, qd, Org, E, W, tau):
    """Brake torque (n,) ``clip(g(q) - C_b qd)`` (``comp``) or ``clip(-C_b qd)``, kinematics done."""
    n = c_b.shape[0]
    if comp:
        newton_euler(P, g, Org, E, qd, qd, False, False, W, tau)  # g(q)
        for i in range(n):
            t = tau[i] - c_b[i] * qd[i]
            tau[i] = min(max(t, -limits[i]), limits[i])
    else:
        for i in range(n):
            t = -c_b[i] * qd[i]
            tau[i] = min(max(t, -limits[i]), limits[i])


@njit(inline="always", **_OPT)
def _brake_rhs(P, g, comp, c_b, limits, q, qd, qdd, Org, E, M, W, tau):
    """Joint accelerations qdd (n,) and brake torque tau (n,) at the state (q, qd).

    Separate state arrays, no slices of one state vector, and inlined: each view and call would
    cost about as much as the 3-joint dynamics themselves (the braking takes ~1e4 of these).
    """
    kin(P, _NO_TIP, q, Org, E)
    brake_torque(P, g, comp, c_b, limits, qd, Org, E, W, tau)
    _fd(P, g, Org, E, qd, tau, M, W, qdd)


@njit(inline="always", **_OPT)
def _task_speed(P, tip, Y, k, q, Org, E, J):
    """|J q'| [m/s] at the state Y[k] = (q, q')."""
    n = q.shape[0]
    for i in range(n):
        q[i] = Y[k, i]
    kin(P, tip, q, Org, E)
    jac(tip, Org, J)
    vx = 0.0
    vy = 0.0
    for i in range(n):
        vx += J[0, i] * Y[k, n + i]
        vy += J[1, i] * Y[k, n + i]
    return math.sqrt(vx * vx + vy * vy)


@njit(**_OPT)
def brake_rk4_reference(P, tip, g, comp, q0, qd0, c_b, limits, dt, n_sub, speed_tol, max_periods, Y, hold):
    """:func:`brake_rk4` through the helpers (the tests' reference, bit for bit): brake from (q0, qd0)
    until the task speed at a grid sample is below speed_tol [m/s].

    The brake torque compensates gravity when ``comp`` (:func:`brake_torque`).
    Y (max_periods + 1, 2n) receives the grid states, hold (max_periods, n) the period averages
    of the brake torque; RK4 with n_sub sub-steps per period dt [s]. Returns the number of grid
    samples (the last one slow enough), or -1 if the arm is still moving after max_periods.
    """
    n = q0.shape[0]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    J = np.empty((2, n))
    M = np.empty((n, n))
    W = np.empty((3, n))
    q, qd, held = np.empty(n), np.empty(n), np.empty(n)  # the state and the torque's integral
    qs, vs = np.empty(n), np.empty(n)  # a stage's state
    v = np.empty((4, n))  # the stages' velocities, accelerations and torques
    a = np.empty((4, n))
    tau = np.empty((4, n))
    a1, t1 = np.empty(n), np.empty(n)  # one stage's (copied into rows of a, tau: no views)
    h = dt / n_sub
    for i in range(n):
        Y[0, i] = q0[i]
        Y[0, n + i] = qd0[i]
    if _task_speed(P, tip, Y, 0, qs, Org, E, J) < speed_tol:
        return 1
    for k in range(max_periods):
        for i in range(n):
            q[i] = Y[k, i]
            qd[i] = Y[k, n + i]
            held[i] = 0.0
        for _ in range(n_sub):
            for i in range(n):
                qs[i] = q[i]
                vs[i] = qd[i]
            for st in range(4):
                for i in range(n):
                    v[st, i] = vs[i]
                _brake_rhs(P, g, comp, c_b, limits, qs, vs, a1, Org, E, M, W, t1)
                for i in range(n):
                    a[st, i] = a1[i]
                    tau[st, i] = t1[i]
                if st < 3:
                    c = h if st == 2 else 0.5 * h
                    for i in range(n):
                        qs[i] = q[i] + c * v[st, i]
                        vs[i] = qd[i] + c * a[st, i]
            for i in range(n):
                q[i] += rk4_increment(h, v[0, i], v[1, i], v[2, i], v[3, i])
                qd[i] += rk4_increment(h, a[0, i], a[1, i], a[2, i], a[3, i])
                held[i] += rk4_increment(h, tau[0, i], tau[1, i], tau[2, i], tau[3, i])
        for i in range(n):
            Y[k + 1, i] = q[i]
            Y[k + 1, n + i] = qd[i]
            hold[k, i] = held[i] / dt
        if _task_speed(P, tip, Y, k + 1, qs, Org, E, J) < speed_tol:
            return k + 2
    return -1


@njit(**_OPT)
def hermite_dense(x, Y, F, t, out):
    """The piecewise cubic Hermite interpolant of states Y (K, s) with derivatives F (K, s) at the
    breakpoints x (K,), at the times t (T,) (ascending or not) into out (T, s): SciPy's
    ``CubicHermiteSpline(x, Y, F)(t)``, its coefficients and power sums, to rounding."""
    last = x.shape[0] - 2
    seg = 0
    for k in range(t.shape[0]):
        tk = t[k]
        while seg > 0 and tk < x[seg]:
            seg -= 1
        while seg < last and tk >= x[seg + 1]:
            seg += 1
        dx = x[seg + 1] - x[seg]
        u = tk - x[seg]
        u2 = u * u
        for i in range(Y.shape[1]):
            slope = (Y[seg + 1, i] - Y[seg, i]) / dx
            c = (F[seg, i] + F[seg + 1, i] - 2.0 * slope) / dx
            c0 = c / dx
            c1 = (slope - F[seg, i]) / dx - c
            out[k, i] = Y[seg, i] + F[seg, i] * u + c1 * u2 + c0 * (u2 * u)
