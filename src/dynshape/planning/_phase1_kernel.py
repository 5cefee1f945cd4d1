"""Phase 1's scan refinement compiled for the planar 3R closed form (``ik.Planar2RIK``).

:func:`refine` is ``phase1._Objective.refine`` in one call: SciPy's bounded scalar minimiser
(``minimize_scalar(method='bounded')``, Brent's golden-section and parabolic steps, ported line by
line with SciPy's stopping rule) over the redundancy parameter r, minimising ``sin(q)^2`` of the
deviation angle q between u_max and u_t at the closed-form configuration on the target. u_max is
the planar closed form of :func:`dynshape.dynamics.planar.u_max` (arms without in-plane gravity),
the angle that of :func:`dynshape.analysis.axis_angle`. The same arithmetic as the NumPy path up to
the order of a few sums, so the minimiser takes the same steps and stops at the same r to rounding.

Inputs are trusted float64 arrays; angles [rad], lengths [m].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.planar import jac, kin, u_max

__all__ = ["closed_form", "deviation", "refine"]

_INL = {"cache": True, "nogil": True, "error_model": "numpy", "inline": "always"}
_SQRT_EPS = math.sqrt(2.2e-16)  # SciPy's, as its bounded minimiser takes it
_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))


@njit(**_INL)
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(**_INL)
def closed_form(geo, target, r, branch, q):
    """Planar2RIK's closed form at parameter r into q (3,); returns False (q NaN) out of reach.

    ``geo`` (10,): the first joint's origin (2), the first link's vector (2), the last two links'
    lengths (2) and the three link angles alpha (3) [rad], then unused; see ``Planar2RIK``.
    """
    dwx = target[0] - geo[0]
    dwy = target[1] - geo[1]
    cr = math.cos(r)
    sr = math.sin(r)
    dx = cr * dwx + sr * dwy - geo[2]
    dy = -sr * dwx + cr * dwy - geo[3]
    l2 = geo[4]
    l3 = geo[5]
    c = (dx * dx + dy * dy - l2 ** 2 - l3 ** 2) / (2.0 * l2 * l3)
    if not (c >= -1.0 and c <= 1.0):
        q[0] = np.nan
        q[1] = np.nan
        q[2] = np.nan
        return False
    rel = math.acos(c) * (1.0 if branch == 0 else -1.0)
    a1 = geo[7]
    vx = l2 * math.cos(a1) + l3 * math.cos(a1 + rel)
    vy = l2 * math.sin(a1) + l3 * math.sin(a1 + rel)
    q[0] = _wrap(r)
    q[1] = _wrap(math.atan2(dy, dx) - math.atan2(vy, vx))
    q[2] = _wrap(rel - geo[8] + a1)
    return True


@njit(**_INL)
def deviation(P, tip, u_t, q, Org, E, J, M, X, u):
    """axis_angle(u_max(q), u_t) [rad] (sign-free), u_max left in u (2,)."""
    kin(P, tip, q, Org, E)
    jac(tip, Org, J)
    u_max(P, Org, E, J, M, X, u)
    na = math.sqrt(u[0] * u[0] + u[1] * u[1])
    nb = math.sqrt(u_t[0] * u_t[0] + u_t[1] * u_t[1])
    ax = u[0] / na
    ay = u[1] / na
    bx = u_t[0] / nb
    by = u_t[1] / nb
    if ax * bx + ay * by < 0.0:
        bx = -bx
        by = -by
    dx = ax - bx
    dy = ay - by
    sx = ax + bx
    sy = ay + by
    return 2.0 * math.atan2(math.sqrt(dx * dx + dy * dy), math.sqrt(sx * sx + sy * sy))


@njit(**_INL)
def _f(P, tip, geo, target, u_t, branch, r, q, Org, E, J, M, X, u):
    if not closed_form(geo, target, r, branch, q):
        return 4.0
    s = math.sin(deviation(P, tip, u_t, q, Org, E, J, M, X, u))
    return s * s


@njit(cache=True, nogil=True, error_model="numpy")
def refine(P, tip, geo, target, u_t, branch, x1, x2, xatol, maxfun, q):
    """Minimise sin^2 of the deviation over r in [x1, x2] (SciPy's bounded Brent, ``xatol``,
    ``maxfun`` evaluations); returns (r, deviation [rad], evaluations), the configuration in q (3,).
    An r out of reach scores 4 (as the NumPy path); its deviation is inf."""
    n = 3
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    J = np.empty((2, n))
    M = np.empty((n, n))
    X = np.empty((2, n))
    u = np.empty(2)
    a, b = x1, x2
    fulc = a + _GOLDEN * (b - a)
    nfc, xf = fulc, fulc
    rat = 0.0
    e = 0.0
    x = xf
    fx = _f(P, tip, geo, target, u_t, branch, x, q, Org, E, J, M, X, u)
    num = 1
    ffulc = fx
    fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = _SQRT_EPS * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # a parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            qq = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * qq - (xf - nfc) * r
            qq = 2.0 * (qq - r)
            if qq > 0.0:
                p = -p
            qq = abs(qq)
            r = e
            e = rat
            if abs(p) < abs(0.5 * qq * r) and p > qq * (a - xf) and p < qq * (b - xf):
                rat = (p + 0.0) / qq
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    d = xm - xf
                    si = (1.0 if d > 0.0 else (-1.0 if d < 0.0 else 0.0)) + (1.0 if d == 0.0 else 0.0)
                    rat = tol1 * si
            else:
                golden = True
        if golden:
            e = (a - xf) if xf >= xm else (b - xf)
            rat = _GOLDEN * e
        si = (1.0 if rat > 0.0 else (-1.0 if rat < 0.0 else 0.0)) + (1.0 if rat == 0.0 else 0.0)
        x = xf + si * max(abs(rat), tol1)
        fu = _f(P, tip, geo, target, u_t, branch, x, q, Org, E, J, M, X, u)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = _SQRT_EPS * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfun:
            break
    # the configuration and deviation at the minimiser (the NumPy path's final `at`)
    if not closed_form(geo, target, xf, branch, q):
        return xf, np.inf, num + 1
    return xf, deviation(P, tip, u_t, q, Org, E, J, M, X, u), num + 1
