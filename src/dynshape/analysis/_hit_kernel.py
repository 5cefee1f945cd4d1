"""The hit evaluator's compiled kernels: one pass per trial over its samples (docs/design.md §8).

:func:`~dynshape.analysis.hitting.evaluate_hits` runs here. For every trial the kernels follow the
ball centre in the bat's frame from sample to sample and stop as soon as both the first contact and
the first crossing of the ball's centre plane by the front face are known (the crossing may come
after the contact: ``lateral_offset`` and ``pass_time`` need it). Each interval is first checked
against the bounding box of the bat grown by the ball radius (an interval wholly outside it cannot
touch the bat, as the NumPy reference's ``box_sphere_entry`` did for the paddle); the others get the exact
first entry into each convex piece of the grown bat, the same arithmetic in the same order as the
NumPy reference (``tests/hits_reference.py``), so the same numbers to rounding.

The bat frames come either as arrays or from the joint positions (the ``lazy`` flag of
:func:`planar_hits` and :func:`paddle_hits`), then per trial into a small scratch, never as (B, K, m)
arrays: the planar closed form (the bat turns by the sum of the joint angles,
:func:`~dynshape.analysis.bat.bat_frames`) or the serial chain's rotations
(:func:`~dynshape.analysis._paddle.world_vectors`). These compute a sample's frame (its sines and
cosines are most of the cost) only where a bound cannot rule its interval out
(:func:`_planar_trial`: the bat turns by at most the sum of the joint angles' changes, and the
ball's offset from the task point has the same length in every frame); an interval left out
provably neither touches the bat nor crosses the ball's plane, so the verdicts are those of the
full pass. Where a frame is computed it is the same arithmetic as
:func:`~dynshape.analysis.bat.bat_frames`'s NumPy forms (libm's sine and cosine gave NumPy's bits
on the AVX2 machine measured; NumPy's SIMD ones, e.g. with AVX-512, may differ in the last bit).

``prm`` of every kernel: (ball radius r, r**2, half width w, thickness th, the foul threshold
:data:`~dynshape.analysis.hitting.BEHIND`, the hitting direction's m components).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)

_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}
_INLINE = {**_OPT, "inline": "always"}  # small helpers of the per-sample loops
_INF = math.inf
#: [m] the rounding margin of the bounds that leave samples out (:func:`_planar_trial`).
_MARGIN = 1e-6


@njit(**_OPT)
def _mn(a, b):
    """``np.minimum`` of two floats (a NaN wins)."""
    return a if (a <= b or a != a) else b


@njit(**_OPT)
def _mx(a, b):
    """``np.maximum`` of two floats (a NaN wins)."""
    return a if (a >= b or a != a) else b


@njit(**_OPT)
def _slab(a0, a1, lo, hi):
    """:func:`~dynshape.analysis._paddle.slab_interval` of one path: (enter, leave), unclipped."""
    da = a1 - a0
    if da == 0:
        if a0 >= lo and a0 <= hi:
            return -_INF, _INF
        return _INF, -_INF
    t_lo = (lo - a0) / da
    t_hi = (hi - a0) / da
    return _mn(t_lo, t_hi), _mx(t_lo, t_hi)


@njit(**_OPT)
def _roots(a, b, c):
    """The interval of ``_ball_interval`` from the quadratic a s^2 + b s + c (c: distance^2 - r^2)."""
    disc = b * b - 4 * a * c
    if a == 0:
        if c <= 0:
            return -_INF, _INF
        return _INF, -_INF
    if disc >= 0:
        root = math.sqrt(disc)
        return (-b - root) / (2 * a), (-b + root) / (2 * a)
    return _INF, -_INF


@njit(**_OPT)
def _disc(x0, y0, x1, y1, cx, cy, r2):
    """:func:`~dynshape.analysis._paddle._ball_interval` in the plane: within sqrt(r2) of (cx, cy)."""
    dx, dy = x1 - x0, y1 - y0
    fx, fy = x0 - cx, y0 - cy
    return _roots(dx * dx + dy * dy, 2 * (fx * dx + fy * dy), fx * fx + fy * fy - r2)


@njit(**_OPT)
def _sphere(p0, p1, c0, c1, c2, r2):
    """:func:`~dynshape.analysis._paddle._ball_interval` in space: within sqrt(r2) of (c0, c1, c2)."""
    d0, d1, d2 = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    f0, f1, f2 = p0[0] - c0, p0[1] - c1, p0[2] - c2
    return _roots(d0 * d0 + d1 * d1 + d2 * d2, 2 * (f0 * d0 + f1 * d1 + f2 * d2),
                  f0 * f0 + f1 * f1 + f2 * f2 - r2)


@njit(**_OPT)
def _entry(enter, leave):
    """The first parameter in [0, 1] of the interval (enter, leave) clipped to [0, 1], else inf."""
    enter = _mx(enter, 0.0)
    leave = _mn(leave, 1.0)
    return enter if enter <= leave else _INF


@njit(**_OPT)
def _disc_entry(x0, y0, x1, y1, cx, cy, r2):
    enter, leave = _disc(x0, y0, x1, y1, cx, cy, r2)
    return _mx(enter, 0.0) if (enter <= 1 and leave >= 0) else _INF


@njit(**_OPT)
def _rect_entry(x0, y0, x1, y1, alo, ahi, dlo, dhi):
    e1, l1 = _slab(x0, x1, alo, ahi)
    e2, l2 = _slab(y0, y1, dlo, dhi)
    return _entry(_mx(e1, e2), _mn(l1, l2))


@njit(**_OPT)
def _planar_tau(x0, y0, x1, y1, r, r2, w, th):
    """First entry in [0, 1] of the path (x0, y0) -> (x1, y1) (bat coordinates) into the planar bat
    grown by r (two rectangles and four discs), else inf."""
    tau = _rect_entry(x0, y0, x1, y1, -w, w, -th - r, r)
    tau = _mn(tau, _rect_entry(x0, y0, x1, y1, -w - r, w + r, -th, 0.0))
    tau = _mn(tau, _disc_entry(x0, y0, x1, y1, -w, 0.0, r2))
    tau = _mn(tau, _disc_entry(x0, y0, x1, y1, w, 0.0, r2))
    tau = _mn(tau, _disc_entry(x0, y0, x1, y1, -w, -th, r2))
    return _mn(tau, _disc_entry(x0, y0, x1, y1, w, -th, r2))


@njit(**_OPT)
def _near(a0, a1, lo, hi):
    """Whether the path's extent along one axis, [min, max] of (a0, a1), meets [lo, hi]."""
    return _mn(a0, a1) <= hi and _mx(a0, a1) >= lo


