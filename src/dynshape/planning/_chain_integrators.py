"""Compiled integrators of the planner for general serial chains (:mod:`dynshape.dynamics.chain_eval`).

The counterparts of :mod:`dynshape.planning._integrators` (planar chains) for every other serial
chain of revolute and prismatic joints (the UR5, the Panda, ...), one configuration at a time:
task point, Jacobian, g(q) and u_max from :func:`~dynshape.dynamics.chain_eval.chain_eval` (or its
parts ``chain_kinematics``, ``chain_gravity`` where no more is needed), q'' from
:func:`~dynshape.dynamics.chain_lanes.fd_one` (recursive Newton-Euler and composite rigid bodies).

- :func:`path_dp45` — phase 2's eqs. (4)-(5) under gravity compensation, by Dormand-Prince 5(4)
  with SciPy's ``RK45`` step control (its tableau passed in, its initial step, error norm and step
  factors), so that it takes SciPy's steps to rounding; the dense output is RK45's quartic, and
  the terminal events (distance, joint limits, stall) are located on it by bisection
  (:func:`dynshape.planning._events.first_event`, the search both integrators share);
- :func:`brake_rk4` — the saturated damper of the braking with gravity compensation, RK4 in
  sub-steps short against the damper's fastest time constant (as the planar one), the period
  integral of the brake torque carried as extra states.

Inputs are trusted float64 arrays; the Python wrappers in the phase modules validate.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain import ChainParameters
from dynshape.dynamics.chain_eval import (
    GRAVITY,
    KINEMATICS,
    U_MAX,
    chain_eval,
    chain_gravity,
    chain_pose,
)
from dynshape.dynamics.chain_lanes import chain_scratch, fd_one
from dynshape.dynamics.lane_math import LANES, rk4_increment
from dynshape.planning._events import chain_events, chain_task, first_event

__all__ = ["brake_rk4", "chain_arguments", "path_arc", "path_dp45"]

def chain_arguments(chain: ChainParameters, table: np.ndarray) -> tuple:
    """(table, the chain tuple of :func:`~dynshape.dynamics.chain_lanes.fd_core`, its flat scratch W,
    flat M scratch) that the kernels below take first."""
    n = chain.mass.size
    args = chain.lanes()
    W = chain_scratch(n, np.ascontiguousarray(chain.gravity, dtype=float))
    return table, args, W.reshape(W.size), np.zeros(n * n * LANES)


_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}
#: The helpers are inlined into the three kernels in Numba's IR: each compiled level that links
#: chain_eval re-optimises it whole, so a helper level of its own would cost seconds of cold compile.
_INL = {**_OPT, "inline": "always"}
#: Outputs of :func:`chain_eval` the phase-2 derivative needs.
_PATH_WHAT = KINEMATICS | GRAVITY | U_MAX
# chain_eval's bits are passed as np.int64(...): a bare constant would be typed as a literal and
# compile chain_eval once more per value (seconds each) instead of reusing its one specialisation


@njit(**_INL)
def _path_rhs(T, chain, W, Mf, grav, p_h, u_t, k_s, c_p, limits, y, dy, Q1, P, J, g, G, E3, U, ratio,
              f, tau):
    """Phase 2's derivative dy (2n,) at y = (q, q'): ``tau = clip(g - C_p q' + J^T f)``, q'' = FD(tau)."""
    n = c_p.shape[0]
    m = p_h.shape[0]
    for i in range(n):
        Q1[0, i] = y[i]
    chain_eval(T, Q1, np.int64(_PATH_WHAT), P, J, E3, g, G, E3, U, ratio)
    off = 0.0
    for a in range(m):
        off += (p_h[a] - P[0, a]) ** 2
    x = 0.0
    if math.sqrt(off) > 1e-9:
        for a in range(m):
            x += U[0, a] * (p_h[a] - P[0, a])
    else:
        for a in range(m):
            x += U[0, a] * u_t[a]
    fs = -k_s if x >= 0.0 else k_s
    for a in range(m):
        f[a] = fs * U[0, a]
    for i in range(n):
        jf = 0.0
        for a in range(m):
            jf += J[0, a, i] * f[a]
        t = -c_p[i] * y[n + i] + jf
        if grav:
            t += g[0, i]
        tau[i] = min(max(t, -limits[i]), limits[i])
    fd_one(chain, W, Mf, y[:n], y[n:], tau, dy[n:])
    for i in range(n):
        dy[i] = y[n + i]


@njit(**_INL)
def _rms(x, scale):
    s = 0.0
    for i in range(x.shape[0]):
        s += (x[i] / scale[i]) ** 2
    return math.sqrt(s / x.shape[0])


@njit(**_OPT)
def path_dp45(T, chain, W, Mf, grav, q0, p_h, u_t, k_s, c_p, limits, r_max, lo, hi, min_speed,
              t_max, rtol, atol, A, B, C, E, Pd, ts, hs, Yold, Qs):
    """Integrate phase 2 from rest at q0 (n,) [rad] until an event or t_max [s].

    ``A, B, C, E, Pd`` are SciPy's RK45 tableau (``RK45.A`` ...). Fills the steps' start times ts,
    lengths hs, start states Yold (steps, 2n) and dense-output matrices Qs (steps, 2n, 4); the
    capacity is ``hs.size`` steps. Returns (steps, end time [s], event index or -1 for time,
    status: 0 done, -1 step too small, -2 out of capacity). The stall event (last) counts only
    when the speed falls; the others count on any sign change.
    """
    n = q0.shape[0]
    ns = 2 * n
    m = p_h.shape[0]
    stages = B.shape[0]
    Q1 = np.empty((1, n))
    P = np.empty((1, m))
    J = np.empty((1, m, n))
    g = np.empty((1, n))
    G = np.empty((1, n, n))
    U = np.empty((1, m))
    ratio = np.empty(1)
    E3 = np.empty((0, 0, 0))
    f = np.empty(m)
    tau = np.empty(n)
    K = np.empty((stages + 1, ns))
    y = np.zeros(ns)
    y_new = np.empty(ns)
    tmp = np.empty(ns)
    scale = np.empty(ns)
    nev = 2 + 2 * n
    ev0 = np.empty(nev)
    ev1 = np.empty(nev)
    evm = np.empty(nev)
    for i in range(n):
        y[i] = q0[i]
    fy = np.empty(ns)
    h0 = 0.0
    d1 = 0.0
    for probe in range(2):  # f(y0), then SciPy's select_initial_step (error estimator order 4)
        for i in range(ns):
            tmp[i] = y[i] + h0 * fy[i] if probe else y[i]
        _path_rhs(T, chain, W, Mf, grav, p_h, u_t, k_s, c_p, limits, tmp, K[probe], Q1, P, J, g, G,
                  E3, U, ratio, f, tau)
        if probe == 0:
            chain_events(p_h, r_max, lo, hi, min_speed, y, P, J, ev0)
            for i in range(ns):
                fy[i] = K[0, i]
                scale[i] = atol + abs(y[i]) * rtol
            d0 = _rms(y, scale)
            d1 = _rms(fy, scale)
            h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
            h0 = min(h0, t_max)
    for i in range(ns):
        K[1, i] -= fy[i]
    d2 = _rms(K[1], scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** 0.2
    h_abs = min(100.0 * h0, h1, t_max)
    t = 0.0
    for k in range(hs.size):
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step:
                return k, t, -1, -1
            t_new = min(t + h_abs, t_max)
            h = t_new - t
            h_abs = abs(h)
            for i in range(ns):
                K[0, i] = fy[i]
            for s in range(1, stages + 1):  # the stages, then f(y_new) into K[stages]
                for i in range(ns):
                    acc = 0.0
                    if s < stages:
                        for r in range(s):
                            acc += K[r, i] * A[s, r]
                        tmp[i] = y[i] + acc * h
                    else:
                        for r in range(stages):
                            acc += K[r, i] * B[r]
                        tmp[i] = y[i] + h * acc
                _path_rhs(T, chain, W, Mf, grav, p_h, u_t, k_s, c_p, limits, tmp, K[s], Q1, P, J, g,
                          G, E3, U, ratio, f, tau)
            for i in range(ns):
                y_new[i] = tmp[i]
                scale[i] = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                acc = 0.0
                for r in range(stages + 1):
                    acc += K[r, i] * E[r]
                tmp[i] = acc * h
            err = _rms(tmp, scale)
            if err < 1.0:
                factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(0.2, 0.9 * err ** -0.2)
            rejected = True
        chain_events(p_h, r_max, lo, hi, min_speed, y_new, P, J, ev1)  # P, J are at y_new
        ts[k] = t
        hs[k] = h
        for i in range(ns):
            Yold[k, i] = y[i]
            for j in range(Pd.shape[1]):
                acc = 0.0
                for r in range(stages + 1):
                    acc += K[r, i] * Pd[r, j]
                Qs[k, i, j] = acc
        seg = (T, p_h, r_max, lo, hi, min_speed, Q1, P, J, Yold[k], Qs[k], h)
        first, s_first = first_event(ev0, ev1, True, None, seg, tmp, evm)
        if first >= 0:
            return k + 1, t + s_first * h, first, 0
        t = t_new
        for i in range(ns):
            y[i] = y_new[i]
            fy[i] = K[stages, i]
        for e in range(nev):
            ev0[e] = ev1[e]
        if t >= t_max:
            return k + 1, t, -1, 0
    return hs.size, t, -1, -2


@njit(**_INL)
def _brake_rhs(T, chain, W, Mf, comp, c_b, limits, y, dy, Q1, g, tau):
    """Derivative of (q, qd, integral of the brake torque ``clip(g(q) - C_b qd)``)."""
    n = c_b.shape[0]
    if comp:
        for i in range(n):
            Q1[0, i] = y[i]
        chain_gravity(T, Q1[0], g[0])
    for i in range(n):
        t = -c_b[i] * y[n + i]
        if comp:
            t = g[0, i] + t
        tau[i] = min(max(t, -limits[i]), limits[i])
    fd_one(chain, W, Mf, y[:n], y[n:2 * n], tau, dy[n:2 * n])
    for i in range(n):
        dy[i] = y[n + i]
        dy[2 * n + i] = tau[i]


@njit(**_INL)
def _task_speed(T, y, Q1, P, J):
    """|J(q) q'| [m/s] at y = (q, q', ...)."""
    n = Q1.shape[1]
    chain_task(T, y, Q1, P, J)
    s = 0.0
    for a in range(J.shape[1]):
        v = 0.0
        for i in range(n):
            v += J[0, a, i] * y[n + i]
        s += v * v
    return math.sqrt(s)


@njit(**_OPT)
def brake_rk4(T, chain, W, Mf, comp, q0, qd0, c_b, limits, dt, n_sub, speed_tol, max_periods, Y, hold):
    """Brake from (q0, qd0) until the task speed at a grid sample is below speed_tol [m/s].

    As :func:`dynshape.planning._integrators.brake_rk4`: Y (max_periods + 1, 2n) the grid states,
    hold (max_periods, n) the period averages of the brake torque, RK4 with n_sub sub-steps per
    period dt [s]; returns the number of grid samples, or -1 if still moving after max_periods.
    """
    n = q0.shape[0]
    m = int(T[n, 7])
    ns = 3 * n
    Q1 = np.empty((1, n))
    P = np.empty((1, m))
    J = np.empty((1, m, n))
    g = np.empty((1, n))
    tau = np.empty(n)
    y = np.empty(ns)
    Ks = np.empty((4, ns))
    tmp = np.empty(ns)
    h = dt / n_sub
    half = (0.0, 0.5, 0.5, 1.0)
    for i in range(n):
        Y[0, i] = q0[i]
        Y[0, n + i] = qd0[i]
    for k in range(max_periods + 1):  # one call site per kernel: a short compile
        if _task_speed(T, Y[k], Q1, P, J) < speed_tol:
            return k + 1
        if k == max_periods:
            break
        for i in range(2 * n):
            y[i] = Y[k, i]
        for i in range(n):
            y[2 * n + i] = 0.0
        for _ in range(n_sub):
            for st in range(4):
                for i in range(ns):
                    tmp[i] = y[i] + half[st] * h * Ks[st - 1, i] if st else y[i]
                _brake_rhs(T, chain, W, Mf, comp, c_b, limits, tmp, Ks[st], Q1, g, tau)
            for i in range(ns):
                y[i] += rk4_increment(h, Ks[0, i], Ks[1, i], Ks[2, i], Ks[3, i])
        for i in range(2 * n):
            Y[k + 1, i] = y[i]
        for i in range(n):
            hold[k, i] = y[2 * n + i] / dt
    return -1



@njit(**_OPT)
def path_arc(T, ts, hs, Yold, Qs, t, S):
    """Arc length S (K,) [m] of the task point from t[0] along :func:`path_dp45`'s dense output (its
    first ``ts.size`` steps) at the ascending times t (K,): the sum of the chords between the points
    (phase 2's fine grid; the arithmetic of the NumPy dense output and ``Dynamics.position``)."""
    n = Yold.shape[1] // 2
    m = int(T[n, 7])
    steps = ts.shape[0]
    q = np.empty(n)
    p0 = np.empty(m)
    p1 = np.empty(m)
    Rt = np.empty((3, 3))
    R, o, z = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    seg = 0
    for k in range(t.shape[0]):
        while seg < steps - 1 and ts[seg + 1] <= t[k]:  # searchsorted(ts, t, 'right') - 1, clipped
            seg += 1
        x = (t[k] - ts[seg]) / hs[seg]
        for i in range(n):
            pw = x
            acc = 0.0
            for j in range(Qs.shape[2]):
                acc += Qs[seg, i, j] * pw
                pw *= x
            q[i] = Yold[seg, i] + hs[seg] * acc
        chain_pose(T, q, p1, Rt, R, o, z)
        if k == 0:
            S[0] = 0.0
        else:
            d = 0.0
            for a in range(m):
                d += (p1[a] - p0[a]) * (p1[a] - p0[a])
            S[k] = S[k - 1] + math.sqrt(d)
        for a in range(m):
            p0[a] = p1[a]
