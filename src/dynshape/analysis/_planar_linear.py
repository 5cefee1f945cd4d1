"""The plant's RK4 step and its Jacobians for a planar chain, compiled (the covariance's fast path).

:func:`linearise_planar` rolls the noise-free RK4 step (torque held, the plant's own step) along a
nominal and returns, for every step, F = df/dx and G = df/dtau chained through the four stages,
exactly as :func:`dynshape.analysis.covariance._rk4_jacobians` chains Pinocchio's ABA derivatives.
The forward-dynamics derivatives come from the inverse dynamics: tau_ID(q, q', a(q, q', tau)) = tau,
so ``da/dq = -M^-1 dtau_ID/dq``, ``da/dq' = -M^-1 dtau_ID/dq'`` (both at fixed a) and
``da/dtau = M^-1``. ``dtau_ID`` is the forward-mode (tangent) derivative of the planar Newton-Euler
recursion of :func:`dynshape.dynamics.planar.rnea`, differentiated by hand: exact to rounding,
unlike finite differences, and one O(n) sweep per direction (2n directions per stage).

:func:`rollout_planar` is the same step without the derivatives. Beside them, two compiled loops of
plain linear algebra that serve any arm: :func:`propagate_white` (the covariance recursion) and
:func:`flow_columns` (the hit prediction's timing regression). The kernels take trusted float64
arrays and the planar table of :func:`dynshape.dynamics.planar.planar_chain`; angles [rad], torques
[N m], the step [s].
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.analysis._planar3_linear import scratch3
from dynshape.analysis._planar3_split import linearise3, roll3
from dynshape.dynamics.friction import friction_slope
from dynshape.dynamics.lane_math import chol_subst, rk4_increment
from dynshape.dynamics.planar import fd, kin

__all__ = ["flow_columns", "linearise_planar", "propagate_white", "rollout_planar", "scratch"]


@njit(cache=True, nogil=True, error_model="numpy")
def _rnea_tangent(P, g, Org, E, qd, qdd, j, dOrg, dE, T, out):
    """d tau_ID (n,) along direction j of (q, q') (j < n: q_j, else q'_{j-n}), qdd held fixed, joint
    friction included (its slope, :func:`dynshape.dynamics.friction.friction_slope`); scratch dOrg
    (n, 2), dE (n, 2), T (5, n)."""
    n = qd.shape[0]
    jq = j if j < n else n + 1  # the first joint whose absolute angle moves
    # tangents of the joint origins and centre-of-mass offsets: d(R v) = d(angle) perp(R v)
    dOrg[0, 0] = 0.0
    dOrg[0, 1] = 0.0
    for i in range(n):
        if i > 0:
            dang = 1.0 if i - 1 >= jq else 0.0
            lx = Org[i, 0] - Org[i - 1, 0]
            ly = Org[i, 1] - Org[i - 1, 1]
            dOrg[i, 0] = dOrg[i - 1, 0] - dang * ly
            dOrg[i, 1] = dOrg[i - 1, 1] + dang * lx
        dang = 1.0 if i >= jq else 0.0
        dE[i, 0] = -dang * E[i, 1]
        dE[i, 1] = dang * E[i, 0]
    # forward sweep (values and tangents), then the backward one, as in rnea
    w = 0.0
    dw = 0.0
    al = 0.0
    dax = 0.0
    day = 0.0
    fx, fy, dfx, dfy, alpha = T[0], T[1], T[2], T[3], T[4]
    ax = -g[0]  # the base accelerates against gravity, as in rnea
    ay = -g[1]
    for i in range(n):
        if i > 0:
            dx = Org[i, 0] - Org[i - 1, 0]
            dy = Org[i, 1] - Org[i - 1, 1]
            ddx = dOrg[i, 0] - dOrg[i - 1, 0]
            ddy = dOrg[i, 1] - dOrg[i - 1, 1]
            dax += -al * ddy - 2.0 * w * dw * dx - w * w * ddx
            day += al * ddx - 2.0 * w * dw * dy - w * w * ddy
            ax += -al * dy - w * w * dx
            ay += al * dx - w * w * dy
        w += qd[i]
        if j - n == i:
            dw += 1.0
        al += qdd[i]
        alpha[i] = al
        m = P[5, i]
        fx[i] = m * (ax - al * E[i, 1] - w * w * E[i, 0])
        fy[i] = m * (ay + al * E[i, 0] - w * w * E[i, 1])
        dfx[i] = m * (dax - al * dE[i, 1] - 2.0 * w * dw * E[i, 0] - w * w * dE[i, 0])
        dfy[i] = m * (day + al * dE[i, 0] - 2.0 * w * dw * E[i, 1] - w * w * dE[i, 1])
    dmom = 0.0
    sfx = 0.0
    sfy = 0.0
    dsfx = 0.0
    dsfy = 0.0
    for i in range(n - 1, -1, -1):
        dmom += dE[i, 0] * fy[i] + E[i, 0] * dfy[i] - dE[i, 1] * fx[i] - E[i, 1] * dfx[i]
        if i < n - 1:
            dx = Org[i + 1, 0] - Org[i, 0]
            dy = Org[i + 1, 1] - Org[i, 1]
            ddx = dOrg[i + 1, 0] - dOrg[i, 0]
            ddy = dOrg[i + 1, 1] - dOrg[i, 1]
            dmom += ddx * sfy + dx * dsfy - ddy * sfx - dy * dsfx
        sfx += fx[i]
        sfy += fy[i]
        dsfx += dfx[i]
        dsfy += dfy[i]
        out[i] = dmom
    if j >= n:  # the joint friction's slope (its armature term is constant at fixed qdd)
        i = j - n
        if P[12, i] != 0.0 or P[13, i] != 0.0:
            out[i] += friction_slope(qd[i], P[12, i], P[13, i], P[14, i])


@njit(cache=True, nogil=True, error_model="numpy")
def _stage(P, g, tip, q, v, u, Org, E, M, W, a, jac, A, B, dOrg, dE, T, col):
    """Acceleration a (n,) at (q, v) under torque u and, if ``jac``, the stage's state
    matrix A (2n, 2n) = [[0, I], [da/dq, da/dv]] and input matrix B (2n, n) = [[0], [M^-1]]."""
    n = q.shape[0]
    kin(P, tip, q, Org, E)
    fd(P, g, Org, E, v, u, M, W, a)  # leaves the Cholesky factor of M(q) in M
    if not jac:
        return
    for r in range(2 * n):
        for c in range(2 * n):
            A[r, c] = 0.0
    for i in range(n):
        A[i, n + i] = 1.0
    for j in range(n):  # B = [[0], [M^-1]], column by column from the Cholesky factor
        for i in range(n):
            col[i] = 1.0 if i == j else 0.0
        chol_subst(M, col)
        for i in range(n):
            B[i, j] = 0.0
            B[n + i, j] = col[i]
    for j in range(2 * n):  # da/dx_j = -M^-1 dtau_ID/dx_j, M^-1 from B (no second solve per column)
        _rnea_tangent(P, g, Org, E, v, a, j, dOrg, dE, T, col)
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc -= B[n + i, k] * col[k]
            A[n + i, j] = acc


@njit(cache=True, nogil=True, error_model="numpy")
def _step(P, g, tip, q, v, u, h, F, G, S):
    """One RK4 step (q, v updated in place); with F (2n, 2n), G (2n, n) not empty also its
    Jacobians. Returns whether the new state is finite. S: the scratch tuple of :func:`_scratch`."""
    Org, E, M, W, a, A, B, dOrg, dE, col, qs, vs, acc, vel, kx, ku, T = S
    n = q.shape[0]
    n2 = 2 * n
    jac = F.shape[0] > 0
    for i in range(n):
        qs[i] = q[i]
        vs[i] = v[i]
    for st in range(4):
        _stage(P, g, tip, qs, vs, u, Org, E, M, W, a, jac, A[st], B[st], dOrg, dE, T, col)
        for i in range(n):
            vel[st, i] = vs[i]
            acc[st, i] = a[i]
        if jac:  # kx_st = A_st (I + c kx_{st-1}), ku_st = A_st c ku_{st-1} + B_st
            c = 0.0 if st == 0 else (h if st == 3 else 0.5 * h)
            # A's top rows are [0, I]: only the bottom rows [da/dq, da/dv] need a product
            for r in range(n2):
                k0 = n + r if r < n else 0
                k1 = n + r + 1 if r < n else n2
                for cc in range(n2):
                    if st == 0:
                        kx[st, r, cc] = A[st, r, cc]
                    else:
                        s = A[st, r, cc]
                        for k in range(k0, k1):
                            s += A[st, r, k] * (c * kx[st - 1, k, cc])
                        kx[st, r, cc] = s
                for cc in range(n):
                    s = B[st, r, cc]
                    if st > 0:
                        for k in range(k0, k1):
                            s += A[st, r, k] * (c * ku[st - 1, k, cc])
                    ku[st, r, cc] = s
        if st < 3:
            c = h if st == 2 else 0.5 * h
            for i in range(n):
                qs[i] = q[i] + c * vel[st, i]
                vs[i] = v[i] + c * acc[st, i]
    finite = True
    for i in range(n):
        q[i] = q[i] + rk4_increment(h, vel[0, i], vel[1, i], vel[2, i], vel[3, i])
        v[i] = v[i] + rk4_increment(h, acc[0, i], acc[1, i], acc[2, i], acc[3, i])
        finite = finite and np.isfinite(q[i]) and np.isfinite(v[i])
    if jac:
        for r in range(n2):
            for cc in range(n2):
                F[r, cc] = (1.0 if r == cc else 0.0) + rk4_increment(h, kx[0, r, cc], kx[1, r, cc],
                                                                     kx[2, r, cc], kx[3, r, cc])
            for cc in range(n):
                G[r, cc] = rk4_increment(h, ku[0, r, cc], ku[1, r, cc], ku[2, r, cc], ku[3, r, cc])
    return finite


@njit(cache=True, nogil=True, error_model="numpy")
def _scratch(n):
    n2 = 2 * n
    return (np.empty((n + 1, 2)), np.empty((n, 2)), np.empty((n, n)), np.empty((4, n)), np.empty(n),
            np.empty((4, n2, n2)), np.empty((4, n2, n)), np.empty((n, 2)), np.empty((n, 2)), np.empty(n),
            np.empty(n), np.empty(n), np.empty((4, n)), np.empty((4, n)), np.empty((4, n2, n2)),
            np.empty((4, n2, n)), np.empty((5, n)))


def scratch(n: int, unroll: bool = True) -> tuple:
    """The scratch pair (S, S3) of :func:`linearise_planar` and :func:`rollout_planar` for an n-joint
    chain: a 3-joint chain takes the unrolled step of :mod:`._planar3_linear` (S3 = its scratch,
    S = None) unless ``unroll`` is False, any other chain the generic loops (S3 = None). The kernels
    compile only the path whose scratch is not None (numba drops the branch of a None argument), so
    the reference arm's first run does not compile the generic loops."""
    if unroll and n == 3:
        return None, scratch3()
    return _scratch(n), None


