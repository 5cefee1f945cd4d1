"""Phase 2's terminal events (distance, joint limits, stall), one search for both compiled integrators.

The integrators (:mod:`dynshape.planning._integrators` for planar chains,
:mod:`dynshape.planning._chain_integrators` for general serial chains) evaluate the event values at
the ends of every step; :func:`first_event` finds the event that changes sign first inside a step,
by bisection on the step's own interpolant: the cubic Hermite of the fixed-step RK4 (planar) or
RK45's quartic dense output (general chains), with the event values of that layout. The layout is the
argument of :func:`first_event` that is not None (numba drops the other branch), and the search is
inlined into each integrator, so that each runs the code it ran when it had a copy of its own.

Inputs are trusted float64 arrays; angles [rad], lengths [m], times [s].
"""

from __future__ import annotations

import math

from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_eval import chain_kinematics
from dynshape.dynamics.planar import kin

__all__ = ["chain_events", "chain_task", "first_event", "hermite", "planar_events", "quartic"]

#: Halvings of the step's fraction in the bisection (to below the spacing of doubles in [0, 1]).
_HALVINGS = 60
_INL = {"cache": True, "nogil": True, "error_model": "numpy", "inline": "always"}


# -- planar chains: the fixed-step RK4's interpolant and event values ------------------------------
@njit(cache=True, nogil=True)
def planar_events(P, tip, p_h, r_max, lo, hi, q, Org, E, out):
    """Event values: distance beyond r_max, then (hi_j - q_j, q_j - lo_j) per joint."""
    n = q.shape[0]
    kin(P, tip, q, Org, E)
    dx = Org[n, 0] - p_h[0]
    dy = Org[n, 1] - p_h[1]
    out[0] = math.sqrt(dx * dx + dy * dy) - r_max
    for j in range(n):
        out[1 + 2 * j] = hi[j] - q[j]
        out[2 + 2 * j] = q[j] - lo[j]


@njit(cache=True, nogil=True)
def hermite(y0, f0, y1, f1, h, s, out):
    """Cubic Hermite interpolant at fraction s in [0, 1] of a step of length h."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    for i in range(y0.shape[0]):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]


# -- general chains: RK45's dense output and event values ------------------------------------------
@njit(**_INL)
def chain_events(p_h, r_max, lo, hi, min_speed, y, P, J, out):
    """Event values at y = (q, q') with P, J its task point and Jacobian: distance beyond r_max,
    (hi_j - q_j, q_j - lo_j) per joint, task speed - min_speed."""
    n = lo.shape[0]
    m = p_h.shape[0]
    d = 0.0
    s = 0.0
    for a in range(m):
        d += (P[0, a] - p_h[a]) ** 2
        v = 0.0
        for i in range(n):
            v += J[0, a, i] * y[n + i]
        s += v * v
    out[0] = math.sqrt(d) - r_max
    for j in range(n):
        out[1 + 2 * j] = hi[j] - y[j]
        out[2 + 2 * j] = y[j] - lo[j]
    out[1 + 2 * n] = math.sqrt(s) - min_speed


@njit(**_INL)
def quartic(y_old, Qk, h, x, out):
    """RK45's dense output at fraction x of a step of length h: y_old + h Q (x, x^2, x^3, x^4)."""
    for i in range(y_old.shape[0]):
        pw = x
        s = 0.0
        for j in range(Qk.shape[1]):
            s += Qk[i, j] * pw
            pw *= x
        out[i] = y_old[i] + h * s


@njit(**_INL)
def chain_task(T, y, Q1, P, J):
    """Task point P (1, m) and Jacobian J (1, m, n) at q = y[:n]."""
    for i in range(Q1.shape[1]):
        Q1[0, i] = y[i]
    chain_kinematics(T, Q1[0], P[0], J[0])


# -- the search ------------------------------------------------------------------------------------
@njit(**_INL)
def _values_at(s, planar, chain, tmp, evm):
    """Event values evm at fraction s of the step, its state into tmp (the layout that is not None)."""
    if planar is not None:
        P, tip, p_h, r_max, lo, hi, Org, E, y0, f0, y1, f1, h = planar
        hermite(y0, f0, y1, f1, h, s, tmp)
        planar_events(P, tip, p_h, r_max, lo, hi, tmp[:lo.shape[0]], Org, E, evm)
    if chain is not None:
        T, p_h, r_max, lo, hi, min_speed, Q1, P, J, y_old, Qk, h = chain
        quartic(y_old, Qk, h, s, tmp)
        chain_task(T, tmp, Q1, P, J)
        chain_events(p_h, r_max, lo, hi, min_speed, tmp, P, J, evm)


@njit(**_INL)
def first_event(ev0, ev1, one_way_last, planar, chain, tmp, evm):
    """(index of the event that changes sign first inside the step, -1 if none; its fraction of the step).

    ev0, ev1 are the event values at the step's ends. An event counts on any sign change (through or
    onto zero), the last one only falling when ``one_way_last`` (the stall: speeding up from rest is
    none). Its fraction is found by bisection on the interpolant, the end of the last bracket (the
    first fraction at or past the crossing). ``planar`` = (P, tip, p_h, r_max, lo, hi, Org, E, y0,
    f0, y1, f1, h) of :func:`planar_events` and :func:`hermite` or ``chain`` = (T, p_h, r_max, lo, hi,
    min_speed, Q1, P, J, y_old, Qk, h) of :func:`chain_events` and :func:`quartic` (the other None);
    tmp (2n,) and evm (as ev0) scratch.
    """
    nev = ev0.shape[0]
    first = -1
    s_first = 2.0
    for e in range(nev):
        a, b = ev0[e], ev1[e]
        down = a >= 0.0 and b <= 0.0
        up = a <= 0.0 and b >= 0.0 and not (one_way_last and e == nev - 1)
        if down or up:
            s_lo, s_hi = 0.0, 1.0
            for _ in range(_HALVINGS):
                mid = 0.5 * (s_lo + s_hi)
                _values_at(mid, planar, chain, tmp, evm)
                if (evm[e] <= 0.0) == (a <= 0.0) and evm[e] != 0.0:
                    s_lo = mid
                else:
                    s_hi = mid
            if s_hi < s_first:
                s_first, first = s_hi, e
    return first, s_first
