"""The planar hit prediction's success integral in one compiled loop over the nodes
(:func:`~dynshape.analysis._prediction_steps.planar_success`, whose NumPy form
:func:`~dynshape.analysis._prediction_steps.planar_success_numpy` it replaces).

The same quadrature in the same order per point; it differs from NumPy's only in the last bits: the
standard normal CDF from ``math.erf``/``math.erfc`` (Cephes' ``ndtr`` formula, as SciPy evaluates it)
and the 24 points summed in order (NumPy sums pairwise). The result is summed into the success
probability and nothing else, so these roundings stay roundings (about 1e-16).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)

__all__ = ["planar_success_kernel"]

_SQRT1_2 = 1.0 / math.sqrt(2.0)
_SQRT_2PI = math.sqrt(2.0 * math.pi)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _ndtr(a):
    """The standard normal CDF at a (Cephes' ndtr, as scipy.special.ndtr)."""
    if math.isnan(a):
        return math.nan
    x = a * _SQRT1_2
    z = abs(x)
    if z < _SQRT1_2:
        return 0.5 + 0.5 * math.erf(x)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if x > 0 else y


@njit(cache=True, nogil=True, error_model="numpy")
def planar_success_kernel(offset, sa, angle, rho, sp, cond, half, radius, tolerance, x, wx, out):
    """out (J,) of :func:`~dynshape.analysis._prediction_steps.planar_success` from the nodes' offset,
    its standard deviation sa, the normal's angle, the correlation rho, the angle's standard deviation
    sp and its conditional one cond (J,) each; x, wx the Gauss-Legendre rule on [-1, 1]."""
    reach = half + radius
    for j in range(offset.shape[0]):
        total = 0.0
        for piece in range(3):
            lo = -reach if piece == 0 else (-half if piece == 1 else half)
            hi = -half if piece == 0 else (half if piece == 1 else reach)
            a0 = min(max(offset[j] - 8 * sa[j], lo), hi)
            a1 = min(max(offset[j] + 8 * sa[j], lo), hi)
            span = (a1 - a0) / 2
            if span == 0.0:  # the piece lies beyond 8 standard deviations: every term is zero
                continue
            part = 0.0
            for i in range(x.shape[0]):
                a = a0 + span * (x[i] + 1)
                z = (a - offset[j]) / sa[j]
                density = math.exp(-0.5 * z**2) / (_SQRT_2PI * sa[j])
                edge = min(max((abs(a) - half) / radius, 0.0), 1.0)
                tilt = np.sign(a) * math.asin(edge)
                mean = angle[j] + rho[j] * sp[j] * z
                inside = (_ndtr((tolerance - tilt - mean) / cond[j])
                          - _ndtr((-tolerance - tilt - mean) / cond[j]))
                part += span * wx[i] * density * inside
            total += part
        out[j] = min(max(total, 0.0), 1.0)
