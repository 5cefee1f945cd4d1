"""The compiled rollout of :mod:`dynshape.simulation.numba_engine`: batched RK4 of a serial chain.

Trials are processed in blocks of ``LANES``: every per-trial quantity is an array (..., LANES) with
the trial innermost, and each arithmetic statement is a loop over the lanes, so LLVM turns it into
SIMD code. Two forward-dynamics paths share the integrator:

- ``planar``: every joint revolute about its own z axis and every joint placement a rotation about
  z (a planar chain, such as the reference arm). Closed-form O(n) recursions in world coordinates:
  Newton-Euler for the bias torque h(q, qd) (gravity included) and composite bodies for M(q), then a
  lane-wise Cholesky solve. sin/cos come from :func:`dynshape.dynamics.lane_math.sincos`, a branch-free
  polynomial that vectorises (libm's does not). A chain of three joints takes the unrolled step of
  :mod:`dynshape.simulation._planar3_rk4` instead (about 4x faster: one vectorised loop per step).
- ``general``: any serial chain of revolute or prismatic joints (axes, placements and inertias of
  the Pinocchio model; :mod:`dynshape.dynamics.chain_lanes`): world-frame recursive Newton-Euler for h,
  the composite-rigid-body algorithm for M, Cholesky, vectorised over the lanes like the planar
  path, with the whole RK4 step in one flat scratch (:mod:`dynshape.simulation._chain_rk4`).

All angles in [rad], lengths in [m], torques in [N m]. Compiled with ``cache=True``; one signature
per function and path (:func:`rollout_chunk`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dynshape.dynamics.chain_lanes import chain_scratch, chain_tip
from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import LANES
from dynshape.dynamics.planar_lanes import planar_fd, planar_tip
from dynshape.simulation._chain_rk4 import rk4_chain
from dynshape.simulation._planar3_rk4 import rk4_planar3 as _rk4_planar3
from dynshape.simulation._rng import fill_lanes as _fill_lanes
from dynshape.simulation._rng import seed_lane as _seed_lane


# -- the integrator --------------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _stage_torque(base, brk, damping, limits, qd, out, nl):
    n = base.shape[0]
    for i in range(n):
        c, lim = damping[i], limits[i]
        for ln in range(nl):
            out[i, ln] = base[i, ln] + brk[ln] * min(max(-c * qd[i, ln], -lim), lim)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _rk4(P, g2, h, x, v, base, brk, damping, limits, nl, R, W, M):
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


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _step(P3, P, g2, chain, h, x, v, base, brk, damping, limits, nl, R, W, M, S, Mm):
    """One plant step on the path whose table is not None (see :func:`rollout_chunk`)."""
    if P3 is not None:
        _rk4_planar3(P3, g2, h, x, v, base, brk, damping, limits, nl)
    if P is not None:
        _rk4(P, g2, h, x, v, base, brk, damping, limits, nl, R, W, M)
    if chain is not None:
        rk4_chain(chain, h, x, v, base, brk, damping, limits, nl, S, Mm)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _record(P3, P, chain, tip, axes, x, v, nl, b0, k, W, S, out_q, out_qd, out_pos):
    """Lanes [0, nl) of the state and the task point into row k of trials b0 + lane of the records."""
    n = x.shape[0]
    for ln in range(nl):
        for i in range(n):
            out_q[b0 + ln, k, i] = x[i, ln]
            out_qd[b0 + ln, k, i] = v[i, ln]
    if P3 is not None:
        planar_tip(P3, tip, x, nl, W, out_pos, b0, k, axes)
    if P is not None:
        planar_tip(P, tip, x, nl, W, out_pos, b0, k, axes)
    if chain is not None:
        chain_tip(chain, tip, x, nl, S, out_pos, b0, k, axes)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _mark_crossing(x, lower, upper, nl, crossed):
    """crossed[ln] becomes > 0 once a joint of lane ln is outside [lower, upper] (the largest excess
    so far); branch-free so that the loop over the lanes vectorises. Finite bounds only: the kernel
    assumes no infinities."""
    n = x.shape[0]
    for i in range(n):
        lo, hi = lower[i], upper[i]
        for ln in range(nl):
            xi = x[i, ln]
            crossed[ln] = max(crossed[ln], max(lo - xi, xi - hi))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def rollout_chunk(P3, P, g2, chain, grav, tip, axes, hold, noise, period, q0, qd0, start,
                  damping, limits, sub, dt, words, first, scale, lower, upper, out_q, out_qd, out_pos,
                  out_tau, out_crossed):
    """Roll out trials (B,) of ``hold`` (K, n) plus noise, S = (K - 1) * period plant steps.

    The path is the one of ``P3`` (the planar table: the unrolled 3-joint step), ``P`` (the planar
    table: the generic planar step) and ``chain`` (the general chain's arrays) that is not None:
    numba drops the branches of a None argument when it compiles (``if arg is not None`` on an
    argument typed None), so a run compiles only the path it uses, one signature per path.

    The noise is ``noise`` (B, S, n) [N m], or, when ``words`` is not empty, drawn here: trial b
    gets ``scale * trial_generator(seed, first + b).standard_normal((S, n))`` with ``words`` the
    seed's 32-bit words (:mod:`dynshape.simulation._rng`; ``noise`` is then unused).
    Trial b brakes from control sample ``start[b]`` (K - 1 = never): the nominal torque is replaced
    by the damper ``-clip(damping * qd, -limits, limits)`` and each plant step of ``dt`` [s] is
    split into ``sub`` RK4 substeps. Writes q, qd (B, K, n), the task point (B, K, m), the
    torque at the start of every plant step (B, S, n) and, in ``out_crossed`` (B,) uint8, 1 for a
    trial with a joint outside ``[lower, upper]`` (n,) [rad] or [m] (finite) after any plant step.
    """
    batch, steps, n = out_tau.shape
    K = hold.shape[0]
    draw = words.size > 0
    rng = np.empty((LANES, 4), dtype=np.uint64)
    pool = np.empty(4, dtype=np.uint64)
    ent = np.empty(words.size + 6, dtype=np.uint64)
    L = LANES
    x = np.empty((n, L))
    v = np.empty((n, L))
    xa = np.empty((n, L))
    va = np.empty((n, L))
    x0 = np.empty((n, L))
    v0 = np.empty((n, L))
    base = np.empty((n, L))
    brk = np.empty(L)
    R = np.empty((11, n, L))
    W = np.empty((13, n + 1, L))
    M = np.empty((n, n, L))
    S = np.empty((1, 1))
    Mm = np.empty((1, 1, 1))
    if chain is not None:
        S = chain_scratch(n, grav)
        Mm = np.empty((n, n, L))
    crossed = np.empty(L)  # > 0: the lane's trial crossed a limit
    hsub = dt / sub
    for b0 in range(0, batch, L):
        nl = min(L, batch - b0)
        crossed[:] = 0.0
        for ln in range(nl):
            for i in range(n):
                x[i, ln] = q0[b0 + ln, i]
                v[i, ln] = qd0[b0 + ln, i]
            if draw:
                _seed_lane(words, first + b0 + ln, rng[ln], pool, ent)
        for s in range(steps):
            k = s // period
            if s % period == 0:
                _record(P3, P, chain, tip, axes, x, v, nl, b0, k, W, S, out_q, out_qd, out_pos)
            braking = 0
            for ln in range(nl):
                on = 1.0 if s >= start[b0 + ln] * period else 0.0
                brk[ln] = on
                braking += int(on)
            if draw:
                _fill_lanes(rng, scale, va, nl)
                for i in range(n):
                    for ln in range(nl):
                        base[i, ln] = va[i, ln] + (1.0 - brk[ln]) * hold[k, i]
            else:
                for i in range(n):
                    for ln in range(nl):
                        base[i, ln] = noise[b0 + ln, s, i] + (1.0 - brk[ln]) * hold[k, i]
            _stage_torque(base, brk, damping, limits, v, xa, nl)
            for ln in range(nl):
                for i in range(n):
                    out_tau[b0 + ln, s, i] = xa[i, ln]
            if braking == 0:
                _step(P3, P, g2, chain, dt, x, v, base, brk, damping, limits, nl, R, W, M, S,
                      Mm)
                _mark_crossing(x, lower, upper, nl, crossed)
                continue
            mixed = braking < nl
            if mixed:
                for i in range(n):
                    for ln in range(nl):
                        x0[i, ln] = x[i, ln]
                        v0[i, ln] = v[i, ln]
                _step(P3, P, g2, chain, dt, x, v, base, brk, damping, limits, nl, R, W, M, S,
                      Mm)
                for i in range(n):
                    for ln in range(nl):
                        xa[i, ln] = x[i, ln]
                        va[i, ln] = v[i, ln]
                        x[i, ln] = x0[i, ln]
                        v[i, ln] = v0[i, ln]
            for _ in range(sub):
                _step(P3, P, g2, chain, hsub, x, v, base, brk, damping, limits, nl, R, W, M,
                      S, Mm)
            if mixed:
                for i in range(n):
                    for ln in range(nl):
                        if brk[ln] == 0.0:
                            x[i, ln] = xa[i, ln]
                            v[i, ln] = va[i, ln]
            _mark_crossing(x, lower, upper, nl, crossed)
        _record(P3, P, chain, tip, axes, x, v, nl, b0, K - 1, W, S, out_q, out_qd, out_pos)
        for ln in range(nl):
            out_crossed[b0 + ln] = 1 if crossed[ln] > 0.0 else 0