@njit(**_INLINE)
def _total(q, k):
    """The sum of the joint angles q[k] (n,), n < 8, in NumPy's order."""
    total = q[k, 0]
    for i in range(1, q.shape[1]):
        total += q[k, i]
    return total


@njit(**_OPT)
def _plane_frame(q, k, bases, nrm, fce):
    """The planar closed form's bat normal and face at q[k] into nrm[k] and fce[k] (2,)."""
    total = _total(q, k)
    c, s = math.cos(total), math.sin(total)
    nrm[k, 0] = c * bases[0, 0] - s * bases[0, 1]
    nrm[k, 1] = s * bases[0, 0] + c * bases[0, 1]
    fce[k, 0] = c * bases[1, 0] - s * bases[1, 1]
    fce[k, 1] = s * bases[1, 0] + c * bases[1, 1]


@njit(**_OPT)
def plane_frames(q, bases, nrm, fce):
    """The planar closed form of :func:`~dynshape.analysis.bat.bat_frames`: the bat normal and face
    (N, 2) at q (N, n), n < 8, from ``bases`` (2, 2), the normal and face at q = 0."""
    for k in range(q.shape[0]):
        _plane_frame(q, k, bases, nrm, fce)


@njit(**_OPT)
def _planar_trial(t, ball, pos, q, bases, nrm, fce, lazy, prm, b, out):
    """One planar trial: pos (K, 2), the frames nrm, fce (K, 2) given or, if ``lazy``, computed
    into them from q (K, n) where needed; writes row b of the outputs ``out``.

    Lazy, sample k is left out (its frame not computed) where its interval (k - 1, k) provably
    neither touches the grown bat nor, before the crossing of the ball's plane is found, crosses it.
    The bat turns by at most :func:`_turned`, and the ball's offset from the task point
    (``ball - pos``) has the same length in every frame. Before the crossing: the bat's normal
    distance to the ball was ``d_ev`` at the last evaluated sample ``ev``, where the offset was
    ``reach_ev`` long; it stays above ``d_ev - |g| - reach_ev turn`` (g: the offset's change since),
    and while that is above r (plus :data:`_MARGIN`) neither a contact nor a crossing can happen.
    After it, :func:`_apart`.
    """
    hit, foul, ctime, direction, angle, lateral, ptime = out
    K = t.shape[0]
    r, r2, w, th, behind = prm[0], prm[1], prm[2], prm[3], prm[4]
    alo, ahi, dlo, dhi = -w - r, w + r, -th - r, r  # the grown bat's bounding box
    k_first, tau_first, k_pass = -1, 0.0, -1
    x0 = y0 = x1 = y1 = cx0 = cy0 = cx1 = cy1 = 0.0
    ev, d_ev, reach_ev, reach = -1, 0.0, 0.0, math.sqrt(ahi * ahi + dlo * dlo)
    rx_ev = ry_ev = tot_ev = 0.0
    revolute = np.ones(q.shape[1], dtype=np.bool_)
    for k in range(K):
        rx, ry = ball[k, 0] - pos[k, 0], ball[k, 1] - pos[k, 1]
        if lazy:
            tot = _total(q, k)
            if ev >= 0:  # written out, not called: it runs at every sample
                if k_pass < 0:
                    gx, gy = rx - rx_ev, ry - ry_ev
                    slack = d_ev - reach_ev * abs(tot - tot_ev) - r - _MARGIN
                    if slack > 0 and gx * gx + gy * gy < slack * slack:
                        continue
                elif _apart(ball, pos, q, revolute, True, k, reach):
                    continue
            if 0 < k != ev + 1:  # the sample before was left out: it starts this interval
                _plane_frame(q, k - 1, bases, nrm, fce)
                sx, sy = ball[k - 1, 0] - pos[k - 1, 0], ball[k - 1, 1] - pos[k - 1, 1]
                x1, y1 = sx * fce[k - 1, 0] + sy * fce[k - 1, 1], sx * nrm[k - 1, 0] + sy * nrm[k - 1, 1]
            _plane_frame(q, k, bases, nrm, fce)
            ev, reach_ev, rx_ev, ry_ev, tot_ev = k, math.sqrt(rx * rx + ry * ry), rx, ry, tot
        x0, y0 = x1, y1
        x1, y1 = rx * fce[k, 0] + ry * fce[k, 1], rx * nrm[k, 0] + ry * nrm[k, 1]
        d_ev = y1
        if k == 0:
            continue
        if k_pass < 0 and y0 > 0 and y1 <= 0:
            k_pass = k - 1
            frac = y0 / (y0 - y1)
            lateral[b] = (1 - frac) * x0 + frac * x1
            ptime[b] = t[k - 1] + frac * (t[k] - t[k - 1])
        if k_first < 0 and _near(x0, x1, alo, ahi) and _near(y0, y1, dlo, dhi):
            tau = _planar_tau(x0, y0, x1, y1, r, r2, w, th)
            if math.isfinite(tau):
                k_first, tau_first = k - 1, tau
                cx0, cy0, cx1, cy1 = x0, y0, x1, y1
        if k_first >= 0 and k_pass >= 0:
            break
    if k_pass < 0:
        lateral[b] = ptime[b] = np.nan
    hit[b] = foul[b] = False
    ctime[b] = angle[b] = direction[b, 0] = direction[b, 1] = np.nan
    if k_first < 0:
        return
    s, k = tau_first, k_first
    cx, cy = cx0 + s * (cx1 - cx0), cy0 + s * (cy1 - cy0)
    ox, oy = cx - _mn(_mx(cx, -w), w), cy - _mn(_mx(cy, -th), 0.0)
    length = math.sqrt(ox * ox + oy * oy)
    out_normal = oy / length if length > 0 else 0.0
    if (k == 0 and s <= 0.0) or not out_normal > behind:
        foul[b] = True
        return
    hit[b] = True
    ctime[b] = t[k] + s * (t[k + 1] - t[k])
    ox, oy = ox / length, oy / length
    nx, ny = (1 - s) * nrm[k, 0] + s * nrm[k + 1, 0], (1 - s) * nrm[k, 1] + s * nrm[k + 1, 1]
    fx, fy = (1 - s) * fce[k, 0] + s * fce[k + 1, 0], (1 - s) * fce[k, 1] + s * fce[k + 1, 1]
    dx, dy = ox * fx + oy * nx, ox * fy + oy * ny
    norm = math.sqrt(dx * dx + dy * dy)
    dx, dy = dx / norm, dy / norm
    direction[b, 0], direction[b, 1] = dx, dy
    u0, u1 = prm[5], prm[6]
    angle[b] = math.atan2(u0 * dy - u1 * dx, dx * u0 + dy * u1)


