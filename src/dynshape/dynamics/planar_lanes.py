"""The planar chain's forward dynamics and task point, vectorised over a block of lanes.

Every per-trial quantity is an array (..., L) with the trial ("lane") innermost, and each arithmetic
statement is a loop over the lanes, so LLVM turns it into SIMD code. Closed-form O(n) recursions in
world coordinates: Newton-Euler for the bias torque h(q, qd) (gravity included) and composite
bodies for M(q), then a lane-wise Cholesky solve; sin/cos from :func:`dynshape.dynamics.lane_math.sincos`.
The parameter table is the planar chain's one layout (:data:`dynshape.dynamics.chain.PLANAR_ROWS`).
Angles in [rad], lengths in [m], torques in [N m].
"""

from __future__ import annotations

from numba import njit

from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import cholesky_solve as _cholesky_solve
from dynshape.dynamics.lane_math import sincos as _sincos

__all__ = ["planar_fd", "planar_tip"]

# -- planar chain, lane-vectorised -----------------------------------------------------------------
# P rows: 0 theta0 (placement angle), 1-2 link vector to the next joint (x, y) in the joint frame
# (zero for the last joint), 3-4 centre of mass (x, y), 5 mass, 6 constant part of the composite
# inertia K_i = I_zz + m |c|^2 + M_{i+1} |l|^2, 7 composite mass of the joints after i, M_{i+1},
# 8-9 the first joint's origin (x, y) in the world (column 0 only).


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
    _cholesky_solve(M, qdd, nl)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def planar_tip(P, tip, q, nl, W, out):
    """Task point (x, y, z) of lanes [0, nl) into out (3, L) [m]; tip = (joint, x, y, z)."""
    ang, ox, oy = W[0][0], out[0], out[1]
    tj = int(tip[0])
    x0, y0 = P[8, 0], P[9, 0]
    for ln in range(nl):
        ang[ln] = 0.0
        ox[ln] = x0
        oy[ln] = y0
        out[2, ln] = tip[3]
    for i in range(tj + 1):
        th = P[0, i]
        px, py = (tip[1], tip[2]) if i == tj else (P[1, i], P[2, i])
        for ln in range(nl):
            a = ang[ln] + th + q[i, ln]
            ang[ln] = a
            s, c = _sincos(a)
            ox[ln] += c * px - s * py
            oy[ln] += s * px + c * py
