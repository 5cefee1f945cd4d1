"""The planar 3-joint chain (the reference arm) in closed form, one RK4 step per lane in registers.

The generic planar kernel of :mod:`dynshape.simulation._rollout` runs one short loop over the lanes per
arithmetic statement; those loops touch many views of one scratch array, LLVM cannot prove them
apart and leaves most of them scalar. Here the whole RK4 step of one trial (four forward-dynamics
evaluations, the braking damper at every stage) is straight-line code on scalars inside a single
loop over the lanes, with the planar table read into registers before it; LLVM vectorises that
loop. Same recursions as ``_planar_fd`` (Newton-Euler for h, composite bodies for M), unrolled for
three joints, and an LDL^T solve. Angles in [rad], torques in [N m], the step in [s].
"""

from __future__ import annotations

from numba import njit

from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import sincos as _sincos

__all__ = ["rk4_planar3"]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, inline="always")
def _fd3(pp, gx, gy, q0, q1, q2, w0, w1, w2, t0, t1, t2):
    """qdd of the planar 3-joint chain; pp = the used entries pRC = P[R, C] of the planar table."""
    p00, p01, p02, p10, p11, p20, p21, p30, p31, p32, p40, p41, p42, p50, p51, p52, p60, p61, p62, p71 = pp
    a0 = p00 + q0
    a1 = a0 + p01 + q1
    a2 = a1 + p02 + q2
    o0 = w0
    o1 = o0 + w1
    o2 = o1 + w2
    s0, c0 = _sincos(a0)
    s1, c1 = _sincos(a1)
    s2, c2 = _sincos(a2)
    d0x = c0 * p10 - s0 * p20
    d0y = s0 * p10 + c0 * p20
    d1x = c1 * p11 - s1 * p21
    d1y = s1 * p11 + c1 * p21
    e0x = c0 * p30 - s0 * p40
    e0y = s0 * p30 + c0 * p40
    e1x = c1 * p31 - s1 * p41
    e1y = s1 * p31 + c1 * p41
    e2x = c2 * p32 - s2 * p42
    e2y = s2 * p32 + c2 * p42
    ax = -gx
    ay = -gy
    r0 = o0 * o0
    f0x = p50 * (ax - r0 * e0x)
    f0y = p50 * (ay - r0 * e0y)
    ax -= r0 * d0x
    ay -= r0 * d0y
    r1 = o1 * o1
    f1x = p51 * (ax - r1 * e1x)
    f1y = p51 * (ay - r1 * e1y)
    ax -= r1 * d1x
    ay -= r1 * d1y
    r2 = o2 * o2
    f2x = p52 * (ax - r2 * e2x)
    f2y = p52 * (ay - r2 * e2y)
    h2 = e2x * f2y - e2y * f2x
    j2 = p62
    s2x = p52 * e2x
    s2y = p52 * e2y
    h1 = e1x * f1y - e1y * f1x + d1x * f2y - d1y * f2x + h2
    F1x = f1x + f2x
    F1y = f1y + f2y
    j1 = p61 + j2 + 2.0 * (d1x * s2x + d1y * s2y)
    s1x = p51 * e1x + s2x + p71 * d1x
    s1y = p51 * e1y + s2y + p71 * d1y
    h0 = e0x * f0y - e0y * f0x + d0x * F1y - d0y * F1x + h1
    j0 = p60 + j1 + 2.0 * (d0x * s1x + d0y * s1y)
    m00 = j0
    m11 = j1
    m22 = j2
    m01 = j1 + d0x * s1x + d0y * s1y
    m12 = j2 + d1x * s2x + d1y * s2y
    m02 = j2 + (d1x + d0x) * s2x + (d1y + d0y) * s2y
    b0 = t0 - h0
    b1 = t1 - h1
    b2 = t2 - h2
    # LDL^T solve of the SPD 3x3
    i0 = 1.0 / m00
    l10 = m01 * i0
    l20 = m02 * i0
    d1 = m11 - l10 * m01
    i1 = 1.0 / d1
    u21 = m12 - l20 * m01
    l21 = u21 * i1
    d2 = m22 - l20 * m02 - l21 * u21
    y1 = b1 - l10 * b0
    y2 = b2 - l20 * b0 - l21 * y1
    x2 = y2 / d2
    x1 = y1 * i1 - l21 * x2
    x0 = b0 * i0 - l10 * x1 - l20 * x2
    return x0, x1, x2

