"""The ball seen from a 3-D paddle over a batch of configurations in one compiled loop (the hit
prediction's :meth:`~dynshape.analysis._crossing.BatView.local` for a general serial chain).

Per configuration: the task point from the chain kernel
(:func:`~dynshape.dynamics.chain_eval.chain_pose`: the arithmetic :class:`~dynshape.dynamics.Dynamics`
runs, without the Jacobian it computes and the NumPy path drops), the paddle's normal and face axis
turned into the world joint by joint with the operations of
:func:`~dynshape.analysis._paddle.world_vectors` in its order (one sine and cosine per joint for both),
then the ball's offset (a, b) on the (face, side) axes, the normal distance d and the normal's
components on two fixed axes orthogonal to the hitting direction, as :meth:`BatView.local` computes
them in NumPy. The same numbers to the last bits or nearly (the sums of three products may round
differently): the prediction takes central differences of them over 1e-7 rad, which would blow a
rounding-level difference up to 1e-9 relative (the product of the joints' rotations, measured).

:func:`spatial_cross` is :func:`~dynshape.analysis._crossing.evaluate_near` over the prediction's node
motions (P motions of K samples) without evaluating every sample: a bound on how far each node's d
can be from the nominal's (|d(q) - d(q_nom)| <= sum_i L_i |q_i - q_nom,i|, L_i the bound of
|dd/dq_i| over all q of :meth:`~dynshape.analysis._crossing.BatView.cross`) decides every test of
evaluate_near that it can (is a face within the margin of the ball's plane at this sample, is d > 0,
d <= 0); the rest are evaluated with the arithmetic above, so the result is what evaluate_near gives
on the whole grid, bit for bit (tested). Near the crossings the same first-order bound about the
previous motion's evaluated samples (the nodes are neighbours: q_b - q_{b-1} is small) decides most
of what the bound about the nominal cannot.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_eval import chain_pose

__all__ = ["spatial_cross", "spatial_local", "spatial_nominal"]

Array = NDArray[np.float64]


_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _view_one(T, revolute, rot, axis, start, axes, q, ball, pair, full, p, Rt, R, o, z, w, nrm, face, out):
    """One configuration q (n,), the ball's centre ``ball`` (3,): out = (a, b, d, e0, e1); with
    ``full`` False only d (the normal alone turned into the world). Scratch: p .. face."""
    chain_pose(T, q, p, Rt, R, o, z)
    vecs = 2 if full else 1
    for v in range(vecs):
        w[v, 0], w[v, 1], w[v, 2] = start[v, 0], start[v, 1], start[v, 2]
    for i in range(rot.shape[0] - 1, -1, -1):  # world_vectors' order: the task frame's joint first
        c = math.cos(q[i])
        s = math.sin(q[i])
        for v in range(vecs):
            x, y, zz = w[v, 0], w[v, 1], w[v, 2]
            if revolute[i]:  # Rodrigues about the joint axis by q_i
                k0, k1, k2 = axis[i, 0], axis[i, 1], axis[i, 2]
                kv = (1 - c) * (k0 * x + k1 * y + k2 * zz)
                x, y, zz = (c * x + s * (k1 * zz - k2 * y) + kv * k0,
                            c * y + s * (k2 * x - k0 * zz) + kv * k1,
                            c * zz + s * (k0 * y - k1 * x) + kv * k2)
            r = rot[i]
            w[v, 0] = r[0, 0] * x + r[0, 1] * y + r[0, 2] * zz
            w[v, 1] = r[1, 0] * x + r[1, 1] * y + r[1, 2] * zz
            w[v, 2] = r[2, 0] * x + r[2, 1] * y + r[2, 2] * zz
    for j in range(3):
        nrm[j] = w[0, axes[j]]
    r0, r1, r2 = ball[0] - p[0], ball[1] - p[1], ball[2] - p[2]
    out[2] = r0 * nrm[0] + r1 * nrm[1] + r2 * nrm[2]
    if not full:
        return
    for j in range(3):
        face[j] = w[1, axes[j]]
    out[0] = r0 * face[0] + r1 * face[1] + r2 * face[2]
    s0 = nrm[1] * face[2] - nrm[2] * face[1]
    s1 = nrm[2] * face[0] - nrm[0] * face[2]
    s2 = nrm[0] * face[1] - nrm[1] * face[0]
    out[1] = r0 * s0 + r1 * s1 + r2 * s2
    for j in range(2):
        out[3 + j] = nrm[0] * pair[j, 0] + nrm[1] * pair[j, 1] + nrm[2] * pair[j, 2]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _d_gradient(T, axes, ball, R, o, z, w, g):
    """dd/dq (n,) after :func:`_view_one` (its frames R, o, z and the world normal w[0]): joint i up to
    the task frame's (all revolute) turns the task point about z_i through o_i and the normal with it,
    dd/dq_i = -(z_i x (p - o_i)) . nrm + r . (z_i x nrm), r = ball - p (world axes)."""
    n = z.shape[0]
    tj = int(T[n, 3])
    tw0 = o[tj, 0] + R[tj, 0, 0] * T[n, 4] + R[tj, 0, 1] * T[n, 5] + R[tj, 0, 2] * T[n, 6]
    tw1 = o[tj, 1] + R[tj, 1, 0] * T[n, 4] + R[tj, 1, 1] * T[n, 5] + R[tj, 1, 2] * T[n, 6]
    tw2 = o[tj, 2] + R[tj, 2, 0] * T[n, 4] + R[tj, 2, 1] * T[n, 5] + R[tj, 2, 2] * T[n, 6]
    r = np.zeros(3)
    tw = (tw0, tw1, tw2)
    for j in range(3):
        r[axes[j]] = ball[j] - tw[axes[j]]
    n0, n1, n2 = w[0, 0], w[0, 1], w[0, 2]
    for i in range(n):
        if i > tj:
            g[i] = 0.0
            continue
        z0, z1, z2 = z[i, 0], z[i, 1], z[i, 2]
        e0, e1, e2 = tw0 - o[i, 0], tw1 - o[i, 1], tw2 - o[i, 2]
        dp = (z1 * e2 - z2 * e1) * n0 + (z2 * e0 - z0 * e2) * n1 + (z0 * e1 - z1 * e0) * n2
        dn = r[0] * (z1 * n2 - z2 * n1) + r[1] * (z2 * n0 - z0 * n2) + r[2] * (z0 * n1 - z1 * n0)
        g[i] = dn - dp


@njit(**_OPT)
def _scratch(T, n):
    m = int(T[n, 7])
    return (np.empty(m), np.empty((3, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)),
            np.empty((2, 3)), np.empty(3), np.empty(3), np.empty(5))


@njit(**_OPT)
def spatial_local(T, revolute, rot, axis, start, axes, Q, balls, pair, A, D, E):
    """For configurations Q (N, n) and the ball's centres ``balls`` (N, 3): the offset A (N, 2) on the
    paddle's (face, side) axes, the normal distance D (N,) and, if E is not empty, the normal's
    components E (N, 2) on the rows of ``pair`` (2, 3).

    T is the chain kernel's table; ``revolute`` (j,), ``rot`` (j, 3, 3), ``axis`` (j, 3) the joints up
    to the task frame's (:func:`~dynshape.analysis._paddle._chain`); ``start`` (2, 3) the paddle's
    normal and face axis in the task frame's joint (``local @ tip_rot.T``); ``axes`` (3,) the task axes.
    """
    N, n = Q.shape
    p, Rt, R, o, z, w, nrm, face, out = _scratch(T, n)
    want_e = E.shape[0] > 0
    for k in range(N):
        _view_one(T, revolute, rot, axis, start, axes, Q[k], balls[k], pair, True, p, Rt, R, o, z, w, nrm,
                  face, out)
        A[k, 0] = out[0]
        A[k, 1] = out[1]
        D[k] = out[2]
        if want_e:
            E[k, 0] = out[3]
            E[k, 1] = out[4]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _taylor(Q, b, k, q0, d0, g0, half_c):
    """(lo, hi) of d at Q[b, k] from its value d0 and gradient g0 (n,) at q0 (n,): d0 + g0 . dq within
    C/2 (sum |dq_i|)^2, with room for rounding."""
    lin = d0
    l1 = 0.0
    for i in range(g0.size):
        dq = Q[b, k, i] - q0[i]
        lin += g0[i] * dq
        l1 += abs(dq)
    e = half_c * l1 * l1 * (1.0 + 1e-9) + 1e-12
    return lin - e, lin + e


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _interval(Q, b, k, Qn, dn, gn, anchor, d_anchor, g_anchor, balls, unit, half_c):
    """(lo, hi) bounding motion b's d at sample k by the Taylor bounds about the nominal's sample k
    and about motion b's own last evaluated sample (``anchor``; the ball's move at most ``unit`` times
    its distance). NaN where either is not finite."""
    lo, hi = _taylor(Q, b, k, Qn[k], dn[k], gn[k], half_c)
    j = anchor[b]
    if j >= 0:
        la, ha = _taylor(Q, b, k, Q[b, j], d_anchor[b], g_anchor[b], half_c)
        db = 0.0
        for r in range(3):
            db += (balls[k, r] - balls[j, r]) ** 2
        e = unit * math.sqrt(db) * (1.0 + 1e-9)
        la, ha = la - e, ha + e
        if not (math.isfinite(la) and math.isfinite(ha) and math.isfinite(lo) and math.isfinite(hi)):
            return np.nan, np.nan
        lo = max(lo, la)
        hi = min(hi, ha)
    return lo, hi


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _neighbour(Q, b, k, lo, hi, nd, ng, nok, half_c):
    """(lo, hi) of motion b's d at sample k tightened by the Taylor bound about the previous motion's
    (b - 1) sample k, where that one was evaluated (nd (K,), ng (K, n), nok (K,)): the nodes' motions
    are close neighbours, so this decides most samples near the crossings that the bounds about the
    nominal cannot."""
    if b == 0 or not nok[k] or not (math.isfinite(lo) and math.isfinite(hi)):
        return lo, hi
    la, ha = _taylor(Q, b, k, Q[b - 1, k], nd[k], ng[k], half_c)
    if not (math.isfinite(la) and math.isfinite(ha)):
        return lo, hi
    return max(lo, la), min(hi, ha)


@njit(**_OPT)
def spatial_nominal(T, revolute, rot, axis, start, axes, Q, balls, pair, A, D, Gd):
    """:func:`spatial_local` without the normal's components, and dd/dq Gd (N, n) (the bound's gradient
    of :func:`spatial_cross`) at every configuration: the nominal motion's table, computed once for the
    prediction's crossings. D is the d that :func:`spatial_cross` computes (the same operations)."""
    N, n = Q.shape
    p, Rt, R, o, z, w, nrm, face, out = _scratch(T, n)
    for k in range(N):
        _view_one(T, revolute, rot, axis, start, axes, Q[k], balls[k], pair, True, p, Rt, R, o, z, w, nrm,
                  face, out)
        A[k, 0] = out[0]
        A[k, 1] = out[1]
        D[k] = out[2]
        _d_gradient(T, axes, balls[k], R, o, z, w, Gd[k])


