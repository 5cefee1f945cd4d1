"""Compiled bounded Newton projection of :mod:`dynshape.planning.ik` for general serial chains.

:func:`bounded_newton` is the NumPy ``ik._bounded_newton`` row by row, with the task point and
Jacobian from :func:`~dynshape.dynamics.chain_eval.chain_kinematics` and the damped normal equations
(m x m, symmetric positive definite) solved by Cholesky: the same iterates to rounding. Phase 1's
descent calls it thousands of times on one configuration, where NumPy's per-call overhead was
the cost. Inputs are trusted float64 arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_eval import chain_kinematics
from dynshape.dynamics.lane_math import chol, chol_subst

__all__ = ["bounded_newton"]


@njit(cache=True, nogil=True, error_model="numpy")
def bounded_newton(T, q, target, lower, upper, tol, max_iterations, movable, max_step, out, done):
    """Project each row of q (K, n) [rad] onto target (m,) [m] inside [lower, upper] into out (K, n);
    done (K,) whether it converged (|p - target| < tol [m]). ``movable`` (n,) the joints that may
    move, ``max_step`` [rad] the trust region of one step. See ``ik._bounded_newton``."""
    K, n = q.shape
    m = target.shape[0]
    Q1 = np.empty((1, n))
    P = np.empty((1, m))
    J = np.empty((1, m, n))
    err = np.empty(m)
    A = np.empty((m, m))
    rhs = np.empty(m)
    dq = np.empty(n)
    free = np.empty(n, dtype=np.bool_)
    for r in range(K):
        for i in range(n):
            Q1[0, i] = min(max(q[r, i], lower[i]), upper[i])
        done[r] = False
        for _ in range(max_iterations + 1):
            chain_kinematics(T, Q1[0], P[0], J[0])
            s = 0.0
            for a in range(m):
                err[a] = target[a] - P[0, a]
                s += err[a] * err[a]
            norm = math.sqrt(s)
            if norm < tol:
                done[r] = True
                break
            lam = norm * norm + 1e-10
            for i in range(n):
                free[i] = movable[i]
            for _ in range(n):  # active set: hold the joints a step would push out of the limits
                for a in range(m):
                    for b in range(m):
                        s = 0.0
                        for i in range(n):
                            if free[i]:
                                s += J[0, a, i] * J[0, b, i]
                        A[a, b] = s + (lam if a == b else 0.0)
                rhs[:] = err
                chol(A)  # A = J J^T + lam I, SPD
                chol_subst(A, rhs)
                pushed = False
                for i in range(n):
                    s = 0.0
                    if free[i]:
                        for a in range(m):
                            s += J[0, a, i] * rhs[a]
                    dq[i] = s
                for i in range(n):
                    qi = Q1[0, i]
                    if free[i] and ((qi <= lower[i] and dq[i] < 0.0) or (qi >= upper[i] and dq[i] > 0.0)):
                        free[i] = False
                        pushed = True
                if not pushed:
                    break
            big = 0.0
            for i in range(n):
                big = max(big, abs(dq[i]))
            scale = min(1.0, max_step / max(big, 1e-300))
            for i in range(n):
                Q1[0, i] = min(max(Q1[0, i] + dq[i] * scale, lower[i]), upper[i])
        for i in range(n):
            out[r, i] = Q1[0, i]
