"""The planar 3-joint chain (the reference arm) in closed form, one RK4 step per lane in registers.

A specialised copy of the planar forward dynamics (the general one, one configuration at a time, is
:func:`dynshape.dynamics.planar.fd`), kept because it pays: the whole RK4 step of one trial (four
forward-dynamics evaluations, the braking damper at every stage) is straight-line code on scalars
inside a single loop over the lanes, with the planar table read into registers before it, and LLVM
vectorises that loop. ``benchmarks/planar3_step.py`` measures it at about 5x the general serial
chain's lane step (:mod:`dynshape.simulation._chain_rk4`, what the reference arm would take without
it) and 4x the generic planar lane step the library once had (loops over the lanes per statement,
on views of one scratch that LLVM could not prove apart): 44 against 212 and 176 ns per
trial-step. Newton-Euler for h and composite bodies for M (the composite terms of the planar
table), unrolled for three joints, and an LDL^T solve: the simulator's own arithmetic, which its
Monte Carlo numbers are bit for bit. Angles in [rad], torques in [N m], the step in [s].

Joint friction and armature (rows 11-14 of the planar table, :mod:`dynshape.dynamics.friction`) take a
second copy of the step's loop, chosen once per call, so that an arm without joint dynamics (the
reference arm) runs the loop without their arithmetic (twelve branch-free tanh per trial-step), its
numbers and its speed as before they existed.
"""

from __future__ import annotations

from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.friction import friction_resistance as _resistance
from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import LANES
from dynshape.dynamics.lane_math import rk4_lane_increment as _increment
from dynshape.dynamics.lane_math import sincos as _sincos
from dynshape.simulation._slots import slot_rows

_S3 = slot_rows(3)

__all__ = ["brake_step_planar3", "step_planar3", "tip_planar3"]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _sincos3(pp, q0, q1, q2):
    """(s0, c0, s1, c1, s2, c2): sin and cos of the three links' world angles at joint angles q."""
    a0 = pp[0] + q0
    a1 = a0 + pp[1] + q1
    a2 = a1 + pp[2] + q2
    s0, c0 = _sincos(a0)
    s1, c1 = _sincos(a1)
    s2, c2 = _sincos(a2)
    return s0, c0, s1, c1, s2, c2


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _fd3(pp, gx, gy, sc, w0, w1, w2, t0, t1, t2, jd, on):
    """qdd of the planar 3-joint chain; pp = the used entries pRC = P[R, C] of the planar table,
    sc = :func:`_sincos3` of the joint angles; with ``on`` (a constant of the caller) the joint
    dynamics jd = (armature (3), b (3), f (3), v_s (3)) too."""
    _, _, _, p10, p11, p20, p21, p30, p31, p32, p40, p41, p42, p50, p51, p52, p60, p61, p62, p71 = pp
    s0, c0, s1, c1, s2, c2 = sc
    o0 = w0
    o1 = o0 + w1
    o2 = o1 + w2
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
    if on:
        a0, a1, a2, v0, v1, v2, f0, f1, f2, s0_, s1_, s2_ = jd
        m00 += a0
        m11 += a1
        m22 += a2
        b0 -= _resistance(w0, v0, f0, s0_)
        b1 -= _resistance(w1, v1, f1, s1_)
        b2 -= _resistance(w2, v2, f2, s2_)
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

