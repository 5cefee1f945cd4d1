"""Small compiled building blocks shared by the kernels: a vectorisable sin/cos and tanh, the SPD solve
and the RK4 combination.

Arrays of per-trial values carry the trial ("lane") axis last; see :mod:`dynshape.simulation._rollout`.
The helpers are inlined by LLVM (``forceinline=True``): each compiles once, with the flags it states
(fast-math or not, never inherited: numba would give every caller the flags of the first one that
compiled it), into the same code as if written in its caller. :func:`tanh`, which lane kernels with
fast-math and planner kernels without it both call, is inlined in Numba's IR instead
(``inline="always"``: it compiles with each caller's flags). IR inlining retypes a helper in every
caller: it made the reference arm's step 24-30 CPU-s of a cold compile, about 5 with LLVM's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)

#: LLVM fast-math flags of the kernels: FMA contraction and reciprocal division, no reassociation
#: (which would break the Cody-Waite argument reduction of :func:`sincos`).
FAST = {"contract", "arcp", "nsz", "ninf", "nnan"}

#: Trials per block of the kernels (the lane axis, innermost).
LANES = 64

# Cody-Waite split of pi/2 (fdlibm) and the fdlibm sin/cos kernel coefficients on [-pi/4, pi/4].
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@njit(cache=True, nogil=True, error_model="numpy", fastmath=FAST, forceinline=True)
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x) to ~1 ulp for |x| < 1e5 rad, without branches (vectorisable)."""
    k = np.floor(x * _INV_PIO2 + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    quad = k - 4.0 * np.floor(0.25 * k)  # 0, 1, 2, 3
    odd = quad - 2.0 * np.floor(0.5 * quad)
    sign_s = 1.0 - 2.0 * np.floor(0.5 * quad)  # + for quadrants 0, 1
    half = np.floor(0.5 * (quad + 1.0))
    sign_c = 1.0 - 2.0 * (half - 2.0 * np.floor(0.5 * half))  # + for quadrants 0, 3
    return sign_s * ((1.0 - odd) * s + odd * c), sign_c * ((1.0 - odd) * c + odd * s)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=FAST)
def sincos_array(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sincos` over a 1-D array (for tests)."""
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = sincos(x[i])
    return s, c


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def chol(M):
    """Cholesky factor of symmetric positive definite M (n, n) in place (lower triangle; the upper
    triangle above the diagonal is left as it was)."""
    n = M.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        d = math.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s / d


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def chol_subst(L, b):
    """Solve L L^T x = b in place (b <- x) with the factor of :func:`chol`."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def rk4_increment(h, k1, k2, k3, k4):
    """The classical RK4 update ``h / 6 (k1 + 2 k2 + 2 k3 + k4)`` of one state component over a step h
    from its four stage slopes (the planner's integrators and the covariance's linearised step)."""
    return h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=FAST, forceinline=True)
def rk4_lane_increment(h, k1, k2, k3, k4):
    """The simulator's form of the RK4 update, ``(k1 / 6 + k2 / 3 + k3 / 3 + k4 / 6) h``, as MuJoCo's
    mj_RungeKutta weighs the stages.

    The same sum as :func:`rk4_increment` with other roundings: the Monte Carlo kernels
    (:mod:`dynshape.simulation._planar3_rk4`, :mod:`dynshape.simulation._chain_rk4`) keep it so that
    their trials stay bit for bit what they were (and next to MuJoCo's); either form in both places
    would change the numbers of one of them.
    """
    return (k1 * (1.0 / 6.0) + k2 * (1.0 / 3.0) + k3 * (1.0 / 3.0) + k4 * (1.0 / 6.0)) * h


# 1/k! for k = 17 down to 1: the Taylor series of expm1 on [-0.625, 0] (truncation below 1e-18).
_E17, _E16 = 1.0 / 355687428096000.0, 1.0 / 20922789888000.0
_E15, _E14 = 1.0 / 1307674368000.0, 1.0 / 87178291200.0
_E13, _E12, _E11, _E10 = 1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0
_E9, _E8, _E7, _E6, _E5 = 1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0
_E4, _E3 = 1.0 / 24.0, 1.0 / 6.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def tanh(x: float) -> float:
    """tanh x to about 1e-15 relative (7e-16 measured against libm over [-30, 30] and down to 1e-300),
    without branches or library calls, so that a loop over lanes that holds it vectorises (libm's
    tanh keeps LLVM from it).

    With a = min(|x|, 20): E = expm1(-2a / 64) by its Taylor series, then six doublings
    expm1(2y) = E (E + 2), which keep its relative accuracy near 0 (no cancellation); tanh a =
    -E / (2 + E), with the sign of x.
    """
    a = min(abs(x), 20.0)
    y = a * (-2.0 / 64.0)
    p = _E17 * y + _E16
    p = p * y + _E15
    p = p * y + _E14
    p = p * y + _E13
    p = p * y + _E12
    p = p * y + _E11
    p = p * y + _E10
    p = p * y + _E9
    p = p * y + _E8
    p = p * y + _E7
    p = p * y + _E6
    p = p * y + _E5
    p = p * y + _E4
    p = p * y + _E3
    p = p * y + 0.5
    p = p * y + 1.0
    e = p * y
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    return math.copysign(-e / (2.0 + e), x)


@njit(cache=True, nogil=True, error_model="numpy")
def tanh_array(x: np.ndarray) -> np.ndarray:
    """:func:`tanh` over a 1-D array (for tests)."""
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = tanh(x[i])
    return out
