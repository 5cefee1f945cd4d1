"""Compiled kinematics, M, g, G = dg/dq and u_max of a general serial chain, one configuration at a time.

What the planner asks of a non-planar arm (the UR5, the Panda, ...) thousands of times, in one compiled
call per batch instead of a Python loop over Pinocchio: the task point and Jacobian, the mass matrix
(composite rigid bodies), the gravity torque and its derivative (closed form, below), and eq. (2)'s
output matrix N with its top left singular vector (one-sided Jacobi, accurate to rounding).

The chain is one table (:func:`chain_table`), so a call unboxes few arrays: rows 0..n-1 are the joints
(column 0 the kind, 0 revolute / 1 prismatic; 1-9 the placement rotation in the parent's frame,
row-major; 10-12 its translation [m]; 13-15 the unit axis in the joint frame; 16 the body mass [kg];
17-19 its centre of mass [m] and 20-28 its inertia about it [kg m^2], both in the joint frame; 29-32 the
joint dynamics of :attr:`~dynshape.dynamics.chain.ChainParameters.drive`: armature [kg m^2], viscous
and Coulomb friction, velocity scale; M here carries the armature on its diagonal); row n
holds gravity (0-2) [m/s^2], the tip joint (3), the tip point in that joint's frame (4-6) [m], the
number m of task coordinates (7) and their world axes (8-10).

Everything is in the world frame. With h_i = sum_{j>=i} m_j (c_j - o_i) the first moment of the bodies
after joint i about its origin o_i, C_i their mass and a the gravity vector, a revolute joint holds
g_i = -z_i . (h_i x a), a prismatic one g_i = -C_i z_i . a; turning joint k rotates bodies k.. about
z_k through o_k (translating them along z_k if prismatic), which gives G column by column
(:func:`_gravity`). Not fast-math: results equal Pinocchio's to rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain import ChainParameters
from dynshape.dynamics.lane_math import chol

__all__ = [
    "COLS", "GRAVITY", "KINEMATICS", "MASS", "OUTPUT", "U_MAX", "chain_eval", "chain_gravity",
    "chain_kinematics", "chain_pose", "chain_table",
]

#: Columns of the chain table.
COLS = 33
_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}
_INL = _OPT


def chain_table(chain: ChainParameters, axes: tuple[int, ...] | list[int]) -> np.ndarray:
    """The table (n + 1, :data:`COLS`) the kernels read, of ``chain`` with task coordinates ``axes``."""
    n = chain.mass.size
    T = np.zeros((n + 1, COLS))
    T[:n, 0] = chain.kind
    T[:n, 1:10] = chain.rotation.reshape(n, 9)
    T[:n, 10:13] = chain.translation
    T[:n, 13:16] = chain.axis
    T[:n, 16] = chain.mass
    T[:n, 17:20] = chain.com
    T[:n, 20:29] = chain.inertia.reshape(n, 9)
    T[:n, 29:33] = chain.drive
    T[n, 0:3] = chain.gravity
    T[n, 3:7] = chain.tip
    T[n, 7] = len(axes)
    T[n, 8:8 + len(axes)] = axes
    return T


@njit(**_INL)
def _frames(T, q, R, o, z):
    """World rotation R (n, 3, 3), origin o (n, 3) and axis z (n, 3) of every joint at q (n,).

    R[i] first holds the joint's frame before its own motion (the parent's rotation times the
    joint's placement), then is turned in place row by row: no scratch, nothing allocated."""
    n = q.size
    for i in range(n):
        for r in range(3):
            if i == 0:  # the parent is the world
                for c in range(3):
                    R[i, r, c] = T[i, 1 + 3 * r + c]
                o[i, r] = T[i, 10 + r]
                continue
            po_r = o[i - 1, r]
            for c in range(3):
                R[i, r, c] = (R[i - 1, r, 0] * T[i, 1 + c] + R[i - 1, r, 1] * T[i, 4 + c]
                              + R[i - 1, r, 2] * T[i, 7 + c])
                po_r += R[i - 1, r, c] * T[i, 10 + c]
            o[i, r] = po_r
        x0, x1, x2 = T[i, 13], T[i, 14], T[i, 15]
        for r in range(3):
            z[i, r] = R[i, r, 0] * x0 + R[i, r, 1] * x1 + R[i, r, 2] * x2
        if T[i, 0] == 0.0:
            s, c = np.sin(q[i]), np.cos(q[i])
            t = 1.0 - c
            j00, j01, j02 = t * x0 * x0 + c, t * x0 * x1 - s * x2, t * x0 * x2 + s * x1
            j10, j11, j12 = t * x0 * x1 + s * x2, t * x1 * x1 + c, t * x1 * x2 - s * x0
            j20, j21, j22 = t * x0 * x2 - s * x1, t * x1 * x2 + s * x0, t * x2 * x2 + c
            for r in range(3):  # row r of the turned frame reads only row r of the unturned one
                a0, a1, a2 = R[i, r, 0], R[i, r, 1], R[i, r, 2]
                R[i, r, 0] = a0 * j00 + a1 * j10 + a2 * j20
                R[i, r, 1] = a0 * j01 + a1 * j11 + a2 * j21
                R[i, r, 2] = a0 * j02 + a1 * j12 + a2 * j22
        else:
            for r in range(3):
                o[i, r] += z[i, r] * q[i]