@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _table(P, damping, limits):
    """The planar table's used entries (see :func:`_fd3`), the damper's (c0, c1, c2, L0, L1, L2) and the
    joint dynamics (armature, b, f, v_s of the three joints: rows 11-14)."""
    pp = (P[0, 0], P[0, 1], P[0, 2], P[1, 0], P[1, 1], P[2, 0], P[2, 1], P[3, 0], P[3, 1], P[3, 2],
          P[4, 0], P[4, 1], P[4, 2], P[5, 0], P[5, 1], P[5, 2], P[6, 0], P[6, 1], P[6, 2], P[7, 1])
    jd = (P[11, 0], P[11, 1], P[11, 2], P[12, 0], P[12, 1], P[12, 2], P[13, 0], P[13, 1], P[13, 2],
          P[14, 0], P[14, 1], P[14, 2])
    return pp, (damping[0], damping[1], damping[2], limits[0], limits[1], limits[2]), jd


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _lane_table(PL, ln):
    """:func:`_table`'s entries of lane ln's own planar table: PL (PLANAR_ROWS * 3, LANES), entry
    P[r, c] of lane ln at PL[3 r + c, ln] (a model-error ensemble: a plant per lane)."""
    pp = (PL[0, ln], PL[1, ln], PL[2, ln], PL[3, ln], PL[4, ln], PL[6, ln], PL[7, ln], PL[9, ln], PL[10, ln],
          PL[11, ln], PL[12, ln], PL[13, ln], PL[14, ln], PL[15, ln], PL[16, ln], PL[17, ln], PL[18, ln],
          PL[19, ln], PL[20, ln], PL[22, ln])
    jd = (PL[33, ln], PL[34, ln], PL[35, ln], PL[36, ln], PL[37, ln], PL[38, ln], PL[39, ln], PL[40, ln],
          PL[41, ln], PL[42, ln], PL[43, ln], PL[44, ln])
    return pp, jd


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _damped(u, bk, cl, w0, w1, w2):
    """Torques u + bk * clip(-c * w, -L, L) of the three joints (the damper on when bk = 1)."""
    c0, c1, c2, L0, L1, L2 = cl
    return (u[0] + bk * min(max(-c0 * w0, -L0), L0), u[1] + bk * min(max(-c1 * w1, -L1), L1),
            u[2] + bk * min(max(-c2 * w2, -L2), L2))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _rk4_lane(pp, gx, gy, h, cl, q, w, u, bk, sc, jd, on):
    """One RK4 step of length h [s] of one lane: state q, w (3-tuples), held torques u, damper flag bk,
    sc = :func:`_sincos3` (q), joint dynamics jd when ``on``; the new (q, w) as 3-tuples."""
    q0, q1, q2 = q
    w0, w1, w2 = w
    hh = 0.5 * h
    t0, t1, t2 = _damped(u, bk, cl, w0, w1, w2)
    k1a, k1b, k1c = _fd3(pp, gx, gy, sc, w0, w1, w2, t0, t1, t2, jd, on)
    p0, p1, p2 = q0 + hh * w0, q1 + hh * w1, q2 + hh * w2
    z0, z1, z2 = w0 + hh * k1a, w1 + hh * k1b, w2 + hh * k1c
    t0, t1, t2 = _damped(u, bk, cl, z0, z1, z2)
    k2a, k2b, k2c = _fd3(pp, gx, gy, _sincos3(pp, p0, p1, p2), z0, z1, z2, t0, t1, t2, jd, on)
    p0, p1, p2 = q0 + hh * z0, q1 + hh * z1, q2 + hh * z2
    y0, y1, y2 = w0 + hh * k2a, w1 + hh * k2b, w2 + hh * k2c
    t0, t1, t2 = _damped(u, bk, cl, y0, y1, y2)
    k3a, k3b, k3c = _fd3(pp, gx, gy, _sincos3(pp, p0, p1, p2), y0, y1, y2, t0, t1, t2, jd, on)
    p0, p1, p2 = q0 + h * y0, q1 + h * y1, q2 + h * y2
    r0, r1, r2 = w0 + h * k3a, w1 + h * k3b, w2 + h * k3c
    t0, t1, t2 = _damped(u, bk, cl, r0, r1, r2)
    k4a, k4b, k4c = _fd3(pp, gx, gy, _sincos3(pp, p0, p1, p2), r0, r1, r2, t0, t1, t2, jd, on)
    return ((q0 + _increment(h, w0, z0, y0, r0), q1 + _increment(h, w1, z1, y1, r1),
             q2 + _increment(h, w2, z2, y2, r2)),
            (w0 + _increment(h, k1a, k2a, k3a, k4a), w1 + _increment(h, k1b, k2b, k3b, k4b),
             w2 + _increment(h, k1c, k2c, k3c, k4c)))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def step_planar3(P, g2, h, Y, hold, damping, limits, lower, upper, tip, nl, PL=None):
    """:func:`_step3` with the joint dynamics of rows 11-13 of ``P`` where any is non-zero (one copy of
    the loop each, so that the one without them vectorises as before). ``PL``: each lane's own planar
    table (:func:`_lane_table`; its dynamics, the kinematics stay ``P``'s; PL[45, 0] non-zero where a
    lane of the block has joint dynamics), or ``None``: ``P`` for all."""
    on = False
    if PL is None:
        for r in range(11, 14):
            for j in range(3):
                on = on or P[r, j] != 0.0
    else:
        on = PL[45, 0] != 0.0
    if on:
        _step3(P, g2, h, Y, hold, damping, limits, lower, upper, tip, nl, True, PL)
    else:
        _step3(P, g2, h, Y, hold, damping, limits, lower, upper, tip, nl, False, PL)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _step3(P, g2, h, Y, hold, damping, limits, lower, upper, tip, nl, on, PL):
    """One plant step of lanes [0, nl) with all its per-lane work in one loop over the lanes.

    ``Y`` is the flat lane record of a block of lanes from this step's slot on
    (:mod:`dynshape.simulation._slots`): it reads the state, the noise (3,) [N m] and the damper flag of the
    slot and writes into it the task point (x, y, z) [m] (``tip`` as in
    :func:`tip_planar3`, from the first RK4 stage's sin/cos) and the
    damped torque ``noise + (1 - brk) * hold + brk * damper`` at the step's start [N m]; the state
    after an RK4 step of h [s] goes into the next slot, with the largest excess of a joint over
    [lower, upper] so far. One loop instead of six (nothing goes through memory twice), and every
    access at a constant offset from one pointer, so LLVM vectorises it without alias checks.
    """
    gx, gy = g2[0], g2[1]
    pp, cl, jd = _table(P, damping, limits)
    h0, h1, h2 = hold[0], hold[1], hold[2]
    lo0, lo1, lo2, hi0, hi1, hi2 = lower[0], lower[1], lower[2], upper[0], upper[1], upper[2]
    tj = int(tip[0])
    ex = (tip[1], tip[2]) if tj == 0 else (P[1, 0], P[2, 0])
    e1 = (tip[1], tip[2]) if tj == 1 else (P[1, 1], P[2, 1])
    e2 = (tip[1], tip[2])
    bx, by, z = P[8, 0], P[9, 0], tip[3]
    L, nxt = LANES, _S3.size * LANES
    for ln in range(nl):
        if PL is not None:
            pp, jd = _lane_table(PL, ln)
        r = ln
        q = (Y[r + _S3.q * L], Y[r + (_S3.q + 1) * L], Y[r + (_S3.q + 2) * L])
        w = (Y[r + _S3.qd * L], Y[r + (_S3.qd + 1) * L], Y[r + (_S3.qd + 2) * L])
        bk = Y[r + _S3.brk * L]
        off = 1.0 - bk
        u = (Y[r + _S3.noise * L] + off * h0, Y[r + (_S3.noise + 1) * L] + off * h1,
             Y[r + (_S3.noise + 2) * L] + off * h2)
        t0, t1, t2 = _damped(u, bk, cl, w[0], w[1], w[2])
        Y[r + _S3.tau * L], Y[r + (_S3.tau + 1) * L], Y[r + (_S3.tau + 2) * L] = t0, t1, t2
        sc = _sincos3(pp, q[0], q[1], q[2])
        s0, c0, s1, c1, s2, c2 = sc
        ox = bx + (c0 * ex[0] - s0 * ex[1])
        oy = by + (s0 * ex[0] + c0 * ex[1])
        if tj >= 1:
            ox = ox + (c1 * e1[0] - s1 * e1[1])
            oy = oy + (s1 * e1[0] + c1 * e1[1])
        if tj >= 2:
            ox = ox + (c2 * e2[0] - s2 * e2[1])
            oy = oy + (s2 * e2[0] + c2 * e2[1])
        Y[r + _S3.pos * L], Y[r + (_S3.pos + 1) * L], Y[r + (_S3.pos + 2) * L] = ox, oy, z
        q, w = _rk4_lane(pp, gx, gy, h, cl, q, w, u, bk, sc, jd, on)
        out = max(max(lo0 - q[0], q[0] - hi0), max(lo1 - q[1], q[1] - hi1), max(lo2 - q[2], q[2] - hi2))
        r = nxt + ln
        Y[r + _S3.q * L], Y[r + (_S3.q + 1) * L], Y[r + (_S3.q + 2) * L] = q
        Y[r + _S3.qd * L], Y[r + (_S3.qd + 1) * L], Y[r + (_S3.qd + 2) * L] = w
        Y[r + _S3.crossed * L] = max(Y[ln + _S3.crossed * L], out)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def brake_step_planar3(P, g2, dt, sub, Y, Z, hold, damping, limits, lower, upper, tip, nl, PL=None):
    """:func:`step_planar3` of a block with braking lanes (damper flag 1): those take ``sub`` RK4 substeps
    of dt / sub [s] instead of the one step of dt [s] of the others. The substeps run on Z, a scratch
    lane record of two slots (flat, as Y), so that one compiled step serves both; the limit check
    is of the state after the last substep, as for a single step.
    """
    L, nxt = LANES, _S3.size * LANES
    step_planar3(P, g2, dt, Y, hold, damping, limits, lower, upper, tip, nl, PL)
    for i in range(nxt):
        Z[i] = Y[i]
    h = dt / sub
    for _ in range(sub):
        step_planar3(P, g2, h, Z, hold, damping, limits, lower, upper, tip, nl, PL)
        for i in range(_S3.q * L, (_S3.qd + 3) * L):  # q and qd: adjacent rows
            Z[i] = Z[nxt + i]
    for ln in range(nl):
        if Y[_S3.brk * L + ln] != 0.0:
            for j in range(3):
                Y[nxt + (_S3.q + j) * L + ln] = Z[(_S3.q + j) * L + ln]
                Y[nxt + (_S3.qd + j) * L + ln] = Z[(_S3.qd + j) * L + ln]
            Y[nxt + _S3.crossed * L + ln] = Z[nxt + _S3.crossed * L + ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def tip_planar3(P, tip, q, nl, W, out):
    """Task point (x, y, z) of lanes [0, nl) of q (n, L) into out (3, L) [m]; tip = (joint, x, y, z),
    W (L,) scratch. For the state after a block's last step (the steps record their own)."""
    ang, ox, oy = W, out[0], out[1]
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