@njit(**_OPT)
def planar_hits(t, ball, pos, q, bases, nrm, fce, lazy, prm, out):
    """Planar trials: t (K,), ball (K, 2), pos (B, K, 2); ``out``: (hit, foul, contact time,
    direction (B, 2), angle, lateral offset, pass time), (B,) but the direction. The frames nrm,
    fce (B, K, 2) given (q unused), or, ``lazy``, those of :func:`plane_frames` from q (B, K, n)
    into the scratch nrm, fce (1, K, 2). (One kernel for both: ``lazy`` is a run-time flag, so the
    trial's code compiles once.)"""
    for b in range(pos.shape[0]):
        j = 0 if lazy else b
        _planar_trial(t, ball, pos[b], q[b if lazy else 0], bases, nrm[j], fce[j], lazy, prm, b, out)


@njit(**_INLINE)
def _turned(q, revolute, closed, k, j):
    """A bound [rad] on how far the bat turned from sample j to sample k: the sum of the |changes| of
    the ``revolute`` joints' angles, or, for the planar closed form (``closed``), the change of
    their sum."""
    if closed:
        return abs(_total(q, k) - _total(q, j))
    turn = 0.0
    for i in range(revolute.shape[0]):
        if revolute[i]:
            turn += abs(q[k, i] - q[j, i])
    return turn