@njit(**_INL)
def _task(T, R, o, z, p, J):
    """Task point p (m,) [m] and Jacobian J (m, n) [m/rad] from the frames."""
    n = R.shape[0]
    tj = int(T[n, 3])
    tip = np.empty(3)
    for r in range(3):
        tip[r] = o[tj, r] + R[tj, r, 0] * T[n, 4] + R[tj, r, 1] * T[n, 5] + R[tj, r, 2] * T[n, 6]
    m = int(T[n, 7])
    for a in range(m):
        p[a] = tip[int(T[n, 8 + a])]
    col = np.empty(3)
    for i in range(n):
        for r in range(3):
            col[r] = 0.0 if i > tj else z[i, r]
        if i <= tj and T[i, 0] == 0.0:
            d0, d1, d2 = tip[0] - o[i, 0], tip[1] - o[i, 1], tip[2] - o[i, 2]
            col[0] = z[i, 1] * d2 - z[i, 2] * d1
            col[1] = z[i, 2] * d0 - z[i, 0] * d2
            col[2] = z[i, 0] * d1 - z[i, 1] * d0
        for a in range(m):
            J[a, i] = col[int(T[n, 8 + a])]


@njit(**_INL)
def _composite(T, R, o, C, H, Io):
    """Bodies i.. of the chain: mass C (n,) [kg], first moment H (n, 3) [kg m] and inertia Io (n, 3, 3)
    [kg m^2], both about the world origin."""
    n = R.shape[0]
    mc, h0, h1, h2 = 0.0, 0.0, 0.0, 0.0
    S = np.zeros((3, 3))
    B = np.empty((3, 3))
    x = np.empty(3)
    for i in range(n - 1, -1, -1):
        m = T[i, 16]
        for r in range(3):
            x[r] = o[i, r] + R[i, r, 0] * T[i, 17] + R[i, r, 1] * T[i, 18] + R[i, r, 2] * T[i, 19]
            for k in range(3):
                B[r, k] = R[i, r, 0] * T[i, 20 + k] + R[i, r, 1] * T[i, 23 + k] + R[i, r, 2] * T[i, 26 + k]
        mc += m
        C[i] = mc
        h0, h1, h2 = h0 + m * x[0], h1 + m * x[1], h2 + m * x[2]
        H[i, 0], H[i, 1], H[i, 2] = h0, h1, h2
        xx = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
        for r in range(3):
            for k in range(3):
                S[r, k] += (B[r, 0] * R[i, k, 0] + B[r, 1] * R[i, k, 1] + B[r, 2] * R[i, k, 2]
                            - m * x[r] * x[k])
            S[r, r] += m * xx
        for r in range(3):
            for k in range(3):
                Io[i, r, k] = S[r, k]


