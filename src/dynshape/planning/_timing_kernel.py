"""Phase 3's duration search compiled for planar chains: the clamped spline and its torque check.

:func:`clamped_spline` builds the coefficients of SciPy's ``CubicSpline(x, y, bc_type=((1, v0), (1,
v1)))`` (the tridiagonal system for the knot slopes, solved by the Thomas algorithm instead of
LAPACK's banded solver, then ``CubicHermiteSpline``'s coefficients); :func:`peak_ratio` is
``phase3.torque_ratio`` on them: the spline evaluated as SciPy's ``PPoly`` does (power sums in the
local coordinate), inverse dynamics by :func:`dynshape.dynamics.planar.rnea` at every sample of the
control grid and at the four Gauss-Legendre nodes of every period, the largest |tau| / limit of
the samples and of the period averages. The same numbers as the SciPy path to rounding.

Inputs are trusted float64 arrays; times [s], angles [rad], torques [N m].
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.planar import kin, rnea

__all__ = ["clamped_spline", "peak_ratio", "spline_states"]

_NO_TIP = np.zeros(3)  # inverse dynamics do not need the task point


@njit(cache=True, nogil=True, error_model="numpy")
def clamped_spline(x, y, v0, v1, c):
    """Coefficients c (4, K - 1, n) (highest power first, SciPy's layout) of the cubic spline through
    y (K, n) at x (K,) with the end slopes v0, v1 (n,)."""
    K, n = y.shape
    s = np.empty((K, n))  # the knot slopes
    dx = np.empty(K - 1)
    for i in range(K - 1):
        dx[i] = x[i + 1] - x[i]
    diag = np.empty(K)
    upper = np.empty(K)
    for j in range(n):
        s[0, j] = v0[j]
        s[K - 1, j] = v1[j]
    if K > 2:
        # interior row i: dx_i s_{i-1} + 2 (dx_{i-1} + dx_i) s_i + dx_{i-1} s_{i+1}
        #                 = 3 (dx_i m_{i-1} + dx_{i-1} m_i), m the chords' slopes
        for j in range(n):
            for i in range(1, K - 1):
                m0 = (y[i, j] - y[i - 1, j]) / dx[i - 1]
                m1 = (y[i + 1, j] - y[i, j]) / dx[i]
                s[i, j] = 3.0 * (dx[i] * m0 + dx[i - 1] * m1)
            s[1, j] -= dx[1] * s[0, j]
            s[K - 2, j] -= dx[K - 3] * s[K - 1, j]
        for i in range(1, K - 1):
            diag[i] = 2.0 * (dx[i - 1] + dx[i])
            upper[i] = dx[i - 1]  # the coefficient of s_{i+1} in row i
        for i in range(2, K - 1):  # forward elimination (row i's s_{i-1} coefficient is dx_i)
            w = dx[i] / diag[i - 1]
            diag[i] -= w * upper[i - 1]
            for j in range(n):
                s[i, j] -= w * s[i - 1, j]
        for j in range(n):
            s[K - 2, j] /= diag[K - 2]
            for i in range(K - 3, 0, -1):
                s[i, j] = (s[i, j] - upper[i] * s[i + 1, j]) / diag[i]
    for i in range(K - 1):
        for j in range(n):
            slope = (y[i + 1, j] - y[i, j]) / dx[i]
            t = (s[i, j] + s[i + 1, j] - 2.0 * slope) / dx[i]
            c[0, i, j] = t / dx[i]
            c[1, i, j] = (slope - s[i, j]) / dx[i] - t
            c[2, i, j] = s[i, j]
            c[3, i, j] = y[i, j]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _state(x, c, t, seg, q, qd, qdd):
    """q, qd, qdd (n,) at t on segment seg, as SciPy's PPoly sums the powers (lowest first)."""
    u = t - x[seg]
    u2 = u * u
    for j in range(q.shape[0]):
        q[j] = c[3, seg, j] + c[2, seg, j] * u + c[1, seg, j] * u2 + c[0, seg, j] * (u2 * u)
        qd[j] = c[2, seg, j] + c[1, seg, j] * u * 2.0 + c[0, seg, j] * u2 * 3.0
        qdd[j] = c[1, seg, j] * 2.0 + c[0, seg, j] * u * 6.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _segment(x, t, seg):
    """The segment of t (x[seg] <= t < x[seg + 1], the last one for t at the end), from seg on."""
    last = x.shape[0] - 2
    while seg > 0 and t < x[seg]:
        seg -= 1
    while seg < last and t >= x[seg + 1]:
        seg += 1
    return seg


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _torque(P, g, x, c, t, seg, q, qd, qdd, Org, E, W, tau):
    seg = _segment(x, t, seg)
    _state(x, c, t, seg, q, qd, qdd)
    kin(P, _NO_TIP, q, Org, E)
    rnea(P, g, Org, E, qd, qdd, W, tau)
    return seg


@njit(cache=True, nogil=True, error_model="numpy")
def peak_ratio(P, g, x, c, dt, steps, nodes, weights, limits, bound, out):
    """Max |tau| / limit per joint into out (n,) over the grid t_0 + k dt (k = 0..steps) and the
    period averages by the Gauss-Legendre ``nodes``, ``weights`` (4,) on [-1, 1]; returns the max.

    The periods are taken from the last one back (the torque peaks near the hit), each with its
    grid sample: the same maxima. Once a ratio exceeds ``bound`` the search stops and returns
    that ratio, out then holds lower bounds (``bound = inf``: always the whole grid).
    """
    n = limits.shape[0]
    t0 = x[0]
    t1 = x[x.shape[0] - 1]
    q = np.empty(n)
    qd = np.empty(n)
    qdd = np.empty(n)
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    W = np.empty((3, n))
    tau = np.empty(n)
    hold = np.empty(n)
    peak_s = np.zeros(n)
    peak_h = np.zeros(n)
    seg = x.shape[0] - 2
    over = 0.0
    for k in range(steps, -1, -1):  # the sample t_k, then the period [t_k, t_k+1) (none for k = steps)
        t = min(max(t0 + dt * k, t0), t1)
        seg = _torque(P, g, x, c, t, seg, q, qd, qdd, Org, E, W, tau)
        for j in range(n):
            peak_s[j] = max(peak_s[j], abs(tau[j]))
            over = max(over, abs(tau[j]) / limits[j])
        if k < steps:
            mid = 0.5 * ((t0 + dt * k) + (t0 + dt * (k + 1)))
            for j in range(n):
                hold[j] = 0.0
            for i in range(nodes.shape[0]):
                t = min(max(mid + 0.5 * dt * nodes[i], t0), t1)
                seg = _torque(P, g, x, c, t, seg, q, qd, qdd, Org, E, W, tau)
                for j in range(n):
                    hold[j] += weights[i] * tau[j]
            for j in range(n):
                peak_h[j] = max(peak_h[j], abs(0.5 * hold[j]))
                over = max(over, abs(0.5 * hold[j]) / limits[j])
        if over > bound:
            break
    best = 0.0
    for j in range(n):
        out[j] = max(peak_s[j], peak_h[j]) / limits[j]
        best = max(best, out[j])
    return best


@njit(cache=True, nogil=True, error_model="numpy")
def spline_states(x, c, t, Q, QD, QDD):
    """q, q', q'' (T, n) of the spline (x, c) of :func:`clamped_spline` at the times t (T,) (any
    order, within [x_0, x_-1]), as SciPy's ``PPoly`` evaluates them (general chains: their inverse
    dynamics is batched, outside)."""
    seg = 0
    for k in range(t.shape[0]):
        seg = _segment(x, t[k], seg)
        u = t[k] - x[seg]
        u2 = u * u
        for j in range(Q.shape[1]):
            Q[k, j] = c[3, seg, j] + c[2, seg, j] * u + c[1, seg, j] * u2 + c[0, seg, j] * (u2 * u)
            QD[k, j] = c[2, seg, j] + c[1, seg, j] * u * 2.0 + c[0, seg, j] * u2 * 3.0
            QDD[k, j] = c[1, seg, j] * 2.0 + c[0, seg, j] * u * 6.0