@njit(**_INLINE)
def _apart(ball, pos, q, revolute, closed, k, reach):
    """Whether the interval (k - 1, k) stays beyond ``reach`` (the grown bat's farthest point from
    the task point) from the task point in the bat's frame, so that it cannot touch the bat: every
    point of it is at least ``(|p0| + |p1| - |p1 - p0|) / 2`` away, the ends' distances |p0|, |p1|
    are those of the ball's offset from the task point (``ball - pos``, the same length in every
    frame) and ``|p1 - p0| <= |g| + |p0| turn`` (g: the offset's change, turn: :func:`_turned`);
    with a margin for rounding (:data:`_MARGIN`)."""
    g = now = then = 0.0
    for i in range(ball.shape[1]):
        a1, a0 = ball[k, i] - pos[k, i], ball[k - 1, i] - pos[k - 1, i]
        g += (a1 - a0) * (a1 - a0)
        now += a1 * a1
        then += a0 * a0
    then = math.sqrt(then)
    turn = _turned(q, revolute, closed, k, k - 1)
    return (then + math.sqrt(now) - math.sqrt(g) - then * turn) / 2 > reach + _MARGIN


@njit(**_OPT)
def _first(e0, l0, e1, l1, e2, l2):
    return _entry(_mx(_mx(e0, e1), e2), _mn(_mn(l0, l1), l2))