@njit(**_INL)
def _mass(T, o, z, C, H, Io, M):
    """M (n, n) [kg m^2] by composite rigid bodies: M_ij = S_i . (momentum of bodies j.. under unit q_j'),
    plus the armature on the diagonal."""
    n = o.shape[0]
    for j in range(n):
        zj = (z[j, 0], z[j, 1], z[j, 2])
        if T[j, 0] == 0.0:  # twist (w, v0) = (z, o x z) at the world origin
            w = zj
            v = (o[j, 1] * zj[2] - o[j, 2] * zj[1], o[j, 2] * zj[0] - o[j, 0] * zj[2],
                 o[j, 0] * zj[1] - o[j, 1] * zj[0])
        else:
            w = (0.0, 0.0, 0.0)
            v = zj
        c, h0, h1, h2 = C[j], H[j, 0], H[j, 1], H[j, 2]
        # p = C v + w x h, L = Io w + h x v (momentum and angular momentum about the origin)
        p0 = c * v[0] + w[1] * h2 - w[2] * h1
        p1 = c * v[1] + w[2] * h0 - w[0] * h2
        p2 = c * v[2] + w[0] * h1 - w[1] * h0
        L0 = Io[j, 0, 0] * w[0] + Io[j, 0, 1] * w[1] + Io[j, 0, 2] * w[2] + h1 * v[2] - h2 * v[1]
        L1 = Io[j, 1, 0] * w[0] + Io[j, 1, 1] * w[1] + Io[j, 1, 2] * w[2] + h2 * v[0] - h0 * v[2]
        L2 = Io[j, 2, 0] * w[0] + Io[j, 2, 1] * w[1] + Io[j, 2, 2] * w[2] + h0 * v[1] - h1 * v[0]
        for i in range(j + 1):
            y0, y1, y2 = z[i, 0], z[i, 1], z[i, 2]
            if T[i, 0] == 0.0:
                u0 = o[i, 1] * y2 - o[i, 2] * y1
                u1 = o[i, 2] * y0 - o[i, 0] * y2
                u2 = o[i, 0] * y1 - o[i, 1] * y0
                e = y0 * L0 + y1 * L1 + y2 * L2 + u0 * p0 + u1 * p1 + u2 * p2
            else:
                e = y0 * p0 + y1 * p1 + y2 * p2
            M[i, j] = e
            M[j, i] = e
        M[j, j] += T[j, 29]  # the armature (0.0 leaves M as it was, bit for bit)


@njit(**_INL)
def _gravity(T, o, z, C, H, g, G):
    """g (n,) [N m] and G = dg/dq (n, n) [N m/rad] (the module's closed form)."""
    n = o.shape[0]
    a0, a1, a2 = T[n, 0], T[n, 1], T[n, 2]
    h = np.empty((n, 3))  # first moment of bodies i.. about o_i
    for i in range(n):
        for r in range(3):
            h[i, r] = H[i, r] - C[i] * o[i, r]
    for i in range(n):
        z0, z1, z2 = z[i, 0], z[i, 1], z[i, 2]
        rev_i = T[i, 0] == 0.0
        if rev_i:  # -z . (h x a)
            g[i] = -(z0 * (h[i, 1] * a2 - h[i, 2] * a1) + z1 * (h[i, 2] * a0 - h[i, 0] * a2)
                     + z2 * (h[i, 0] * a1 - h[i, 1] * a0))
        else:
            g[i] = -C[i] * (z0 * a0 + z1 * a1 + z2 * a2)
        for k in range(n):
            k0, k1, k2 = z[k, 0], z[k, 1], z[k, 2]
            rev_k = T[k, 0] == 0.0
            val = 0.0
            if k <= i and rev_k:
                if rev_i:  # z_i . (h_i x (z_k x a))
                    b0, b1, b2 = k1 * a2 - k2 * a1, k2 * a0 - k0 * a2, k0 * a1 - k1 * a0
                    val = (z0 * (h[i, 1] * b2 - h[i, 2] * b1) + z1 * (h[i, 2] * b0 - h[i, 0] * b2)
                           + z2 * (h[i, 0] * b1 - h[i, 1] * b0))
                else:  # -C_i (z_k x z_i) . a
                    val = -C[i] * ((k1 * z2 - k2 * z1) * a0 + (k2 * z0 - k0 * z2) * a1
                                   + (k0 * z1 - k1 * z0) * a2)
            elif k > i and rev_i:
                if rev_k:  # d = z_k x h_k
                    d0 = k1 * h[k, 2] - k2 * h[k, 1]
                    d1 = k2 * h[k, 0] - k0 * h[k, 2]
                    d2 = k0 * h[k, 1] - k1 * h[k, 0]
                else:  # d = C_k z_k
                    d0, d1, d2 = C[k] * k0, C[k] * k1, C[k] * k2
                val = -(z0 * (d1 * a2 - d2 * a1) + z1 * (d2 * a0 - d0 * a2) + z2 * (d0 * a1 - d1 * a0))
            G[i, k] = val