@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def rk4_planar3(P, g2, h, x, v, base, brk, damping, limits, nl):
    """:func:`dynshape.simulation._rollout._rk4` of a planar 3-joint chain for lanes [0, nl) of x, v (3, L).

    One loop over the lanes whose body is the whole step in registers, so LLVM vectorises it.
    """
    gx, gy = g2[0], g2[1]
    pp = (P[0, 0], P[0, 1], P[0, 2], P[1, 0], P[1, 1], P[2, 0], P[2, 1], P[3, 0], P[3, 1], P[3, 2],
          P[4, 0], P[4, 1], P[4, 2], P[5, 0], P[5, 1], P[5, 2], P[6, 0], P[6, 1], P[6, 2], P[7, 1])
    c0, c1, c2 = damping[0], damping[1], damping[2]
    L0, L1, L2 = limits[0], limits[1], limits[2]
    hh = 0.5 * h
    sixth, third = 1.0 / 6.0, 1.0 / 3.0
    for ln in range(nl):
        q0, q1, q2 = x[0, ln], x[1, ln], x[2, ln]
        w0, w1, w2 = v[0, ln], v[1, ln], v[2, ln]
        u0, u1, u2 = base[0, ln], base[1, ln], base[2, ln]
        bk = brk[ln]
        # stage 1
        k1a, k1b, k1c = _fd3(pp, gx, gy, q0, q1, q2, w0, w1, w2,
                              u0 + bk * min(max(-c0 * w0, -L0), L0), u1 + bk * min(max(-c1 * w1, -L1), L1),
                              u2 + bk * min(max(-c2 * w2, -L2), L2))
        p0, p1, p2 = q0 + hh * w0, q1 + hh * w1, q2 + hh * w2
        z0, z1, z2 = w0 + hh * k1a, w1 + hh * k1b, w2 + hh * k1c
        k2a, k2b, k2c = _fd3(pp, gx, gy, p0, p1, p2, z0, z1, z2,
                              u0 + bk * min(max(-c0 * z0, -L0), L0), u1 + bk * min(max(-c1 * z1, -L1), L1),
                              u2 + bk * min(max(-c2 * z2, -L2), L2))
        p0, p1, p2 = q0 + hh * z0, q1 + hh * z1, q2 + hh * z2
        y0, y1, y2 = w0 + hh * k2a, w1 + hh * k2b, w2 + hh * k2c
        k3a, k3b, k3c = _fd3(pp, gx, gy, p0, p1, p2, y0, y1, y2,
                              u0 + bk * min(max(-c0 * y0, -L0), L0), u1 + bk * min(max(-c1 * y1, -L1), L1),
                              u2 + bk * min(max(-c2 * y2, -L2), L2))
        p0, p1, p2 = q0 + h * y0, q1 + h * y1, q2 + h * y2
        r0, r1, r2 = w0 + h * k3a, w1 + h * k3b, w2 + h * k3c
        k4a, k4b, k4c = _fd3(pp, gx, gy, p0, p1, p2, r0, r1, r2,
                              u0 + bk * min(max(-c0 * r0, -L0), L0), u1 + bk * min(max(-c1 * r1, -L1), L1),
                              u2 + bk * min(max(-c2 * r2, -L2), L2))
        x[0, ln] = q0 + (w0 * sixth + z0 * third + y0 * third + r0 * sixth) * h
        x[1, ln] = q1 + (w1 * sixth + z1 * third + y1 * third + r1 * sixth) * h
        x[2, ln] = q2 + (w2 * sixth + z2 * third + y2 * third + r2 * sixth) * h
        v[0, ln] = w0 + (k1a * sixth + k2a * third + k3a * third + k4a * sixth) * h
        v[1, ln] = w1 + (k1b * sixth + k2b * third + k3b * third + k4b * sixth) * h
        v[2, ln] = w2 + (k1c * sixth + k2c * third + k3c * third + k4c * sixth) * h