@njit(**_OPT)
def _box_tau(p0, p1, lo, hi, r, r2, slabs):
    """:func:`~dynshape.analysis._paddle.box_sphere_entry` of one segment p0 -> p1 (3,) known to be
    near the box; ``slabs`` (3, 2) scratch."""
    for j in range(3):
        slabs[j, 0], slabs[j, 1] = _slab(p0[j], p1[j], lo[j], hi[j])
    tau = _INF
    for j in range(3):  # the box grown along axis j
        ge, gl = _slab(p0[j], p1[j], lo[j] - r, hi[j] + r)
        e0, l0 = (ge, gl) if j == 0 else (slabs[0, 0], slabs[0, 1])
        e1, l1 = (ge, gl) if j == 1 else (slabs[1, 0], slabs[1, 1])
        e2, l2 = (ge, gl) if j == 2 else (slabs[2, 0], slabs[2, 1])
        tau = _mn(tau, _first(e0, l0, e1, l1, e2, l2))
    for j in range(3):  # the edges along axis j
        u = 1 if j == 0 else 0
        v = 1 if j == 2 else 2
        for cu in (lo[u], hi[u]):
            for cw in (lo[v], hi[v]):
                de, dl = _disc(p0[u], p0[v], p1[u], p1[v], cu, cw, r2)
                tau = _mn(tau, _entry(_mx(de, slabs[j, 0]), _mn(dl, slabs[j, 1])))
    for c0 in (lo[0], hi[0]):  # the corners
        for c1 in (lo[1], hi[1]):
            for c2 in (lo[2], hi[2]):
                se, sl = _sphere(p0, p1, c0, c1, c2, r2)
                tau = _mn(tau, _entry(se, sl))
    return tau


@njit(**_OPT)
def _turn(c, s, k0, k1, k2, x, y, z):
    """Rodrigues: (x, y, z) turned by the angle of cosine c and sine s about the unit axis k."""
    kv = (1 - c) * (k0 * x + k1 * y + k2 * z)
    return (c * x + s * (k1 * z - k2 * y) + kv * k0, c * y + s * (k2 * x - k0 * z) + kv * k1,
            c * z + s * (k0 * y - k1 * x) + kv * k2)


@njit(**_OPT)
def _place(m, x, y, z):
    """(x, y, z) rotated by the 3 x 3 matrix m."""
    return (m[0, 0] * x + m[0, 1] * y + m[0, 2] * z, m[1, 0] * x + m[1, 1] * y + m[1, 2] * z,
            m[2, 0] * x + m[2, 1] * y + m[2, 2] * z)


@njit(**_OPT)
def _chain_frame(q, k, chain, nrm, fce):
    """The bat normal and face in task coordinates at q[k] into nrm[k] and fce[k] (3,); ``chain``:
    (revolute (j,), rot (j, 3, 3), axis (j, 3), start (2, 3), axes (3,)), the joints up to the task
    frame's and the task frame's normal and face in its joint's coordinates
    (:func:`~dynshape.analysis._paddle.world_vectors`'s arithmetic, one configuration)."""
    revolute, rot, axis, start, axes = chain
    x, y, z = start[0, 0], start[0, 1], start[0, 2]
    u, v, w = start[1, 0], start[1, 1], start[1, 2]
    for i in range(rot.shape[0] - 1, -1, -1):  # from the task frame's joint down to the base
        if revolute[i]:
            c, s = math.cos(q[k, i]), math.sin(q[k, i])
            k0, k1, k2 = axis[i, 0], axis[i, 1], axis[i, 2]
            x, y, z = _turn(c, s, k0, k1, k2, x, y, z)
            u, v, w = _turn(c, s, k0, k1, k2, u, v, w)
        x, y, z = _place(rot[i], x, y, z)
        u, v, w = _place(rot[i], u, v, w)
    for j in range(3):
        a = axes[j]
        nrm[k, j] = x if a == 0 else (y if a == 1 else z)
        fce[k, j] = u if a == 0 else (v if a == 1 else w)