@njit(**_OPT)
def spatial_cross(T, revolute, rot, axis, start, axes, Q, Qn, C, balls, pair, t, margin, offset, time,
                  dn, gn):
    """:func:`~dynshape.analysis._crossing.evaluate_near` of the motions Q (P, K, n) (the ball at
    ``balls`` (K, 3) at the samples t (K,)) into offset (P, 2) and time (P,), deciding what the
    Taylor bounds (curvature bound C) can decide (module docs): about the nominal motion Qn (K, n)
    and about each motion's own last evaluated sample. dn (K,), gn (K, n): the nominal's d and dd/dq
    (:func:`spatial_nominal`), or empty: computed here."""
    P, K, n = Q.shape
    p, Rt, R, o, z, w, nrm, face, out = _scratch(T, n)
    unit = math.sqrt(start[0, 0] ** 2 + start[0, 1] ** 2 + start[0, 2] ** 2)
    half_c = 0.5 * C
    if dn.shape[0] != K:
        dn, gn = np.empty(K), np.empty((K, n))
        for k in range(K):
            _view_one(T, revolute, rot, axis, start, axes, Qn[k], balls[k], pair, False, p, Rt, R, o, z, w,
                      nrm, face, out)
            dn[k] = out[2]
            _d_gradient(T, axes, balls[k], R, o, z, w, gn[k])
    anchor = np.full(P, -1)
    d_anchor, g_anchor = np.zeros(P), np.zeros((P, n))
    first = -1
    for k in range(K):  # the first sample at which some face is within the margin
        for b in range(P):
            lo, hi = _interval(Q, b, k, Qn, dn, gn, anchor, d_anchor, g_anchor, balls, unit, half_c)
            if math.isfinite(lo) and math.isfinite(hi):
                if hi <= -margin or lo >= margin:
                    continue  # |d| >= margin
                if lo > -margin and hi < margin:
                    first = k
                    break
            _view_one(T, revolute, rot, axis, start, axes, Q[b, k], balls[k], pair, False, p, Rt, R, o, z, w,
                      nrm, face, out)
            anchor[b], d_anchor[b] = k, out[2]
            _d_gradient(T, axes, balls[k], R, o, z, w, g_anchor[b])
            if abs(out[2]) < margin:
                first = k
                break
        if first >= 0:
            break
    if first < 0:
        first = K - 2
    k0 = max(0, min(first - 1, K - 2))
    ab = np.empty(2)
    # the d and dd/dq the previous motion (nd, ng where nok) and this one (cd, cg where cok) evaluated
    nd, ng, nok = np.empty(K), np.empty((K, n)), np.zeros(K, dtype=np.bool_)
    cd, cg, cok = np.empty(K), np.empty((K, n)), np.zeros(K, dtype=np.bool_)
    for b in range(P):
        nd, cd = cd, nd
        ng, cg = cg, ng
        nok, cok = cok, nok
        cok[:] = False
        offset[b, 0] = np.nan
        offset[b, 1] = np.nan
        time[b] = np.nan
        carried = False  # (lo_c, hi_c): sample k's bound from the step before (its k + 1), if no evaluation
        lo_c = hi_c = 0.0
        for k in range(k0, K - 1):
            lo1, hi1 = _interval(Q, b, k + 1, Qn, dn, gn, anchor, d_anchor, g_anchor, balls, unit, half_c)
            if carried:
                lo0, hi0 = lo_c, hi_c
            else:
                lo0, hi0 = _interval(Q, b, k, Qn, dn, gn, anchor, d_anchor, g_anchor, balls, unit, half_c)
            if not ((lo0 > 0 and lo1 > 0) or hi0 <= 0):  # undecided: the previous motion's bound too
                lo1, hi1 = _neighbour(Q, b, k + 1, lo1, hi1, nd, ng, nok, half_c)
                lo0, hi0 = _neighbour(Q, b, k, lo0, hi0, nd, ng, nok, half_c)
            carried, lo_c, hi_c = True, lo1, hi1
            if (lo0 > 0 and lo1 > 0) or hi0 <= 0:
                continue  # d0 > 0 and d1 <= 0 ruled out
            carried = False  # an evaluation may follow: the anchor moves
            if anchor[b] == k:
                d0 = d_anchor[b]
            else:
                _view_one(T, revolute, rot, axis, start, axes, Q[b, k], balls[k], pair, False, p, Rt, R, o, z,
                          w, nrm, face, out)
                d0 = out[2]
                anchor[b], d_anchor[b] = k, d0
                _d_gradient(T, axes, balls[k], R, o, z, w, g_anchor[b])
            cd[k], cok[k] = d0, True
            for i in range(n):
                cg[k, i] = g_anchor[b, i]
            if not d0 > 0:
                continue
            lo1, hi1 = _interval(Q, b, k + 1, Qn, dn, gn, anchor, d_anchor, g_anchor, balls, unit, half_c)
            lo1, hi1 = _neighbour(Q, b, k + 1, lo1, hi1, nd, ng, nok, half_c)
            if lo1 > 0:
                continue
            _view_one(T, revolute, rot, axis, start, axes, Q[b, k + 1], balls[k + 1], pair, True, p, Rt, R, o,
                      z, w, nrm, face, out)
            d1 = out[2]
            anchor[b], d_anchor[b] = k + 1, d1
            _d_gradient(T, axes, balls[k + 1], R, o, z, w, g_anchor[b])
            cd[k + 1], cok[k + 1] = d1, True
            for i in range(n):
                cg[k + 1, i] = g_anchor[b, i]
            if d1 <= 0:
                ab[0], ab[1] = out[0], out[1]
                _view_one(T, revolute, rot, axis, start, axes, Q[b, k], balls[k], pair, True, p, Rt, R, o, z,
                          w, nrm, face, out)
                frac = d0 / (d0 - d1)
                time[b] = t[k] + frac * (t[k + 1] - t[k])
                offset[b, 0] = (1 - frac) * out[0] + frac * ab[0]
                offset[b, 1] = (1 - frac) * out[1] + frac * ab[1]
                break
