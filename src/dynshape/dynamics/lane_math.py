"""Small compiled building blocks shared by the kernels: a vectorisable sin/cos and a lane-wise Cholesky.

Arrays of per-trial values carry the trial ("lane") axis last; see :mod:`dynshape.simulation._rollout`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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


@njit(cache=True, nogil=True, error_model="numpy", fastmath=FAST, inline="always")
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


@njit(cache=True, nogil=True, error_model="numpy", fastmath=FAST)
def cholesky_solve(M, b, nl):
    """Solve M x = b in place (x in b) for SPD M (n, n, L) given by its upper triangle."""
    n = M.shape[0]
    for j in range(n):
        for k in range(j):
            for ln in range(nl):
                M[j, j, ln] -= M[k, j, ln] * M[k, j, ln]
        for ln in range(nl):
            M[j, j, ln] = np.sqrt(M[j, j, ln])
        for i in range(j + 1, n):
            for k in range(j):
                for ln in range(nl):
                    M[j, i, ln] -= M[k, j, ln] * M[k, i, ln]
            for ln in range(nl):
                M[j, i, ln] /= M[j, j, ln]
    for j in range(n):  # R^T y = b
        for k in range(j):
            for ln in range(nl):
                b[j, ln] -= M[k, j, ln] * b[k, ln]
        for ln in range(nl):
            b[j, ln] /= M[j, j, ln]
    for j in range(n - 1, -1, -1):  # R x = y
        for k in range(j + 1, n):
            for ln in range(nl):
                b[j, ln] -= M[j, k, ln] * b[k, ln]
        for ln in range(nl):
            b[j, ln] /= M[j, j, ln]
