"""Compiled forward dynamics of a general serial chain, trial by trial (see :mod:`dynshape._kernels`).

World-frame recursive Newton-Euler for the bias torque h(q, qd) (gravity included), the
composite-rigid-body algorithm for M(q), and a Cholesky solve; revolute and prismatic joints with
any axes and placements.
"""

from __future__ import annotations

from numba import njit

from dynshape._kernel_math import FAST as _FAST
from dynshape._kernel_math import cholesky_solve as _cholesky_solve
from dynshape._kernel_math import sincos as _sincos

# -- general serial chain, trial by trial ----------------------------------------------------------
# Scratch S (n + 1, 62) per trial, columns: 0-8 R (world rotation of the joint frame), 9-11 o (joint
# origin), 12-14 z (world joint axis), 15-17 e (com - o), 18-26 I (world inertia about the com),
# 27-29 omega, 30-32 alpha, 33-35 f, 36-38 n (about the com), 39-41 h (composite first moment
# about o), 42-50 J (composite inertia about o), 51 composite mass, 52 bias torque, 53-61 the
# parent rotation times the placement; row n holds running values.


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, inline="always")
def _cross_into(S, i, col, a0, a1, a2, b0, b1, b2):
    S[i, col] = a1 * b2 - a2 * b1
    S[i, col + 1] = a2 * b0 - a0 * b2
    S[i, col + 2] = a0 * b1 - a1 * b0


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _chain_kin(kind, Rp, pp, axis, com, q, S):
    """World rotation, origin, axis and com offset of every joint frame (columns 0-17 of S)."""
    n = q.size
    for i in range(n):
        a0, a1, a2 = axis[i, 0], axis[i, 1], axis[i, 2]
        # A = R_parent Rp_i (columns 53-61), o_i = o_parent + R_parent pp_i
        for r in range(3):
            if i == 0:
                for c in range(3):
                    S[i, 53 + 3 * r + c] = Rp[i, r, c]
                S[i, 9 + r] = pp[i, r]
            else:
                p0, p1, p2 = S[i - 1, 3 * r], S[i - 1, 3 * r + 1], S[i - 1, 3 * r + 2]
                for c in range(3):
                    S[i, 53 + 3 * r + c] = p0 * Rp[i, 0, c] + p1 * Rp[i, 1, c] + p2 * Rp[i, 2, c]
                S[i, 9 + r] = S[i - 1, 9 + r] + p0 * pp[i, 0] + p1 * pp[i, 1] + p2 * pp[i, 2]
        for r in range(3):
            S[i, 12 + r] = S[i, 53 + 3 * r] * a0 + S[i, 54 + 3 * r] * a1 + S[i, 55 + 3 * r] * a2
        if kind[i] == 0:  # revolute: R = A Rot(axis, q) (Rodrigues)
            s, c = _sincos(q[i])
            t = 1.0 - c
            j00, j01, j02 = t * a0 * a0 + c, t * a0 * a1 - s * a2, t * a0 * a2 + s * a1
            j10, j11, j12 = t * a0 * a1 + s * a2, t * a1 * a1 + c, t * a1 * a2 - s * a0
            j20, j21, j22 = t * a0 * a2 - s * a1, t * a1 * a2 + s * a0, t * a2 * a2 + c
            for r in range(3):
                b0, b1, b2 = S[i, 53 + 3 * r], S[i, 54 + 3 * r], S[i, 55 + 3 * r]
                S[i, 3 * r] = b0 * j00 + b1 * j10 + b2 * j20
                S[i, 3 * r + 1] = b0 * j01 + b1 * j11 + b2 * j21
                S[i, 3 * r + 2] = b0 * j02 + b1 * j12 + b2 * j22
        else:  # prismatic: R = A, o += z q
            for r in range(3):
                for cc in range(3):
                    S[i, 3 * r + cc] = S[i, 53 + 3 * r + cc]
                S[i, 9 + r] += S[i, 12 + r] * q[i]
        for r in range(3):
            S[i, 15 + r] = S[i, 3 * r] * com[i, 0] + S[i, 3 * r + 1] * com[i, 1] + S[i, 3 * r + 2] * com[i, 2]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _chain_fd(kind, Rp, pp, axis, mass, com, Ic, grav, q, qd, tau, qdd, S, Mm):
    """qdd (n,) of a general serial chain; world-frame Newton-Euler (h) and composite bodies (M)."""
    n = q.size
    _chain_kin(kind, Rp, pp, axis, com, q, S)
    T = S[n]  # spare row: running parent quantities
    w, al, acc, op = T[0:3], T[3:6], T[6:9], T[9:12]
    F, N, hc, d = T[12:15], T[15:18], T[18:21], T[21:24]
    for r in range(3):
        w[r] = 0.0
        al[r] = 0.0
        acc[r] = -grav[r]
        op[r] = 0.0
        F[r] = 0.0
        N[r] = 0.0
        hc[r] = 0.0
    for i in range(n):
        z0, z1, z2 = S[i, 12], S[i, 13], S[i, 14]
        r0, r1, r2 = S[i, 9] - op[0], S[i, 10] - op[1], S[i, 11] - op[2]
        # a_i = a_p + al_p x r + w_p x (w_p x r)
        u0, u1, u2 = w[1] * r2 - w[2] * r1, w[2] * r0 - w[0] * r2, w[0] * r1 - w[1] * r0
        acc[0] += al[1] * r2 - al[2] * r1 + w[1] * u2 - w[2] * u1
        acc[1] += al[2] * r0 - al[0] * r2 + w[2] * u0 - w[0] * u2
        acc[2] += al[0] * r1 - al[1] * r0 + w[0] * u1 - w[1] * u0
        v = qd[i]
        c0, c1, c2 = w[1] * z2 - w[2] * z1, w[2] * z0 - w[0] * z2, w[0] * z1 - w[1] * z0  # w_p x z
        if kind[i] == 0:
            al[0] += c0 * v
            al[1] += c1 * v
            al[2] += c2 * v
            w[0] += z0 * v
            w[1] += z1 * v
            w[2] += z2 * v
        else:
            acc[0] += 2.0 * c0 * v
            acc[1] += 2.0 * c1 * v
            acc[2] += 2.0 * c2 * v
        for r in range(3):
            op[r] = S[i, 9 + r]
            S[i, 27 + r] = w[r]
            S[i, 30 + r] = al[r]
        e0, e1, e2 = S[i, 15], S[i, 16], S[i, 17]
        u0, u1, u2 = w[1] * e2 - w[2] * e1, w[2] * e0 - w[0] * e2, w[0] * e1 - w[1] * e0
        m = mass[i]
        S[i, 33] = m * (acc[0] + al[1] * e2 - al[2] * e1 + w[1] * u2 - w[2] * u1)
        S[i, 34] = m * (acc[1] + al[2] * e0 - al[0] * e2 + w[2] * u0 - w[0] * u2)
        S[i, 35] = m * (acc[2] + al[0] * e1 - al[1] * e0 + w[0] * u1 - w[1] * u0)
        # world inertia I = R Ic R^T, then n = I al + w x (I w)
        for r in range(3):
            for c in range(3):
                acc_rc = 0.0
                for a in range(3):
                    ra = S[i, 3 * r + a]
                    acc_rc += ra * (Ic[i, a, 0] * S[i, 3 * c] + Ic[i, a, 1] * S[i, 3 * c + 1]
                                    + Ic[i, a, 2] * S[i, 3 * c + 2])
                S[i, 18 + 3 * r + c] = acc_rc
        iw0 = S[i, 18] * w[0] + S[i, 19] * w[1] + S[i, 20] * w[2]
        iw1 = S[i, 21] * w[0] + S[i, 22] * w[1] + S[i, 23] * w[2]
        iw2 = S[i, 24] * w[0] + S[i, 25] * w[1] + S[i, 26] * w[2]
        for r in range(3):
            S[i, 36 + r] = S[i, 18 + 3 * r] * al[0] + S[i, 19 + 3 * r] * al[1] + S[i, 20 + 3 * r] * al[2]
        S[i, 36] += w[1] * iw2 - w[2] * iw1
        S[i, 37] += w[2] * iw0 - w[0] * iw2
        S[i, 38] += w[0] * iw1 - w[1] * iw0
    # backward: net force F and moment N about o_i; composite mass, first moment and inertia
    mc = 0.0
    for i in range(n - 1, -1, -1):
        for r in range(3):
            d[r] = S[i + 1, 9 + r] - S[i, 9 + r] if i < n - 1 else 0.0
        e0, e1, e2 = S[i, 15], S[i, 16], S[i, 17]
        f0, f1, f2 = S[i, 33], S[i, 34], S[i, 35]
        N[0] += S[i, 36] + e1 * f2 - e2 * f1 + d[1] * F[2] - d[2] * F[1]
        N[1] += S[i, 37] + e2 * f0 - e0 * f2 + d[2] * F[0] - d[0] * F[2]
        N[2] += S[i, 38] + e0 * f1 - e1 * f0 + d[0] * F[1] - d[1] * F[0]
        F[0] += f0
        F[1] += f1
        F[2] += f2
        z0, z1, z2 = S[i, 12], S[i, 13], S[i, 14]
        if kind[i] == 0:
            S[i, 52] = z0 * N[0] + z1 * N[1] + z2 * N[2]
        else:
            S[i, 52] = z0 * F[0] + z1 * F[1] + z2 * F[2]
        # shift the composite from o_{i+1} to o_i, then add body i
        dh = d[0] * hc[0] + d[1] * hc[1] + d[2] * hc[2]
        dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        ee = e0 * e0 + e1 * e1 + e2 * e2
        m = mass[i]
        for r in range(3):
            er = S[i, 15 + r]
            for c in range(3):
                eye = 1.0 if r == c else 0.0
                prev = S[i + 1, 42 + 3 * r + c] if i < n - 1 else 0.0
                S[i, 42 + 3 * r + c] = prev + (
                    2.0 * dh * eye - (d[r] * hc[c] + hc[r] * d[c]) + mc * (dd * eye - d[r] * d[c])
                    + S[i, 18 + 3 * r + c] + m * (ee * eye - er * S[i, 15 + c]))
        for r in range(3):
            hc[r] += mc * d[r] + m * S[i, 15 + r]
            S[i, 39 + r] = hc[r]
        mc += m
        S[i, 51] = mc
    # mass matrix: column j from the momentum (p, L about o_j) of the composite j under unit motion
    for j in range(n):
        z0, z1, z2 = S[j, 12], S[j, 13], S[j, 14]
        h0, h1, h2 = S[j, 39], S[j, 40], S[j, 41]
        if kind[j] == 0:
            p0, p1, p2 = z1 * h2 - z2 * h1, z2 * h0 - z0 * h2, z0 * h1 - z1 * h0
            L0 = S[j, 42] * z0 + S[j, 43] * z1 + S[j, 44] * z2
            L1 = S[j, 45] * z0 + S[j, 46] * z1 + S[j, 47] * z2
            L2 = S[j, 48] * z0 + S[j, 49] * z1 + S[j, 50] * z2
        else:
            mj = S[j, 51]
            p0, p1, p2 = mj * z0, mj * z1, mj * z2
            L0, L1, L2 = h1 * z2 - h2 * z1, h2 * z0 - h0 * z2, h0 * z1 - h1 * z0
        for i in range(j + 1):
            y0, y1, y2 = S[i, 12], S[i, 13], S[i, 14]
            if kind[i] == 0:
                D0, D1, D2 = S[j, 9] - S[i, 9], S[j, 10] - S[i, 10], S[j, 11] - S[i, 11]
                m0 = L0 + D1 * p2 - D2 * p1
                m1 = L1 + D2 * p0 - D0 * p2
                m2 = L2 + D0 * p1 - D1 * p0
                Mm[i, j, 0] = y0 * m0 + y1 * m1 + y2 * m2
            else:
                Mm[i, j, 0] = y0 * p0 + y1 * p1 + y2 * p2
    for i in range(n):
        qdd[i, 0] = tau[i] - S[i, 52]
    _cholesky_solve(Mm, qdd, 1)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def chain_fd_lanes(kind, Rp, pp, axis, mass, com, Ic, grav, q, qd, tau, qdd, nl, S, Mm, v):
    """:func:`_chain_fd` for lanes [0, nl) of q, qd, tau, qdd (n, L); v (4, n, 1) scratch."""
    n = q.shape[0]
    for ln in range(nl):
        for i in range(n):
            v[0, i, 0] = q[i, ln]
            v[1, i, 0] = qd[i, ln]
            v[2, i, 0] = tau[i, ln]
        _chain_fd(kind, Rp, pp, axis, mass, com, Ic, grav, v[0, :, 0], v[1, :, 0], v[2, :, 0], v[3], S, Mm)
        for i in range(n):
            qdd[i, ln] = v[3, i, 0]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def chain_tip(kind, Rp, pp, axis, com, tip, q, nl, S, v, out, b0, k, axes):
    """Task point of lanes [0, nl) into out[b0 + ln, k, :]; tip = (joint, x, y, z) in its frame."""
    n = q.shape[0]
    tj = int(tip[0])
    for ln in range(nl):
        for i in range(n):
            v[0, i, 0] = q[i, ln]
        _chain_kin(kind, Rp, pp, axis, com, v[0, :, 0], S)
        for a in range(axes.size):
            r = axes[a]
            out[b0 + ln, k, a] = (S[tj, 9 + r] + S[tj, 3 * r] * tip[1] + S[tj, 3 * r + 1] * tip[2]
                                 + S[tj, 3 * r + 2] * tip[3])
