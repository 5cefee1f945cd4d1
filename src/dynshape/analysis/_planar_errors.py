"""The error prediction's compiled loops (the fast path of
:func:`dynshape.analysis.covariance.predict_errors`, the hit prediction's inner loop).

:func:`propagate_symmetric` is the covariance recursion of
:func:`~dynshape.analysis._planar_linear.propagate_white` with NumPy's symmetrisation of the stored
samples done in the loop (the same operations: the same numbers, bit for bit). :func:`task_spread`
is the rest of ``predict_errors`` per sample for a planar chain: the task point, its Jacobian, the
task covariance ``J Sigma_qq J^T``, its principal axis, eq. (2)'s u_max (an arm without in-plane
gravity; with gravity the caller fills u_max), their angle and the spread along and across the path.
Its sums run in another order than NumPy's: the same quantities to rounding (about 1e-15 relative,
tests/test_prediction_planar_fast.py); none of them feeds the hit prediction's central differences.
Angles [rad].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.planar import jac, kin, u_max

__all__ = ["propagate_symmetric", "task_spread"]


@njit(cache=True, nogil=True, error_model="numpy")
def propagate_symmetric(F, GWGt, p, out):
    """:func:`~dynshape.analysis._planar_linear.propagate_white` (Sigma_{s+1} = F_s Sigma_s F_s^T +
    GWGt_s from zero, the same loop) with each stored sample symmetrised as ``0.5 (Sigma + Sigma^T)``
    (NumPy's symmetrisation of :func:`~dynshape.analysis._noise_propagation.propagate`, element by
    element: the same numbers)."""
    S, n2, _ = F.shape
    sigma = np.zeros((n2, n2))
    fs = np.empty((n2, n2))
    for r in range(n2):
        for c in range(n2):
            out[0, r, c] = 0.0
    for s in range(S):
        Fs = F[s]
        for r in range(n2):
            for c in range(n2):
                acc = 0.0
                for k in range(n2):
                    acc += Fs[r, k] * sigma[k, c]
                fs[r, c] = acc
        for r in range(n2):
            for c in range(n2):
                acc = 0.0
                for k in range(n2):
                    acc += fs[r, k] * Fs[c, k]
                sigma[r, c] = acc + GWGt[s, r, c]
        if (s + 1) % p == 0:
            k = (s + 1) // p
            for r in range(n2):
                for c in range(n2):
                    out[k, r, c] = 0.5 * (sigma[r, c] + sigma[c, r])


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _canonical(x, y):
    """(x, y) flipped so that its larger-magnitude component is positive (the first on a tie; a
    zero one left), as :func:`dynshape.dynamics.canonical_sign`."""
    big = x if abs(x) >= abs(y) else y
    if big < 0:
        return -x, -y
    return x, y


@njit(cache=True, nogil=True, error_model="numpy")
def task_spread(P, tip, x, sigma, with_u, position, task, direction, umax, angle, along, across):
    """Per sample k of the states x (K, 2n) and covariances sigma (K, 2n, 2n) of a planar chain
    (table P, tip): the task point position (K, 2), task = J Sigma_qq J^T (K, 2, 2), its principal
    axis direction (K, 2) and, if ``with_u``, u_max (K, 2) (both in the canonical sign; else umax is
    read), the sign-free angle between them (K,) (NaN where the task covariance is zero), and the
    standard deviations along and across the path tangent (K,) each (NaN where the task speed is
    below 1e-9 m/s)."""
    K = x.shape[0]
    n = x.shape[1] // 2
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    J = np.empty((2, n))
    M = np.empty((n, n))
    X = np.empty((2, n))
    u = np.empty(2)
    JS = np.empty((2, n))
    t = np.empty((2, 2))
    for k in range(K):
        kin(P, tip, x[k, :n], Org, E)
        jac(tip, Org, J)
        position[k, 0] = Org[n, 0]
        position[k, 1] = Org[n, 1]
        for r in range(2):
            for c in range(n):
                acc = 0.0
                for i in range(n):
                    acc += J[r, i] * sigma[k, i, c]
                JS[r, c] = acc
        for r in range(2):
            for c in range(2):
                acc = 0.0
                for i in range(n):
                    acc += JS[r, i] * J[c, i]
                t[r, c] = acc
        a = t[0, 0]
        b = 0.5 * (t[0, 1] + t[1, 0])
        cc = t[1, 1]
        task[k, 0, 0] = a
        task[k, 0, 1] = b
        task[k, 1, 0] = b
        task[k, 1, 1] = cc
        if b == 0 and a == cc:
            dx, dy = 0.0, 1.0
        else:
            psi = 0.5 * math.atan2(2.0 * b, a - cc)
            dx, dy = _canonical(math.cos(psi), math.sin(psi))
        direction[k, 0] = dx
        direction[k, 1] = dy
        if with_u:
            u_max(P, Org, E, J, M, X, u)
            ux, uy = _canonical(u[0], u[1])
            umax[k, 0] = ux
            umax[k, 1] = uy
        else:
            ux, uy = umax[k, 0], umax[k, 1]
        trace = a + cc
        if trace <= 0:
            angle[k] = np.nan
        else:  # axis_angle(direction, u_max): 2 atan2(|a - b|, |a + b|) of the unit vectors
            na = math.sqrt(dx * dx + dy * dy)
            nb = math.sqrt(ux * ux + uy * uy)
            ax, ay = dx / na, dy / na
            bx, by = ux / nb, uy / nb
            if ax * bx + ay * by < 0:
                bx, by = -bx, -by
            angle[k] = 2.0 * math.atan2(math.sqrt((ax - bx) ** 2 + (ay - by) ** 2),
                                        math.sqrt((ax + bx) ** 2 + (ay + by) ** 2))
        vx = 0.0
        vy = 0.0
        for i in range(n):
            vx += J[0, i] * x[k, n + i]
            vy += J[1, i] * x[k, n + i]
        speed = math.sqrt(vx * vx + vy * vy)
        if speed > 1e-9:
            tx, ty = vx / speed, vy / speed
            al = tx * (a * tx + b * ty) + ty * (b * tx + cc * ty)
            along[k] = math.sqrt(max(al, 0.0))
            across[k] = math.sqrt(max(trace - al, 0.0))
        else:
            along[k] = np.nan
            across[k] = np.nan