@njit(**_OPT)
def world_frames(q, chain, nrm, fce):
    """The bat normal and face (N, 3) in task coordinates at q (N, n) (see :func:`_chain_frame`)."""
    for k in range(q.shape[0]):
        _chain_frame(q, k, chain, nrm, fce)


@njit(**_OPT)
def _paddle_local(ball, pos, nrm, fce, k, p):
    """The ball centre at sample k in paddle coordinates (face, side, normal) into p (3,)."""
    rx, ry, rz = ball[k, 0] - pos[k, 0], ball[k, 1] - pos[k, 1], ball[k, 2] - pos[k, 2]
    n0, n1, n2 = nrm[k, 0], nrm[k, 1], nrm[k, 2]
    f0, f1, f2 = fce[k, 0], fce[k, 1], fce[k, 2]
    s0, s1, s2 = n1 * f2 - n2 * f1, n2 * f0 - n0 * f2, n0 * f1 - n1 * f0
    p[0] = rx * f0 + ry * f1 + rz * f2
    p[1] = rx * s0 + ry * s1 + rz * s2
    p[2] = rx * n0 + ry * n1 + rz * n2


@njit(**_OPT)
def _paddle_trial(t, ball, pos, q, chain, nrm, fce, lazy, prm, b, out):
    """One 3-D trial: :func:`_planar_trial` for the paddle, the frames from q (K, n) and ``chain``
    (:func:`_chain_frame`) if ``lazy``."""
    hit, foul, ctime, direction, angle, lateral, ptime = out
    K = t.shape[0]
    r, r2, w, th, behind = prm[0], prm[1], prm[2], prm[3], prm[4]
    lo = np.array([-w, -w, -th])
    hi = np.array([w, w, 0.0])
    slabs = np.empty((3, 2))
    p0, p1, c0, c1 = np.zeros(3), np.zeros(3), np.empty(3), np.empty(3)
    k_first, tau_first, k_pass = -1, 0.0, -1
    ev, d_ev, reach_ev, reach = -1, 0.0, 0.0, math.sqrt(2 * (w + r) ** 2 + (th + r) ** 2)
    rx_ev = ry_ev = rz_ev = 0.0
    revolute = chain[0]
    for k in range(K):
        if lazy:
            rx, ry, rz = ball[k, 0] - pos[k, 0], ball[k, 1] - pos[k, 1], ball[k, 2] - pos[k, 2]
            if ev >= 0:  # the bounds of _planar_trial
                if k_pass < 0:
                    turn = 0.0
                    for i in range(revolute.shape[0]):
                        if revolute[i]:
                            turn += abs(q[k, i] - q[ev, i])
                    gx, gy, gz = rx - rx_ev, ry - ry_ev, rz - rz_ev
                    slack = d_ev - reach_ev * turn - r - _MARGIN
                    if slack > 0 and gx * gx + gy * gy + gz * gz < slack * slack:
                        continue
                elif _apart(ball, pos, q, revolute, False, k, reach):
                    continue
            if 0 < k != ev + 1:  # the sample before was left out: it starts this interval
                _chain_frame(q, k - 1, chain, nrm, fce)
                _paddle_local(ball, pos, nrm, fce, k - 1, p1)
            _chain_frame(q, k, chain, nrm, fce)
            ev, reach_ev, rx_ev, ry_ev, rz_ev = k, math.sqrt(rx * rx + ry * ry + rz * rz), rx, ry, rz
        p0[0], p0[1], p0[2] = p1[0], p1[1], p1[2]
        _paddle_local(ball, pos, nrm, fce, k, p1)
        d_ev = p1[2]
        if k == 0:
            continue
        if k_pass < 0 and p0[2] > 0 and p1[2] <= 0:
            k_pass = k - 1
            frac = p0[2] / (p0[2] - p1[2])
            lateral[b, 0] = (1 - frac) * p0[0] + frac * p1[0]
            lateral[b, 1] = (1 - frac) * p0[1] + frac * p1[1]
            ptime[b] = t[k - 1] + frac * (t[k] - t[k - 1])
        if (k_first < 0 and _near(p0[0], p1[0], lo[0] - r, hi[0] + r)
                and _near(p0[1], p1[1], lo[1] - r, hi[1] + r) and _near(p0[2], p1[2], lo[2] - r, hi[2] + r)):
            tau = _box_tau(p0, p1, lo, hi, r, r2, slabs)
            if math.isfinite(tau):
                k_first, tau_first = k - 1, tau
                c0[:] = p0
                c1[:] = p1
        if k_first >= 0 and k_pass >= 0:
            break
    if k_pass < 0:
        lateral[b, 0] = lateral[b, 1] = ptime[b] = np.nan
    hit[b] = foul[b] = False
    ctime[b] = angle[b] = np.nan
    direction[b, :] = np.nan
    if k_first < 0:
        return
    s, k = tau_first, k_first
    o = np.empty(3)
    for i in range(3):
        ci = c0[i] + s * (c1[i] - c0[i])
        o[i] = ci - _mn(_mx(ci, lo[i]), hi[i])
    length = math.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2])
    out_normal = o[2] / length if length > 0 else 0.0
    if (k == 0 and s <= 0.0) or not out_normal > behind:
        foul[b] = True
        return
    hit[b] = True
    ctime[b] = t[k] + s * (t[k + 1] - t[k])
    o0, o1, o2 = o[0] / length, o[1] / length, o[2] / length
    n0, n1, n2 = ((1 - s) * nrm[k, 0] + s * nrm[k + 1, 0], (1 - s) * nrm[k, 1] + s * nrm[k + 1, 1],
                  (1 - s) * nrm[k, 2] + s * nrm[k + 1, 2])
    f0, f1, f2 = ((1 - s) * fce[k, 0] + s * fce[k + 1, 0], (1 - s) * fce[k, 1] + s * fce[k + 1, 1],
                  (1 - s) * fce[k, 2] + s * fce[k + 1, 2])
    s0, s1, s2 = n1 * f2 - n2 * f1, n2 * f0 - n0 * f2, n0 * f1 - n1 * f0
    d0, d1, d2 = o0 * f0 + o1 * s0 + o2 * n0, o0 * f1 + o1 * s1 + o2 * n1, o0 * f2 + o1 * s2 + o2 * n2
    norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    d0, d1, d2 = d0 / norm, d1 / norm, d2 / norm
    direction[b, 0], direction[b, 1], direction[b, 2] = d0, d1, d2
    u0, u1, u2 = prm[5], prm[6], prm[7]
    x0, x1, x2 = u1 * d2 - u2 * d1, u2 * d0 - u0 * d2, u0 * d1 - u1 * d0
    angle[b] = math.atan2(math.sqrt(x0 * x0 + x1 * x1 + x2 * x2), d0 * u0 + d1 * u1 + d2 * u2)


@njit(**_OPT)
def paddle_hits(t, ball, pos, q, chain, nrm, fce, lazy, prm, out):
    """3-D trials: :func:`planar_hits` for the paddle (the frames from q (B, K, n) and ``chain``,
    :func:`_chain_frame`, if ``lazy``); the direction (B, 3) and the lateral offset (B, 2)."""
    for b in range(pos.shape[0]):
        j = 0 if lazy else b
        _paddle_trial(t, ball, pos[b], q[b if lazy else 0], chain, nrm[j], fce[j], lazy, prm, b, out)