@njit(**_INL)
def _inverse_spd(M, out):
    """out = M^-1 (n, n) for symmetric positive definite M, by Cholesky."""
    n = M.shape[0]
    L = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            L[i, j] = M[i, j]
    chol(L)  # its lower triangle
    Li = np.zeros((n, n))  # L^-1, lower
    for j in range(n):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Li[k, j]
            Li[i, j] = s / L[i, i]
    for i in range(n):
        for j in range(i + 1):
            s = 0.0
            for k in range(i, n):
                s += Li[k, i] * Li[k, j]
            out[i, j] = s
            out[j, i] = s


@njit(**_INL)
def _assemble(M, G, J, Mi, N):
    """Eq. (2)'s non-zero blocks of N side by side into N (m, n) (no gravity: J M^-1) or (m, n n)
    (J (-M^-1 G)^b M^-1, b = 0..n-1) from M, G (n, n) and J (m, n); Mi (n, n) scratch."""
    n = M.shape[0]
    m = J.shape[0]
    _inverse_spd(M, Mi)
    if N.shape[1] == n:
        for a in range(m):
            for c in range(n):
                s = 0.0
                for k in range(n):
                    s += J[a, k] * Mi[k, c]
                N[a, c] = s
        return
    S = np.empty((n, n))  # step = -M^-1 G
    for r in range(n):
        for c in range(n):
            s = 0.0
            for k in range(n):
                s -= Mi[r, k] * G[k, c]
            S[r, c] = s
    X = np.empty((m, n))  # J step^b
    Y = np.empty((m, n))
    for a in range(m):
        for c in range(n):
            X[a, c] = J[a, c]
    for b in range(n):
        for a in range(m):
            for c in range(n):
                s = 0.0
                for k in range(n):
                    s += X[a, k] * Mi[k, c]
                N[a, b * n + c] = s
        if b + 1 < n:
            for a in range(m):
                for c in range(n):
                    s = 0.0
                    for k in range(n):
                        s += X[a, k] * S[k, c]
                    Y[a, c] = s
            for a in range(m):
                for c in range(n):
                    X[a, c] = Y[a, c]


@njit(**_INL)
def _top_left(N, u):
    """Top left singular vector of N (m, c) into u (m,), in the canonical sign (largest-magnitude
    component positive), and sigma_1 / sigma_2 (inf when m = 1 or sigma_2 = 0); one-sided Jacobi on
    the rows of N (a copy)."""
    m, cols = N.shape
    A = np.empty((m, cols))
    Q = np.zeros((m, m))
    for r in range(m):
        Q[r, r] = 1.0
        for c in range(cols):
            A[r, c] = N[r, c]
    for _ in range(60):
        rotated = False
        for r in range(m - 1):
            for s in range(r + 1, m):
                al, be, ga = 0.0, 0.0, 0.0
                for c in range(cols):
                    al += A[r, c] * A[r, c]
                    be += A[s, c] * A[s, c]
                    ga += A[r, c] * A[s, c]
                if ga == 0.0 or abs(ga) <= 1e-16 * np.sqrt(al * be):
                    continue
                rotated = True
                zeta = (be - al) / (2.0 * ga)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / np.sqrt(1.0 + t * t)
                sn = cs * t
                for c in range(cols):
                    x, y = A[r, c], A[s, c]
                    A[r, c], A[s, c] = cs * x - sn * y, sn * x + cs * y
                for c in range(m):
                    x, y = Q[r, c], Q[s, c]
                    Q[r, c], Q[s, c] = cs * x - sn * y, sn * x + cs * y
        if not rotated:
            break
    best, s1, s2 = 0, -1.0, 0.0
    for r in range(m):
        s = 0.0
        for c in range(cols):
            s += A[r, c] * A[r, c]
        s = np.sqrt(s)
        if s > s1:
            best, s2, s1 = r, s1 if s1 > 0.0 else 0.0, s
        elif s > s2:
            s2 = s
    big, at = -1.0, 0
    for a in range(m):
        if abs(Q[best, a]) > big:
            big, at = abs(Q[best, a]), a
    sign = -1.0 if Q[best, at] < 0 else 1.0
    for a in range(m):
        u[a] = sign * Q[best, a]
    return s1 / s2 if m > 1 and s2 > 0 else np.inf


#: Bits of ``what`` in :func:`chain_eval`.
KINEMATICS, MASS, GRAVITY, OUTPUT, U_MAX = 1, 2, 4, 8, 16


