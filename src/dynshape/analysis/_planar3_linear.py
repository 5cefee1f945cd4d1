"""The RK4 step of the planar 3-joint chain (the reference arm) and its Jacobians, unrolled.

:func:`stage3` is :func:`dynshape.analysis._planar_linear._stage` for n = 3 written as straight-line
code on scalars: the kinematics of :func:`~dynshape.dynamics.planar.kin`, the forward dynamics of
:func:`~dynshape.dynamics.planar.fd` (Newton-Euler bias, composite-sum M, Cholesky solve) and the
six forward-mode sweeps of :func:`~dynshape.analysis._planar_linear._rnea_tangent`, each with the
same operations in the same order (so the same numbers, bit for bit on the test motions), but the
values shared by the six sweeps computed once and nothing held in scratch arrays. Angles [rad],
torques [N m]; the planar table of :func:`dynshape.dynamics.planar.planar_chain`.

:func:`step3` is :func:`~dynshape.analysis._planar_linear._step` for n = 3 over it: the same chain
of the stage Jacobians (same operations, same order), the F and G columns side by side in one
scratch block, loops of constant length.

A specialised copy of the planar forward dynamics and its Cholesky solve, kept because it pays:
``benchmarks/planar3_linear.py`` measures the linearised step at about 5.6x the generic loops
(1.3 against 7.2 us per step on the reference arm), with the same numbers. :func:`forward3` is the
stage's forward part alone: :mod:`._planar3_split` builds the covariance's path on it (the nominal
first, then the Jacobians of many steps at once, about 1.6x step3; step3 stays its reference).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.friction import friction_resistance, friction_slope
from dynshape.dynamics.lane_math import rk4_increment

__all__ = ["forward3", "scratch3", "stage3", "step3"]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _rnea3(gx, gy, o, e, m, izz, qd, qdd):
    """Newton-Euler of :func:`~dynshape.dynamics.planar.rnea` for 3 joints: the accumulated link
    rates w, accelerations al, link forces f (fx0, fy0, fx1, ...) and tau, as tuples."""
    o0x, o0y, o1x, o1y, o2x, o2y = o
    e0x, e0y, e1x, e1y, e2x, e2y = e
    ax = -gx
    ay = -gy
    w0 = 0.0 + qd[0]
    al0 = 0.0 + qdd[0]
    fx0 = m[0] * (ax - al0 * e0y - w0 * w0 * e0x)
    fy0 = m[0] * (ay + al0 * e0x - w0 * w0 * e0y)
    dx, dy = o1x - o0x, o1y - o0y
    ax += -al0 * dy - w0 * w0 * dx
    ay += al0 * dx - w0 * w0 * dy
    w1 = w0 + qd[1]
    al1 = al0 + qdd[1]
    fx1 = m[1] * (ax - al1 * e1y - w1 * w1 * e1x)
    fy1 = m[1] * (ay + al1 * e1x - w1 * w1 * e1y)
    dx, dy = o2x - o1x, o2y - o1y
    ax += -al1 * dy - w1 * w1 * dx
    ay += al1 * dx - w1 * w1 * dy
    w2 = w1 + qd[2]
    al2 = al1 + qdd[2]
    fx2 = m[2] * (ax - al2 * e2y - w2 * w2 * e2x)
    fy2 = m[2] * (ay + al2 * e2x - w2 * w2 * e2y)
    mom = 0.0 + (izz[2] * al2 + e2x * fy2 - e2y * fx2)
    t2 = mom
    sfx, sfy = 0.0 + fx2, 0.0 + fy2
    mom += izz[1] * al1 + e1x * fy1 - e1y * fx1
    mom += dx * sfy - dy * sfx
    t1 = mom
    sfx += fx1
    sfy += fy1
    dx, dy = o1x - o0x, o1y - o0y
    mom += izz[0] * al0 + e0x * fy0 - e0y * fx0
    mom += dx * sfy - dy * sfx
    return (w0, w1, w2), (al0, al1, al2), (fx0, fy0, fx1, fy1, fx2, fy2), (mom, t1, t2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _tangent3(j, o, e, m, w, al, f):
    """d tau_ID along direction j of (q, q') (j < 3: q_j, else q'_{j-3}), qdd held fixed, from the
    values of :func:`_rnea3` (:func:`~dynshape.analysis._planar_linear._rnea_tangent` unrolled)."""
    o0x, o0y, o1x, o1y, o2x, o2y = o
    e0x, e0y, e1x, e1y, e2x, e2y = e
    w0, w1, w2 = w
    al0, al1, al2 = al
    fx0, fy0, fx1, fy1, fx2, fy2 = f
    jq = j if j < 3 else 4  # the first joint whose absolute angle moves
    g0 = 1.0 if 0 >= jq else 0.0
    g1 = 1.0 if 1 >= jq else 0.0
    g2 = 1.0 if 2 >= jq else 0.0
    dw0 = 1.0 if j == 3 else 0.0
    dw1 = 1.0 if 3 <= j <= 4 else 0.0
    dw2 = 1.0 if j >= 3 else 0.0
    do1x = 0.0 - g0 * (o1y - o0y)
    do1y = 0.0 + g0 * (o1x - o0x)
    do2x = do1x - g1 * (o2y - o1y)
    do2y = do1y + g1 * (o2x - o1x)
    de0x, de0y = -g0 * e0y, g0 * e0x
    de1x, de1y = -g1 * e1y, g1 * e1x
    de2x, de2y = -g2 * e2y, g2 * e2x
    dax = 0.0
    day = 0.0
    dfx0 = m[0] * (dax - al0 * de0y - 2.0 * w0 * dw0 * e0x - w0 * w0 * de0x)
    dfy0 = m[0] * (day + al0 * de0x - 2.0 * w0 * dw0 * e0y - w0 * w0 * de0y)
    dx, dy = o1x - o0x, o1y - o0y
    ddx, ddy = do1x - 0.0, do1y - 0.0
    dax += -al0 * ddy - 2.0 * w0 * dw0 * dx - w0 * w0 * ddx
    day += al0 * ddx - 2.0 * w0 * dw0 * dy - w0 * w0 * ddy
    dfx1 = m[1] * (dax - al1 * de1y - 2.0 * w1 * dw1 * e1x - w1 * w1 * de1x)
    dfy1 = m[1] * (day + al1 * de1x - 2.0 * w1 * dw1 * e1y - w1 * w1 * de1y)
    dx, dy = o2x - o1x, o2y - o1y
    ddx, ddy = do2x - do1x, do2y - do1y
    dax += -al1 * ddy - 2.0 * w1 * dw1 * dx - w1 * w1 * ddx
    day += al1 * ddx - 2.0 * w1 * dw1 * dy - w1 * w1 * ddy
    dfx2 = m[2] * (dax - al2 * de2y - 2.0 * w2 * dw2 * e2x - w2 * w2 * de2x)
    dfy2 = m[2] * (day + al2 * de2x - 2.0 * w2 * dw2 * e2y - w2 * w2 * de2y)
    dmom = 0.0 + (de2x * fy2 + e2x * dfy2 - de2y * fx2 - e2y * dfx2)
    t2 = dmom
    sfx, sfy, dsfx, dsfy = 0.0 + fx2, 0.0 + fy2, 0.0 + dfx2, 0.0 + dfy2
    dmom += de1x * fy1 + e1x * dfy1 - de1y * fx1 - e1y * dfx1
    dmom += ddx * sfy + dx * dsfy - ddy * sfx - dy * dsfx
    t1 = dmom
    sfx += fx1
    sfy += fy1
    dsfx += dfx1
    dsfy += dfy1
    dx, dy = o1x - o0x, o1y - o0y
    ddx, ddy = do1x - 0.0, do1y - 0.0
    dmom += de0x * fy0 + e0x * dfy0 - de0y * fx0 - e0y * dfx0
    dmom += ddx * sfy + dx * dsfy - ddy * sfx - dy * dsfx
    return dmom, t1, t2


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _solve3(l00, l10, l11, l20, l21, l22, b0, b1, b2):
    """L L^T x = b for the lower factor L (:func:`~dynshape.dynamics.lane_math.chol_subst` unrolled)."""
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return x0, x1, x2


@njit(cache=True, nogil=True, error_model="numpy")
def _with_drive(P, v, bias):
    """The bias torques (3-tuple) plus each joint's friction resistance -tau_f (rows 12-14 of P;
    :func:`dynshape.dynamics.friction.friction_resistance`), the joints without friction untouched."""
    b0, b1, b2 = bias
    if P[12, 0] != 0.0 or P[13, 0] != 0.0:
        b0 = b0 + friction_resistance(v[0], P[12, 0], P[13, 0], P[14, 0])
    if P[12, 1] != 0.0 or P[13, 1] != 0.0:
        b1 = b1 + friction_resistance(v[1], P[12, 1], P[13, 1], P[14, 1])
    if P[12, 2] != 0.0 or P[13, 2] != 0.0:
        b2 = b2 + friction_resistance(v[2], P[12, 2], P[13, 2], P[14, 2])
    return b0, b1, b2


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def forward3(P, g, q, v, u):
    """The stage's values at (q, v) under torque u (3,): the joint origins o and centre-of-mass
    offsets e (6-tuples, x and y per link), the Cholesky factor (l00, l10, l11, l20, l21, l22) of
    M(q) and the acceleration (3-tuple)."""
    m = (P[5, 0], P[5, 1], P[5, 2])
    izz = (P[10, 0], P[10, 1], P[10, 2])
    gx, gy = g[0], g[1]
    # kinematics (kin): joint origins and centre-of-mass offsets
    o0x, o0y = P[8, 0], P[9, 0]
    ang = P[0, 0] + q[0]
    c, s = math.cos(ang), math.sin(ang)
    e0x, e0y = c * P[3, 0] - s * P[4, 0], s * P[3, 0] + c * P[4, 0]
    o1x = o0x + (c * P[1, 0] - s * P[2, 0])
    o1y = o0y + (s * P[1, 0] + c * P[2, 0])
    ang += P[0, 1] + q[1]
    c, s = math.cos(ang), math.sin(ang)
    e1x, e1y = c * P[3, 1] - s * P[4, 1], s * P[3, 1] + c * P[4, 1]
    o2x = o1x + (c * P[1, 1] - s * P[2, 1])
    o2y = o1y + (s * P[1, 1] + c * P[2, 1])
    ang += P[0, 2] + q[2]
    c, s = math.cos(ang), math.sin(ang)
    e2x, e2y = c * P[3, 2] - s * P[4, 2], s * P[3, 2] + c * P[4, 2]
    o = (o0x, o0y, o1x, o1y, o2x, o2y)
    e = (e0x, e0y, e1x, e1y, e2x, e2y)
    # forward dynamics (fd): bias from Newton-Euler at zero acceleration, M by composite sums
    _, _, _, bias = _rnea3(gx, gy, o, e, m, izz, v, (0.0, 0.0, 0.0))
    c0x, c0y, c1x, c1y, c2x, c2y = o0x + e0x, o0y + e0y, o1x + e1x, o1y + e1y, o2x + e2x, o2y + e2y
    t2 = m[2] * ((c2x - o2x) * (c2x - o2x) + (c2y - o2y) * (c2y - o2y))
    m22 = 0.0 + t2 + izz[2]
    m12 = 0.0 + m[2] * ((c2x - o1x) * (c2x - o2x) + (c2y - o1y) * (c2y - o2y)) + izz[2]
    m02 = 0.0 + m[2] * ((c2x - o0x) * (c2x - o2x) + (c2y - o0y) * (c2y - o2y)) + izz[2]
    m11 = (0.0 + m[1] * ((c1x - o1x) * (c1x - o1x) + (c1y - o1y) * (c1y - o1y)) + izz[1]
           + m[2] * ((c2x - o1x) * (c2x - o1x) + (c2y - o1y) * (c2y - o1y)) + izz[2])
    m01 = (0.0 + m[1] * ((c1x - o0x) * (c1x - o1x) + (c1y - o0y) * (c1y - o1y)) + izz[1]
           + m[2] * ((c2x - o0x) * (c2x - o1x) + (c2y - o0y) * (c2y - o1y)) + izz[2])
    m00 = (0.0 + m[0] * ((c0x - o0x) * (c0x - o0x) + (c0y - o0y) * (c0y - o0y)) + izz[0]
           + m[1] * ((c1x - o0x) * (c1x - o0x) + (c1y - o0y) * (c1y - o0y)) + izz[1]
           + m[2] * ((c2x - o0x) * (c2x - o0x) + (c2y - o0y) * (c2y - o0y)) + izz[2])
    bias = _with_drive(P, v, bias)
    if P[11, 0] != 0.0 or P[11, 1] != 0.0 or P[11, 2] != 0.0:  # the armature
        m00, m11, m22 = m00 + P[11, 0], m11 + P[11, 1], m22 + P[11, 2]
    l00 = math.sqrt(m00)
    l10 = m01 / l00
    l20 = m02 / l00
    l11 = math.sqrt(m11 - l10 * l10)
    l21 = (m12 - l20 * l10) / l11
    l22 = math.sqrt(m22 - l20 * l20 - l21 * l21)
    a0, a1, a2 = _solve3(l00, l10, l11, l20, l21, l22, u[0] - bias[0], u[1] - bias[1], u[2] - bias[2])
    return o, e, (l00, l10, l11, l20, l21, l22), (a0, a1, a2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def stage3(P, g, q, v, u, a, jac, A, B):
    """Acceleration a (3,) at (q, v) under torque u (3,) and, if ``jac``, the stage's state matrix
    A (6, 6) = [[0, I], [da/dq, da/dv]] and input matrix B (6, 3) = [[0], [M^-1]]."""
    o, e, chol, acc = forward3(P, g, q, v, u)
    a0, a1, a2 = acc
    a[0], a[1], a[2] = a0, a1, a2
    if not jac:
        return
    m = (P[5, 0], P[5, 1], P[5, 2])
    izz = (P[10, 0], P[10, 1], P[10, 2])
    gx, gy = g[0], g[1]
    l00, l10, l11, l20, l21, l22 = chol
    for r in range(6):
        for cc in range(6):
            A[r, cc] = 0.0
    for i in range(3):
        A[i, 3 + i] = 1.0
        B[i, 0], B[i, 1], B[i, 2] = 0.0, 0.0, 0.0
    for j in range(3):  # B = [[0], [M^-1]], column by column
        x0, x1, x2 = _solve3(l00, l10, l11, l20, l21, l22, 1.0 if j == 0 else 0.0,
                             1.0 if j == 1 else 0.0, 1.0 if j == 2 else 0.0)
        B[3, j], B[4, j], B[5, j] = x0, x1, x2
    w, al, f, _ = _rnea3(gx, gy, o, e, m, izz, v, (a0, a1, a2))
    for j in range(6):  # da/dx_j = -M^-1 dtau_ID/dx_j
        d0, d1, d2 = _tangent3(j, o, e, m, w, al, f)
        if j >= 3:  # the joint friction's slope
            i = j - 3
            if P[12, i] != 0.0 or P[13, i] != 0.0:
                d = friction_slope(v[i], P[12, i], P[13, i], P[14, i])
                d0 += d if i == 0 else 0.0
                d1 += d if i == 1 else 0.0
                d2 += d if i == 2 else 0.0
        for i in range(3):
            acc = 0.0
            acc -= B[3 + i, 0] * d0
            acc -= B[3 + i, 1] * d1
            acc -= B[3 + i, 2] * d2
            A[3 + i, j] = acc


@njit(cache=True, nogil=True, error_model="numpy")
def scratch3():
    """Scratch of :func:`step3`: a (3,), A (6, 6), B (6, 3), the stage tangents (4, 6, 9), c times
    the previous ones (6, 9), the stage states (2, 3) and rates (2, 4, 3)."""
    return (np.empty(3), np.empty((6, 6)), np.empty((6, 3)), np.empty((4, 6, 9)), np.empty((6, 9)),
            np.empty((2, 3)), np.empty((2, 4, 3)))


@njit(cache=True, nogil=True, error_model="numpy")
def step3(P, g, q, v, u, h, F, G, S):
    """One RK4 step of the 3-joint chain (q, v (3,) updated in place); with F (6, 6), G (6, 3) not
    empty also its Jacobians. Returns whether the new state is finite. S: :func:`scratch3`."""
    a, A, B, T, cT, xs, rate = S
    jac = F.shape[0] > 0
    for i in range(3):
        xs[0, i] = q[i]
        xs[1, i] = v[i]
    for st in range(4):
        stage3(P, g, xs[0], xs[1], u, a, jac, A, B)
        for i in range(3):
            rate[0, st, i] = xs[1, i]
            rate[1, st, i] = a[i]
        if jac:  # [kx | ku]_st = A_st ([I | 0] + c [kx | ku]_{st-1}) + [0 | B_st]
            c = 0.0 if st == 0 else (h if st == 3 else 0.5 * h)
            if st > 0:
                for k in range(6):
                    for cc in range(9):
                        cT[k, cc] = c * T[st - 1, k, cc]
            for r in range(6):  # A's top rows are [0, I]: one term each
                for cc in range(9):
                    s = A[r, cc] if cc < 6 else B[r, cc - 6]
                    if st > 0:
                        if r < 3:
                            s += A[r, 3 + r] * cT[3 + r, cc]
                        else:
                            for k in range(6):
                                s += A[r, k] * cT[k, cc]
                    T[st, r, cc] = s
        if st < 3:
            c = h if st == 2 else 0.5 * h
            for i in range(3):
                xs[0, i] = q[i] + c * rate[0, st, i]
                xs[1, i] = v[i] + c * rate[1, st, i]
    finite = True
    for i in range(3):
        q[i] = q[i] + rk4_increment(h, rate[0, 0, i], rate[0, 1, i], rate[0, 2, i], rate[0, 3, i])
        v[i] = v[i] + rk4_increment(h, rate[1, 0, i], rate[1, 1, i], rate[1, 2, i], rate[1, 3, i])
        finite = finite and np.isfinite(q[i]) and np.isfinite(v[i])
    if jac:
        for r in range(6):
            for cc in range(6):
                F[r, cc] = (1.0 if r == cc else 0.0) + rk4_increment(h, T[0, r, cc], T[1, r, cc],
                                                                     T[2, r, cc], T[3, r, cc])
            for cc in range(3):
                G[r, cc] = rk4_increment(h, T[0, r, 6 + cc], T[1, r, 6 + cc], T[2, r, 6 + cc],
                                         T[3, r, 6 + cc])
    return finite
