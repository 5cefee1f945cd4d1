"""Compiled forward dynamics of a general serial chain, vectorised over the lanes of trials.

World-frame recursive Newton-Euler for the bias torque h(q, qd) (gravity included), the
composite-rigid-body algorithm for M(q), and a lane-wise Cholesky solve; revolute and prismatic
joints with any axes and placements (see :mod:`dynshape.simulation._rollout` for the lane layout).

Every per-trial quantity lives in one flat scratch array (:func:`chain_scratch`), entry
``(r * NC + c) * PITCH + lane`` for row r (0: the base, 1..n: the joints, n + 1: the empty subtree
after the last joint) and column c (the layout below). With the row width and the pitch
compile-time constants and each loop reading one view of the scratch (a joint's row and its
neighbour's together), the entries a loop touches are known distances apart, so LLVM sees that the
loops over the lanes carry no dependence and turns them into SIMD code; across separate arrays or
views it would need more run-time alias checks than it allows and stay scalar. Each loop over the
lanes is one joint's whole step of a recursion on scalars; the model's constants of that joint are
read before it. Joint kinds are blended by multiplying with 0.0 or 1.0, which leaves a revolute
joint's arithmetic exact. Joint friction (:mod:`dynshape.dynamics.friction`) joins the bias torque
and the armature M's diagonal, each in a loop run only for a joint that has them (branch-free tanh);
an arm without them computes bit for bit as before. Angles in [rad], lengths in [m], torques in [N m].
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.friction import friction_resistance as _resistance
from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import LANES as _L
from dynshape.dynamics.lane_math import sincos as _sincos

__all__ = ["LANE_ROWS", "NC", "PITCH", "chain_fd", "chain_id", "chain_scratch", "chain_tip", "fd_core",
           "fd_one"]

#: Columns of a row: 0-8 R (world rotation of the joint frame, row-major), 9-11 o (joint origin),
#: 12-14 z (world joint axis), 15-17 e (com - o), 18-26 I (world inertia about the com),
#: 27-29 omega, 30-32 alpha, 33-35 f, 36-38 n (about the com), 39-41 the composite first moment
#: about o, 42-50 the composite inertia about o, 51 composite mass, 52 spare, 53-55 the
#: acceleration of o, 56-58 the subtree force F, 59-61 its moment about o, 62 q, 63 qd,
#: 64 tau (then tau - h, then qdd),
#: 65-67 and 68-70 the composite's momentum p and its moment L about o under a unit joint rate;
#: 71-81 the RK4 step's own (:mod:`dynshape.simulation._chain_rk4`).
NC = 82
_Q, _QD, _B = 62, 63, 64
#: Rows per joint of a per-lane plant table (a model-error ensemble: each lane its own plant; docs/design.md
#: §8), ``lanes`` (n, LANE_ROWS, LANES) of :func:`fd_core`: 0 mass [kg], 1-3 the centre of mass [m], 4-9
#: the inertia about it (xx, xy, xz, yy, yz, zz) [kg m^2], all in the joint frame, 10-13 the joint
#: dynamics (armature, b, f, v_s) as in ``ChainParameters.drive``. The chain's own entries are then unused.
LANE_ROWS = 14
#: Entries between two columns of a row: the lanes, padded so that the columns do not share cache sets.
PITCH = _L + 8
_P = PITCH


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _put3(W, at, a, b, c):
    W[at] = a
    W[at + _P] = b
    W[at + 2 * _P] = c


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _rhs(W, i):
    """Column 64 (tau - h, then qdd) of joint i's row: a view (LANES,)."""
    b = ((i + 1) * NC + _B) * _P
    return W[b:b + _P]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _row(W, r):
    """Row r of the scratch: a view (NC * LANES,)."""
    return W[r * NC * _P:(r + 1) * NC * _P]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _rows(W, r):
    """Rows r and r + 1 of the scratch as one view (2 NC LANES,): one base pointer with constant offsets,
    so LLVM sees the loops over the lanes carry no dependence."""
    return W[r * NC * _P:(r + 2) * NC * _P]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _parent(Wp, ln):
    """Rotation (9) and origin (3) in a row Wp at lane ln."""
    return ((Wp[ln], Wp[_P + ln], Wp[2 * _P + ln], Wp[3 * _P + ln], Wp[4 * _P + ln], Wp[5 * _P + ln],
             Wp[6 * _P + ln], Wp[7 * _P + ln], Wp[8 * _P + ln]),
            (Wp[9 * _P + ln], Wp[10 * _P + ln], Wp[11 * _P + ln]))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _frame(Pr, Po, rp, pp, ax, rev, q):
    """Rotation (9), origin (3) and world axis (3) of a joint from its parent's rotation Pr and origin Po."""
    P0, P1, P2, P3, P4, P5, P6, P7, P8 = Pr
    a00 = P0 * rp[0] + P1 * rp[3] + P2 * rp[6]
    a01 = P0 * rp[1] + P1 * rp[4] + P2 * rp[7]
    a02 = P0 * rp[2] + P1 * rp[5] + P2 * rp[8]
    a10 = P3 * rp[0] + P4 * rp[3] + P5 * rp[6]
    a11 = P3 * rp[1] + P4 * rp[4] + P5 * rp[7]
    a12 = P3 * rp[2] + P4 * rp[5] + P5 * rp[8]
    a20 = P6 * rp[0] + P7 * rp[3] + P8 * rp[6]
    a21 = P6 * rp[1] + P7 * rp[4] + P8 * rp[7]
    a22 = P6 * rp[2] + P7 * rp[5] + P8 * rp[8]
    x0, x1, x2 = ax
    z0 = a00 * x0 + a01 * x1 + a02 * x2
    z1 = a10 * x0 + a11 * x1 + a12 * x2
    z2 = a20 * x0 + a21 * x1 + a22 * x2
    pq = (1.0 - rev) * q
    o0 = Po[0] + P0 * pp[0] + P1 * pp[1] + P2 * pp[2] + z0 * pq
    o1 = Po[1] + P3 * pp[0] + P4 * pp[1] + P5 * pp[2] + z1 * pq
    o2 = Po[2] + P6 * pp[0] + P7 * pp[1] + P8 * pp[2] + z2 * pq
    s, c = _sincos(rev * q)  # prismatic: the identity rotation, exactly
    t = 1.0 - c
    j00, j01, j02 = t * x0 * x0 + c, t * x0 * x1 - s * x2, t * x0 * x2 + s * x1
    j10, j11, j12 = t * x0 * x1 + s * x2, t * x1 * x1 + c, t * x1 * x2 - s * x0
    j20, j21, j22 = t * x0 * x2 - s * x1, t * x1 * x2 + s * x0, t * x2 * x2 + c
    R = (a00 * j00 + a01 * j10 + a02 * j20, a00 * j01 + a01 * j11 + a02 * j21,
         a00 * j02 + a01 * j12 + a02 * j22, a10 * j00 + a11 * j10 + a12 * j20,
         a10 * j01 + a11 * j11 + a12 * j21, a10 * j02 + a11 * j12 + a12 * j22,
         a20 * j00 + a21 * j10 + a22 * j20, a20 * j01 + a21 * j11 + a22 * j21,
         a20 * j02 + a21 * j12 + a22 * j22)
    return R, (o0, o1, o2), (z0, z1, z2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def chain_scratch(n, grav):
    """Scratch of :func:`chain_fd` and :func:`chain_tip` ((n + 2) NC, LANES), with row 0 the world frame
    (at rest, accelerating at -grav (3,) [m/s^2]) and row n + 1 the empty subtree; the kernels never
    write either."""
    S = np.zeros(((n + 2) * NC, _P))
    W = S.reshape(S.size)
    g0, g1, g2 = grav[0], grav[1], grav[2]
    for ln in range(_L):
        W[ln] = 1.0
        W[4 * _P + ln] = 1.0
        W[8 * _P + ln] = 1.0
        W[53 * _P + ln] = -g0
        W[54 * _P + ln] = -g1
        W[55 * _P + ln] = -g2
    return S


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _forward(W, nl, i, kind, Rp, pp, axis, mass, com, Ic, lanes=None):
    """Joint i (row i + 1): frame, velocities, accelerations at qdd = 0, the body's force and moment
    (the body's inertial parameters from ``lanes`` per lane when given, :data:`LANE_ROWS`)."""
    r = i + 1
    rp = (Rp[i, 0, 0], Rp[i, 0, 1], Rp[i, 0, 2], Rp[i, 1, 0], Rp[i, 1, 1], Rp[i, 1, 2],
          Rp[i, 2, 0], Rp[i, 2, 1], Rp[i, 2, 2])
    tp = (pp[i, 0], pp[i, 1], pp[i, 2])
    ax = (axis[i, 0], axis[i, 1], axis[i, 2])
    k00, k01, k02 = Ic[i, 0, 0], Ic[i, 0, 1], Ic[i, 0, 2]
    k11, k12, k22 = Ic[i, 1, 1], Ic[i, 1, 2], Ic[i, 2, 2]
    c0, c1, c2 = com[i, 0], com[i, 1], com[i, 2]
    m = mass[i]
    rev = 1.0 if kind[i] == 0 else 0.0
    pr = 1.0 - rev
    V = _rows(W, r - 1)  # parent, then this joint
    cur = NC * _P
    for ln in range(nl):
        if lanes is not None:
            m, c0, c1, c2 = lanes[i, 0, ln], lanes[i, 1, ln], lanes[i, 2, ln], lanes[i, 3, ln]
            k00, k01, k02 = lanes[i, 4, ln], lanes[i, 5, ln], lanes[i, 6, ln]
            k11, k12, k22 = lanes[i, 7, ln], lanes[i, 8, ln], lanes[i, 9, ln]
        q, v = V[cur + _Q * _P + ln], V[cur + _QD * _P + ln]
        Pr, Po = _parent(V, ln)
        R, o, z = _frame(Pr, Po, rp, tp, ax, rev, q)
        R0, R1, R2, R3, R4, R5, R6, R7, R8 = R
        o0, o1, o2 = o
        z0, z1, z2 = z
        w0, w1, w2 = V[27 * _P + ln], V[28 * _P + ln], V[29 * _P + ln]
        l0, l1, l2 = V[30 * _P + ln], V[31 * _P + ln], V[32 * _P + ln]
        r0, r1, r2 = o0 - V[9 * _P + ln], o1 - V[10 * _P + ln], o2 - V[11 * _P + ln]
        # a = a_p + al_p x r + w_p x (w_p x r)
        u0, u1, u2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
        ac0 = V[53 * _P + ln] + (l1 * r2 - l2 * r1 + w1 * u2 - w2 * u1)
        ac1 = V[54 * _P + ln] + (l2 * r0 - l0 * r2 + w2 * u0 - w0 * u2)
        ac2 = V[55 * _P + ln] + (l0 * r1 - l1 * r0 + w0 * u1 - w1 * u0)
        x0, x1, x2 = w1 * z2 - w2 * z1, w2 * z0 - w0 * z2, w0 * z1 - w1 * z0  # w_p x z
        rv, pv = rev * v, 2.0 * pr * v
        l0 += x0 * rv
        l1 += x1 * rv
        l2 += x2 * rv
        w0 += z0 * rv
        w1 += z1 * rv
        w2 += z2 * rv
        ac0 += x0 * pv
        ac1 += x1 * pv
        ac2 += x2 * pv
        e0 = R0 * c0 + R1 * c1 + R2 * c2
        e1 = R3 * c0 + R4 * c1 + R5 * c2
        e2 = R6 * c0 + R7 * c1 + R8 * c2
        u0, u1, u2 = w1 * e2 - w2 * e1, w2 * e0 - w0 * e2, w0 * e1 - w1 * e0
        f0 = m * (ac0 + l1 * e2 - l2 * e1 + w1 * u2 - w2 * u1)
        f1 = m * (ac1 + l2 * e0 - l0 * e2 + w2 * u0 - w0 * u2)
        f2 = m * (ac2 + l0 * e1 - l1 * e0 + w0 * u1 - w1 * u0)
        # world inertia I = R Ic R^T (B = R Ic), then n = I al + w x (I w)
        B0 = R0 * k00 + R1 * k01 + R2 * k02
        B1 = R0 * k01 + R1 * k11 + R2 * k12
        B2 = R0 * k02 + R1 * k12 + R2 * k22
        B3 = R3 * k00 + R4 * k01 + R5 * k02
        B4 = R3 * k01 + R4 * k11 + R5 * k12
        B5 = R3 * k02 + R4 * k12 + R5 * k22
        B6 = R6 * k00 + R7 * k01 + R8 * k02
        B7 = R6 * k01 + R7 * k11 + R8 * k12
        B8 = R6 * k02 + R7 * k12 + R8 * k22
        i00, i01, i02 = B0 * R0 + B1 * R1 + B2 * R2, B0 * R3 + B1 * R4 + B2 * R5, B0 * R6 + B1 * R7 + B2 * R8
        i11, i12, i22 = B3 * R3 + B4 * R4 + B5 * R5, B3 * R6 + B4 * R7 + B5 * R8, B6 * R6 + B7 * R7 + B8 * R8
        iw0 = i00 * w0 + i01 * w1 + i02 * w2
        iw1 = i01 * w0 + i11 * w1 + i12 * w2
        iw2 = i02 * w0 + i12 * w1 + i22 * w2
        n0 = i00 * l0 + i01 * l1 + i02 * l2 + (w1 * iw2 - w2 * iw1)
        n1 = i01 * l0 + i11 * l1 + i12 * l2 + (w2 * iw0 - w0 * iw2)
        n2 = i02 * l0 + i12 * l1 + i22 * l2 + (w0 * iw1 - w1 * iw0)
        _put3(V, cur + 0 * _P + ln, R0, R1, R2)
        _put3(V, cur + 3 * _P + ln, R3, R4, R5)
        _put3(V, cur + 6 * _P + ln, R6, R7, R8)
        _put3(V, cur + 9 * _P + ln, o0, o1, o2)
        _put3(V, cur + 12 * _P + ln, z0, z1, z2)
        _put3(V, cur + 15 * _P + ln, e0, e1, e2)
        _put3(V, cur + 18 * _P + ln, i00, i01, i02)
        _put3(V, cur + 21 * _P + ln, i01, i11, i12)
        _put3(V, cur + 24 * _P + ln, i02, i12, i22)
        _put3(V, cur + 27 * _P + ln, w0, w1, w2)
        _put3(V, cur + 30 * _P + ln, l0, l1, l2)
        _put3(V, cur + 33 * _P + ln, f0, f1, f2)
        _put3(V, cur + 36 * _P + ln, n0, n1, n2)
        _put3(V, cur + 53 * _P + ln, ac0, ac1, ac2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _backward(W, nl, i, rev, m, last, lanes=None):
    """Joint i (row i + 1) from its subtree (row i + 2): F, N, tau - h (column 64), the composite body
    (the body's mass from ``lanes`` per lane when given)."""
    V = _rows(W, i + 1)  # this joint, then its subtree
    sub = NC * _P
    pr = 1.0 - rev
    dm = 0.0 if last else 1.0
    for ln in range(nl):
        if lanes is not None:
            m = lanes[i, 0, ln]
        e0, e1, e2 = V[15 * _P + ln], V[16 * _P + ln], V[17 * _P + ln]
        o0, o1, o2 = V[9 * _P + ln], V[10 * _P + ln], V[11 * _P + ln]
        d0 = dm * (V[sub + 9 * _P + ln] - o0)
        d1 = dm * (V[sub + 10 * _P + ln] - o1)
        d2 = dm * (V[sub + 11 * _P + ln] - o2)
        f0, f1, f2 = V[33 * _P + ln], V[34 * _P + ln], V[35 * _P + ln]
        F0, F1, F2 = V[sub + 56 * _P + ln], V[sub + 57 * _P + ln], V[sub + 58 * _P + ln]
        N0 = V[sub + 59 * _P + ln] + (V[36 * _P + ln] + e1 * f2 - e2 * f1 + d1 * F2 - d2 * F1)
        N1 = V[sub + 60 * _P + ln] + (V[37 * _P + ln] + e2 * f0 - e0 * f2 + d2 * F0 - d0 * F2)
        N2 = V[sub + 61 * _P + ln] + (V[38 * _P + ln] + e0 * f1 - e1 * f0 + d0 * F1 - d1 * F0)
        F0 += f0
        F1 += f1
        F2 += f2
        z0, z1, z2 = V[12 * _P + ln], V[13 * _P + ln], V[14 * _P + ln]
        V[_B * _P + ln] -= rev * (z0 * N0 + z1 * N1 + z2 * N2) + pr * (z0 * F0 + z1 * F1 + z2 * F2)
        _put3(V, 56 * _P + ln, F0, F1, F2)
        _put3(V, 59 * _P + ln, N0, N1, N2)
        # shift the composite from o_{i+1} to o_i, then add body i
        h0, h1, h2 = V[sub + 39 * _P + ln], V[sub + 40 * _P + ln], V[sub + 41 * _P + ln]
        mc = V[sub + 51 * _P + ln]
        dh = d0 * h0 + d1 * h1 + d2 * h2
        dd = d0 * d0 + d1 * d1 + d2 * d2
        ee = e0 * e0 + e1 * e1 + e2 * e2
        dg = 2.0 * dh + mc * dd + m * ee  # the diagonal's extra term
        J, Ib = sub + 42 * _P + ln, 18 * _P + ln
        J00 = V[J] + (dg - 2.0 * d0 * h0 - mc * d0 * d0 + V[Ib] - m * e0 * e0)
        J01 = V[J + _P] + (-(d0 * h1 + h0 * d1) - mc * d0 * d1 + V[Ib + _P] - m * e0 * e1)
        J02 = V[J + 2 * _P] + (-(d0 * h2 + h0 * d2) - mc * d0 * d2 + V[Ib + 2 * _P] - m * e0 * e2)
        J11 = V[J + 4 * _P] + (dg - 2.0 * d1 * h1 - mc * d1 * d1 + V[Ib + 4 * _P] - m * e1 * e1)
        J12 = V[J + 5 * _P] + (-(d1 * h2 + h1 * d2) - mc * d1 * d2 + V[Ib + 5 * _P] - m * e1 * e2)
        J22 = V[J + 8 * _P] + (dg - 2.0 * d2 * h2 - mc * d2 * d2 + V[Ib + 8 * _P] - m * e2 * e2)
        _put3(V, 42 * _P + ln, J00, J01, J02)
        _put3(V, 45 * _P + ln, J01, J11, J12)
        _put3(V, 48 * _P + ln, J02, J12, J22)
        h0, h1, h2 = h0 + mc * d0 + m * e0, h1 + mc * d1 + m * e1, h2 + mc * d2 + m * e2
        mc += m
        _put3(V, 39 * _P + ln, h0, h1, h2)
        V[51 * _P + ln] = mc
        # momentum (p, L about o_i) of the composite under unit motion of joint i: column i of M
        _put3(V, 65 * _P + ln, rev * (z1 * h2 - z2 * h1) + pr * (mc * z0),
              rev * (z2 * h0 - z0 * h2) + pr * (mc * z1), rev * (z0 * h1 - z1 * h0) + pr * (mc * z2))
        _put3(V, 68 * _P + ln, rev * (J00 * z0 + J01 * z1 + J02 * z2) + pr * (h1 * z2 - h2 * z1),
              rev * (J01 * z0 + J11 * z1 + J12 * z2) + pr * (h2 * z0 - h0 * z2),
              rev * (J02 * z0 + J12 * z1 + J22 * z2) + pr * (h0 * z1 - h1 * z0))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _mass_entry(W, M, nl, n, i, j, ri):
    """M[i, j] (i <= j) from the composite momentum (p, L about o_j) of joint j's unit motion."""
    Wj, Wi = _row(W, j + 1), _row(W, i + 1)
    pi = 1.0 - ri
    Mo = M[(i * n + j) * _L:(i * n + j + 1) * _L]
    for ln in range(nl):
        p0, p1, p2 = Wj[65 * _P + ln], Wj[66 * _P + ln], Wj[67 * _P + ln]
        y0, y1, y2 = Wi[12 * _P + ln], Wi[13 * _P + ln], Wi[14 * _P + ln]
        D0 = Wj[9 * _P + ln] - Wi[9 * _P + ln]
        D1 = Wj[10 * _P + ln] - Wi[10 * _P + ln]
        D2 = Wj[11 * _P + ln] - Wi[11 * _P + ln]
        m0 = Wj[68 * _P + ln] + D1 * p2 - D2 * p1
        m1 = Wj[69 * _P + ln] + D2 * p0 - D0 * p2
        m2 = Wj[70 * _P + ln] + D0 * p1 - D1 * p0
        Mo[ln] = ri * (y0 * m0 + y1 * m1 + y2 * m2) + pi * (y0 * p0 + y1 * p1 + y2 * p2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _solve(M, W, nl, n):
    """Solve M x = b in place for SPD M (flat (n, n, LANES), upper triangle), b in column 64 of rows 1..n."""
    for j in range(n):
        Mjj = M[(j * n + j) * _L:(j * n + j + 1) * _L]
        for k in range(j):
            Mkj = M[(k * n + j) * _L:(k * n + j + 1) * _L]
            for ln in range(nl):
                Mjj[ln] -= Mkj[ln] * Mkj[ln]
        for ln in range(nl):
            Mjj[ln] = np.sqrt(Mjj[ln])
        for i in range(j + 1, n):
            Mji = M[(j * n + i) * _L:(j * n + i + 1) * _L]
            for k in range(j):
                Mkj = M[(k * n + j) * _L:(k * n + j + 1) * _L]
                Mki = M[(k * n + i) * _L:(k * n + i + 1) * _L]
                for ln in range(nl):
                    Mji[ln] -= Mkj[ln] * Mki[ln]
            for ln in range(nl):
                Mji[ln] /= Mjj[ln]
    for j in range(n):  # R^T y = b
        bj = _rhs(W, j)
        for k in range(j):
            Mkj, bk = M[(k * n + j) * _L:(k * n + j + 1) * _L], _rhs(W, k)
            for ln in range(nl):
                bj[ln] -= Mkj[ln] * bk[ln]
        Mjj = M[(j * n + j) * _L:(j * n + j + 1) * _L]
        for ln in range(nl):
            bj[ln] /= Mjj[ln]
    for j in range(n - 1, -1, -1):  # R x = y
        bj = _rhs(W, j)
        for k in range(j + 1, n):
            Mjk, bk = M[(j * n + k) * _L:(j * n + k + 1) * _L], _rhs(W, k)
            for ln in range(nl):
                bj[ln] -= Mjk[ln] * bk[ln]
        Mjj = M[(j * n + j) * _L:(j * n + j + 1) * _L]
        for ln in range(nl):
            bj[ln] /= Mjj[ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _sweeps(chain, W, M, nl, n, lanes=None):
    """The forward and backward recursions and the mass matrix M (flat, (n, n, LANES)) from q, qd and
    the torque in the columns of the flat scratch W (rows 1..n): tau - h - (-tau_f) is then in column 64
    (h the bias torque, tau_f the joint friction) and M carries the armature. ``lanes``: each lane's own
    plant (:data:`LANE_ROWS`), or ``None``: the chain's."""
    kind, Rp, pp, axis, mass, com, Ic, drive = chain
    for i in range(n):
        _forward(W, nl, i, kind, Rp, pp, axis, mass, com, Ic, lanes)
    for i in range(n - 1, -1, -1):
        _backward(W, nl, i, 1.0 if kind[i] == 0 else 0.0, mass[i], i == n - 1, lanes)
    for j in range(n):
        for i in range(j + 1):
            _mass_entry(W, M, nl, n, i, j, 1.0 if kind[i] == 0 else 0.0)
    for i in range(n):
        if lanes is None:
            _drive(W, M, nl, n, i, drive[i, 0], drive[i, 1], drive[i, 2], drive[i, 3])
        else:
            _lane_drive(W, M, nl, n, i, lanes)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _drive(W, M, nl, n, i, arm, b, f, vs):
    """Joint i's armature onto M[i, i] and its friction -tau_f(qd) off column 64; nothing for a joint
    without them."""
    if arm != 0.0:
        Mo = M[(i * n + i) * _L:(i * n + i + 1) * _L]
        for ln in range(nl):
            Mo[ln] += arm
    if b != 0.0 or f != 0.0:
        R = _row(W, i + 1)
        for ln in range(nl):
            R[_B * _P + ln] -= _resistance(R[_QD * _P + ln], b, f, vs)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _lane_drive(W, M, nl, n, i, lanes):
    """:func:`_drive` of each lane's own joint dynamics (rows 10-13 of ``lanes``); the friction's loop
    only where a lane of the block has friction on this joint."""
    Mo = M[(i * n + i) * _L:(i * n + i + 1) * _L]
    rub = False
    for ln in range(nl):
        Mo[ln] += lanes[i, 10, ln]
        rub = rub or lanes[i, 11, ln] != 0.0 or lanes[i, 12, ln] != 0.0
    if rub:
        R = _row(W, i + 1)
        for ln in range(nl):
            b, f, vs = lanes[i, 11, ln], lanes[i, 12, ln], lanes[i, 13, ln]
            R[_B * _P + ln] -= _resistance(R[_QD * _P + ln], b, f, vs)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def fd_core(chain, W, M, nl, n, lanes=None):
    """qdd into column 64 of rows 1..n of the flat scratch W from q, qd, tau in its columns 62-64; M flat
    (n, n, LANES) scratch; ``lanes`` (n, :data:`LANE_ROWS`, LANES): each lane's own plant, or ``None``."""
    _sweeps(chain, W, M, nl, n, lanes)
    _solve(M, W, nl, n)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def chain_fd(chain, grav, q, qd, tau, qdd, nl, S, Mm):
    """qdd (n, L) of the chain for lanes [0, nl) of q, qd, tau (n, L).

    ``chain`` = :meth:`~dynshape.dynamics.chain.ChainParameters.lanes` (kind, rotation, translation,
    axis, mass, com, inertia, drive); scratch S from :func:`chain_scratch` (for ``grav``) and
    Mm (n, n, LANES).
    """
    n = q.shape[0]
    W = S.reshape(S.size)
    for i in range(n):
        Wb = _row(W, i + 1)
        for ln in range(nl):
            Wb[_Q * _P + ln] = q[i, ln]
            Wb[_QD * _P + ln] = qd[i, ln]
            Wb[_B * _P + ln] = tau[i, ln]
    fd_core(chain, W, Mm.reshape(Mm.size), nl, n)
    for i in range(n):
        Wb = _row(W, i + 1)
        for ln in range(nl):
            qdd[i, ln] = Wb[_B * _P + ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def chain_id(chain, S, Mm, q, qd, qdd, tau):
    """Inverse dynamics tau (K, n) [N m] = M(q) qdd + h(q, qd) - tau_f(qd) (gravity, armature and joint
    friction included) at K states q, qd,
    qdd (K, n), LANES states at a time; S from :func:`chain_scratch`, Mm (n, n, LANES) scratch."""
    K, n = q.shape
    W = S.reshape(S.size)
    M = Mm.reshape(Mm.size)
    for b0 in range(0, K, _L):
        nl = min(_L, K - b0)
        for i in range(n):
            Wb = _row(W, i + 1)
            for ln in range(nl):
                Wb[_Q * _P + ln] = q[b0 + ln, i]
                Wb[_QD * _P + ln] = qd[b0 + ln, i]
                Wb[_B * _P + ln] = 0.0
        _sweeps(chain, W, M, nl, n)
        for i in range(n):
            Wb = _row(W, i + 1)  # column 64 holds -h
            for ln in range(nl):
                t = -Wb[_B * _P + ln]
                for j in range(n):
                    at = (i * n + j) if i <= j else (j * n + i)
                    t += M[at * _L + ln] * qdd[b0 + ln, j]
                tau[b0 + ln, i] = t


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, inline="always")
def fd_one(chain, W, Mf, q, qd, tau, qdd):
    """qdd (n,) [rad/s^2] of one state q, qd, tau (n,) on lane 0 of the flat scratch W
    (:func:`chain_scratch` reshaped to 1-D) with Mf flat (n n LANES) scratch: one configuration at a
    time, for the planner's compiled integrators (:mod:`dynshape.planning._chain_integrators`)."""
    n = q.shape[0]
    for i in range(n):
        b = ((i + 1) * NC) * _P
        W[b + _Q * _P] = q[i]
        W[b + _QD * _P] = qd[i]
        W[b + _B * _P] = tau[i]
    fd_core(chain, W, Mf, np.int64(1), n)  # not a literal 1: fd_core's one specialisation
    for i in range(n):
        qdd[i] = W[((i + 1) * NC + _B) * _P]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def chain_tip(chain, tip, q, nl, S, out):
    """Task point (x, y, z) of lanes [0, nl) of q (n, L) into out (3, L) [m]; tip = (joint, x, y, z),
    the point in that joint's frame [m]; S from :func:`chain_scratch`."""
    kind, Rp, pp, axis, _, _, _, _ = chain
    W = S.reshape(S.size)
    tj = int(tip[0])
    t0, t1, t2 = tip[1], tip[2], tip[3]
    for i in range(tj + 1):
        r = i + 1
        rp = (Rp[i, 0, 0], Rp[i, 0, 1], Rp[i, 0, 2], Rp[i, 1, 0], Rp[i, 1, 1], Rp[i, 1, 2],
              Rp[i, 2, 0], Rp[i, 2, 1], Rp[i, 2, 2])
        tp = (pp[i, 0], pp[i, 1], pp[i, 2])
        ax = (axis[i, 0], axis[i, 1], axis[i, 2])
        rev = 1.0 if kind[i] == 0 else 0.0
        V = _rows(W, r - 1)  # parent, then this joint
        cur = NC * _P
        for ln in range(nl):
            V[cur + _Q * _P + ln] = q[i, ln]
        for ln in range(nl):
            Pr, Po = _parent(V, ln)
            R, o, _ = _frame(Pr, Po, rp, tp, ax, rev, V[cur + _Q * _P + ln])
            _put3(V, cur + ln, R[0], R[1], R[2])
            _put3(V, cur + 3 * _P + ln, R[3], R[4], R[5])
            _put3(V, cur + 6 * _P + ln, R[6], R[7], R[8])
            _put3(V, cur + 9 * _P + ln, o[0], o[1], o[2])
    Wb = _row(W, tj + 1)
    for r in range(3):
        for ln in range(nl):
            out[r, ln] = (Wb[(9 + r) * _P + ln] + Wb[3 * r * _P + ln] * t0
                          + Wb[(3 * r + 1) * _P + ln] * t1 + Wb[(3 * r + 2) * _P + ln] * t2)