@njit(**_OPT)
def chain_eval(T, Q, what, P, J, M, g, G, N, U, ratio):
    """What the bits of ``what`` ask for, at configurations Q (K, n); one compiled entry point (one
    specialisation, its helpers inlined: a short cold compile). Outputs not asked for may be empty.

    - :data:`KINEMATICS`: task points P (K, m) [m], Jacobians J (K, m, n) [m/rad];
    - :data:`MASS`: mass matrices M (K, n, n) [kg m^2];
    - :data:`GRAVITY`: gravity torques g (K, n) [N m] and G = dg/dq (K, n, n) [N m/rad];
    - :data:`OUTPUT`: eq. (2)'s blocks N (K, m, c), c = n n under gravity (n blocks), else n;
    - :data:`U_MAX`: u_max U (K, m) in the canonical sign and sigma_1 / sigma_2 (K,) (inf for
      m = 1 or sigma_2 = 0).
    """
    K, n = Q.shape
    m = int(T[n, 7])
    grav = T[n, 0] != 0.0 or T[n, 1] != 0.0 or T[n, 2] != 0.0
    R, o, z = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    C, H, Io = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    Mk, gk, Gk, Mi = np.empty((n, n)), np.empty(n), np.zeros((n, n)), np.empty((n, n))
    Jk, pk = np.empty((m, n)), np.empty(m)
    Nk = np.empty((m, n * n if grav else n))
    eq2 = what & (OUTPUT | U_MAX) != 0
    for k in range(K):
        _frames(T, Q[k], R, o, z)
        if what & KINEMATICS or eq2:
            if what & KINEMATICS:
                pk, Jk = P[k], J[k]
            _task(T, R, o, z, pk, Jk)
        if what & (MASS | GRAVITY) or eq2:
            _composite(T, R, o, C, H, Io)
        if what & MASS or eq2:
            if what & MASS:
                Mk = M[k]
            _mass(T, o, z, C, H, Io, Mk)
        if what & GRAVITY or (eq2 and grav):
            if what & GRAVITY:
                gk, Gk = g[k], G[k]
            _gravity(T, o, z, C, H, gk, Gk)
        if eq2:
            if what & OUTPUT:
                Nk = N[k]
            _assemble(Mk, Gk, Jk, Mi, Nk)
            if what & U_MAX:
                ratio[k] = _top_left(Nk, U[k])


@njit(**_OPT)
def chain_kinematics(T, q, p, J):
    """Task point p (m,) [m] and Jacobian J (m, n) [m/rad] at one configuration q (n,): the
    :data:`KINEMATICS` part of :func:`chain_eval` alone, for compiled callers that need no more (it
    links a fraction of chain_eval's code, so they compile in a fraction of its time)."""
    n = q.size
    R, o, z = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    _frames(T, q, R, o, z)
    _task(T, R, o, z, p, J)


#: :func:`_frames` inlined into :func:`chain_pose`, itself inlined into its compiled callers (the prediction's
#: per-sample and per-stage loops call it thousands of times; a call passes every array by value). Not
#: cached on its own: it shares _frames' source (its cache file), and only lives inlined in its callers'.
_frames_inline = njit(cache=False, nogil=True, error_model="numpy", fastmath=False,
                      forceinline=True)(_frames.py_func)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)  # callers: no fastmath
def chain_pose(T, q, p, Rt, R, o, z):
    """Task point p (m,) [m], as :func:`chain_kinematics` gives it (the same arithmetic), and the world
    rotation Rt (3, 3) of the task frame's joint at one configuration q (n,), without the Jacobian
    (the 3-D hit prediction's bat view, :mod:`dynshape.analysis._spatial_view`); R (n, 3, 3), o (n, 3),
    z (n, 3) scratch."""
    n = q.size
    _frames_inline(T, q, R, o, z)
    tj = int(T[n, 3])
    for r in range(3):
        for c in range(3):
            Rt[r, c] = R[tj, r, c]
    for a in range(int(T[n, 7])):
        r = int(T[n, 8 + a])
        p[a] = o[tj, r] + R[tj, r, 0] * T[n, 4] + R[tj, r, 1] * T[n, 5] + R[tj, r, 2] * T[n, 6]


@njit(**_OPT)
def chain_gravity(T, q, g):
    """Gravity torque g (n,) [N m] at one configuration q (n,) (:data:`GRAVITY` of :func:`chain_eval`
    without G)."""
    n = q.size
    R, o, z = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    C, H, Io = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    _frames(T, q, R, o, z)
    _composite(T, R, o, C, H, Io)
    G = np.empty((n, n))
    _gravity(T, o, z, C, H, g, G)