@njit(cache=True, nogil=True, error_model="numpy")
def _put_state(x, k, q, v):
    """Row k of the states x (K, 2n) <- (q, v). Element by element: a slice assignment would compile
    numba's shape-mismatch message (string formatting, seconds of a first run's compile)."""
    n = q.shape[0]
    for i in range(n):
        x[k, i] = q[i]
        x[k, n + i] = v[i]


@njit(cache=True, nogil=True, error_model="numpy")
def linearise_planar(P, g, x0, tau_hold, h, p, x, F, G, S, S3):
    """Roll S = (K - 1) p RK4 steps from x0 (2n,) under tau_hold (K - 1, n), step s holding
    tau_hold[s // p]; fill the states x (K, 2n) at every p-th step, F (S, 2n, 2n), G (S, 2n, n).
    Returns -1, or the first step whose result is not finite. (S, S3): :func:`scratch` (same
    numbers either way)."""
    if S3 is not None:  # the nominal, then the Jacobians vectorised across steps (same numbers as step3)
        return linearise3(P, g, x0, tau_hold, h, p, x, F, G)
    n = x0.shape[0] // 2
    tip = np.zeros(3)
    q = x0[:n].copy()
    v = x0[n:].copy()
    _put_state(x, 0, q, v)
    for s in range(F.shape[0]):
        u = tau_hold[s // p]
        ok = True
        if S is not None:  # numba drops the branch of a None argument
            ok = _step(P, g, tip, q, v, u, h, F[s], G[s], S)
        if not ok:
            return s
        if (s + 1) % p == 0:
            _put_state(x, (s + 1) // p, q, v)
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def rollout_planar(P, g, x0, tau_hold, h, p, s0, s1, out, S, S3):
    """RK4 steps s0 .. s1 - 1 (s0 a multiple of p) from x0 (2n,); out (1 + (s1 - s0) // p, 2n) gets
    x0 and the state after every p-th step ((S, S3) as in :func:`linearise_planar`)."""
    n = x0.shape[0] // 2
    tip = np.zeros(3)
    none2 = np.empty((0, 0))
    q = x0[:n].copy()
    v = x0[n:].copy()
    _put_state(out, 0, q, v)
    for s in range(s0, s1):
        if S3 is not None:  # step3's numbers, without its Jacobian branches
            roll3(P, g, q, v, tau_hold[s // p], h, S3[5], S3[6])
        if S is not None:
            _step(P, g, tip, q, v, tau_hold[s // p], h, none2, none2, S)
        if (s + 1) % p == 0:
            _put_state(out, (s + 1 - s0) // p, q, v)


@njit(cache=True, nogil=True, error_model="numpy")
def propagate_white(F, GWGt, p, out):
    """Sigma_{s+1} = F_s Sigma_s F_s^T + GWGt_s from zero; out (S // p + 1, 2n, 2n) every p-th step."""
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
                    out[k, r, c] = sigma[r, c]


@njit(cache=True, nogil=True, error_model="numpy")
def flow_columns(F, sigma, p, k_star, c, out):
    """m_k = cov(x_k, c^T x_{k*}) (K, 2n) from the step Jacobians F (S, 2n, 2n) and the sample
    covariances sigma (K, 2n, 2n): forward m_{k+1} = Phi_k m_k after k*, backward
    Sigma_k Phi(k*, k)^T c before it (any arm: plain linear algebra)."""
    K, n2 = out.shape
    v = np.empty(n2)
    w = np.empty(n2)
    for r in range(n2):
        acc = 0.0
        for k in range(n2):
            acc += sigma[k_star, r, k] * c[k]
        out[k_star, r] = acc
    for r in range(n2):
        v[r] = out[k_star, r]
    for k in range(k_star, K - 1):
        for s in range(k * p, (k + 1) * p):
            for r in range(n2):
                acc = 0.0
                for j in range(n2):
                    acc += F[s, r, j] * v[j]
                w[r] = acc
            for r in range(n2):
                v[r] = w[r]
        for r in range(n2):
            out[k + 1, r] = v[r]
    for r in range(n2):
        v[r] = c[r]
    for k in range(k_star - 1, -1, -1):
        for s in range((k + 1) * p - 1, k * p - 1, -1):
            for r in range(n2):
                acc = 0.0
                for j in range(n2):
                    acc += F[s, j, r] * v[j]
                w[r] = acc
            for r in range(n2):
                v[r] = w[r]
        for r in range(n2):
            acc = 0.0
            for j in range(n2):
                acc += sigma[k, r, j] * v[j]
            out[k, r] = acc
