"""Reference copy of the generic lane-vectorised planar RK4 step, which the library no longer has.

Once the simulator's path for planar chains of any length (``dynshape.dynamics.planar_lanes`` and the
planar step of ``dynshape.simulation._rollout``); no arm took it any more (the reference arm takes
the unrolled 3-joint step of :mod:`dynshape.simulation._planar3_rk4`, every other arm the general
chain's), so it lives on here only as the oracle the unrolled step is checked against
(``test_numba_engine``) and timed against (``benchmarks/planar3_step.py``). Every per-trial quantity
is an array (..., L), the trial ("lane") innermost; closed-form O(n) recursions in world
coordinates: Newton-Euler for the bias torque h(q, qd) (gravity included) and composite bodies for
M(q), then a lane-wise Cholesky solve. Angles [rad], lengths [m], torques [N m], the step [s].
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import sincos as _sincos

__all__ = ["planar_fd", "rk4_planar"]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def cholesky_solve(M, b, nl):
    """Solve M x = b in place (x in b) for SPD M (n, n, L) given by its upper triangle."""
    n = M.shape[0]
    for j in range(n):
        for k in range(j):
            for ln in range(nl):
                M[j, j, ln] -= M[k, j, ln] * M[k, j, ln]
        for ln in range(nl):
            M[j, j, ln] = np.sqrt(M[j, j, ln])
        for i in range(j + 1, n):
            for k in range(j):
                for ln in range(nl):
                    M[j, i, ln] -= M[k, j, ln] * M[k, i, ln]
            for ln in range(nl):
                M[j, i, ln] /= M[j, j, ln]
    for j in range(n):  # R^T y = b
        for k in range(j):
            for ln in range(nl):
                b[j, ln] -= M[k, j, ln] * b[k, ln]
        for ln in range(nl):
            b[j, ln] /= M[j, j, ln]
    for j in range(n - 1, -1, -1):  # R x = y
        for k in range(j + 1, n):
            for ln in range(nl):
                b[j, ln] -= M[j, k, ln] * b[k, ln]
        for ln in range(nl):
            b[j, ln] /= M[j, j, ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def planar_fd(P, g2, q, qd, tau, qdd, nl, W, M):
    """qdd (n, L) of the planar chain for q, qd, tau (n, L); scratch W (13, n + 1, L), M (n, n, L)."""
    n = q.shape[0]
    cs, dx, dy, ex, ey, om = W[0], W[1], W[2], W[3], W[4], W[5]
    fx, fy, h, jc, sx, sy, acc = W[6], W[7], W[8], W[9], W[10], W[11], W[12]
    ax, ay = acc[0], acc[1]
    for ln in range(nl):  # the empty subtree after the last joint
        fx[n, ln] = 0.0
        fy[n, ln] = 0.0
        h[n, ln] = 0.0
        jc[n, ln] = 0.0
        sx[n, ln] = 0.0
        sy[n, ln] = 0.0
        om[n, ln] = 0.0
        cs[n, ln] = 0.0
    # absolute angles (cs) and absolute rates (om): running sums from the base (row n is zero)
    for i in range(n):
        th = P[0, i]
        for ln in range(nl):
            cs[i, ln] = cs[i - 1, ln] + th + q[i, ln]
            om[i, ln] = om[i - 1, ln] + qd[i, ln]
    for i in range(n):
        lx, ly, cx, cy = P[1, i], P[2, i], P[3, i], P[4, i]
        for ln in range(nl):
            s, c = _sincos(cs[i, ln])
            dx[i, ln] = c * lx - s * ly
            dy[i, ln] = s * lx + c * ly
            ex[i, ln] = c * cx - s * cy
            ey[i, ln] = s * cx + c * cy
    # forward: joint-origin acceleration at qdd = 0 from the base acceleration -g; f = m a_com
    for ln in range(nl):
        ax[ln] = -g2[0]
        ay[ln] = -g2[1]
    for i in range(n):
        m = P[5, i]
        for ln in range(nl):
            w2 = om[i, ln] * om[i, ln]
            fx[i, ln] = m * (ax[ln] - w2 * ex[i, ln])
            fy[i, ln] = m * (ay[ln] - w2 * ey[i, ln])
            ax[ln] -= w2 * dx[i, ln]
            ay[ln] -= w2 * dy[i, ln]
    # backward: bias torque h, net subtree force (f <- F), composite first moment S and inertia J
    for i in range(n - 1, -1, -1):
        m, kk, mnext = P[5, i], P[6, i], P[7, i]
        for ln in range(nl):
            h[i, ln] = (ex[i, ln] * fy[i, ln] - ey[i, ln] * fx[i, ln]
                       + dx[i, ln] * fy[i + 1, ln] - dy[i, ln] * fx[i + 1, ln] + h[i + 1, ln])
            fx[i, ln] += fx[i + 1, ln]
            fy[i, ln] += fy[i + 1, ln]
            jc[i, ln] = kk + jc[i + 1, ln] + 2.0 * (dx[i, ln] * sx[i + 1, ln] + dy[i, ln] * sy[i + 1, ln])
            sx[i, ln] = m * ex[i, ln] + sx[i + 1, ln] + mnext * dx[i, ln]
            sy[i, ln] = m * ey[i, ln] + sy[i + 1, ln] + mnext * dy[i, ln]
    # mass matrix (upper triangle): M_ij = J_j + (o_j - o_i) . S_j for i <= j
    for j in range(n):
        for ln in range(nl):
            M[j, j, ln] = jc[j, ln]
            ax[ln] = 0.0
            ay[ln] = 0.0
        for i in range(j - 1, -1, -1):
            for ln in range(nl):
                ax[ln] += dx[i, ln]
                ay[ln] += dy[i, ln]
                M[i, j, ln] = jc[j, ln] + ax[ln] * sx[j, ln] + ay[ln] * sy[j, ln]
    for i in range(n):
        for ln in range(nl):
            qdd[i, ln] = tau[i, ln] - h[i, ln]
    cholesky_solve(M, qdd, nl)
@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _stage_torque(base, brk, damping, limits, qd, out, nl):
    n = base.shape[0]
    for i in range(n):
        c, lim = damping[i], limits[i]
        for ln in range(nl):
            out[i, ln] = base[i, ln] + brk[ln] * min(max(-c * qd[i, ln], -lim), lim)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def rk4_planar(P, g2, h, x, v, base, brk, damping, limits, nl, R, W, M):
    """One RK4 step of length h [s] of the planar chain in place on x, v (n, L), as MuJoCo's
    mj_RungeKutta does it: controls held, the damper re-evaluated at every stage. R (11, n, L) scratch."""
    n = x.shape[0]
    xs, vs, tq = R[0], R[1], R[2]
    kq = (R[3], R[4], R[5], R[6])
    kv = (R[7], R[8], R[9], R[10])
    for st in range(4):
        if st == 0:
            for i in range(n):
                for ln in range(nl):
                    xs[i, ln] = x[i, ln]
                    vs[i, ln] = v[i, ln]
        else:
            a = 1.0 if st == 3 else 0.5
            pq, pv = kq[st - 1], kv[st - 1]
            for i in range(n):
                for ln in range(nl):
                    xs[i, ln] = x[i, ln] + h * (a * pq[i, ln])
                    vs[i, ln] = v[i, ln] + h * (a * pv[i, ln])
        cq = kq[st]
        for i in range(n):
            for ln in range(nl):
                cq[i, ln] = vs[i, ln]
        _stage_torque(base, brk, damping, limits, vs, tq, nl)
        planar_fd(P, g2, xs, vs, tq, kv[st], nl, W, M)
    sixth, third = 1.0 / 6.0, 1.0 / 3.0
    for i in range(n):
        for ln in range(nl):
            dq = kq[0][i, ln] * sixth + kq[1][i, ln] * third + kq[2][i, ln] * third + kq[3][i, ln] * sixth
            dv = kv[0][i, ln] * sixth + kv[1][i, ln] * third + kv[2][i, ln] * third + kv[3][i, ln] * sixth
            x[i, ln] += dq * h
            v[i, ln] += dv * h
