"""Where each motion's bat face crosses the ball's plane, from its offsets and normal distances at the
samples (:func:`evaluate_near`, the crossing of :func:`~dynshape.analysis.hitting.evaluate_hits`), for
the hit prediction's :class:`~dynshape.analysis._crossing.BatView` (split out of
:mod:`~dynshape.analysis._crossing`, which re-exports these names).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape import ahead

__all__ = ["MARGIN", "Pass", "evaluate_near"]

Array = NDArray[np.float64]
#: [m]: before the first sample at which some motion's face is this near the ball's plane, no
#: crossing is looked for (:func:`evaluate_near`).
MARGIN = 0.1


@dataclass(frozen=True)
class Pass:
    """Where each trial's bat front face reaches the ball's plane: offset along the face [m] (B,)
    (3-D: (B, 2) on the paddle's face and side axes) and time [s] (B,), NaN if it never does (the
    crossing part of a HitOutcome)."""

    lateral_offset: Array
    pass_time: Array


def evaluate_near(t: Array, a: Array, d: Array, margin: float = MARGIN) -> Pass:
    """The crossing of :func:`~dynshape.analysis.hitting.evaluate_hits` (same arithmetic, same
    numbers; the contact search, which the prediction does not use, is skipped) from the offsets
    a (B, K) (3-D: (B, K, 2)) and normal distances d (B, K) of :meth:`BatView.local` at the samples
    t (K,) [s], on the samples from the first at which any trial's bat face is within ``margin``
    [m] of the ball's plane (one sample earlier): before it no trial can touch the ball or cross
    its plane."""
    ahead.wait_for(ahead.CROSSING)
    if a.ndim == 2:  # planar: one compiled pass, the same arithmetic
        offset, time = np.empty(d.shape[0]), np.empty(d.shape[0])
        _near_crossing(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(a, dtype=float),
                       np.ascontiguousarray(d, dtype=float), float(margin), offset, time)
        return Pass(lateral_offset=offset, pass_time=time)
    near = (np.abs(d) < margin).any(axis=0)
    first = int(np.argmax(near)) if near.any() else d.shape[1] - 2
    k0 = max(0, min(first - 1, d.shape[1] - 2))
    ta = np.asarray(t[k0:], dtype=float)
    a, dn = a[:, k0:], d[:, k0:]
    d0, d1 = dn[:, :-1], dn[:, 1:]
    crossing = (d0 > 0) & (d1 <= 0)
    passed = crossing.any(axis=1)
    k_pass = np.argmax(crossing, axis=1)
    rows = np.arange(d.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = d0[rows, k_pass] / (d0[rows, k_pass] - d1[rows, k_pass])
    frac = np.where(passed, frac, 0.0)
    dt = np.diff(ta)
    time = np.where(passed, ta[k_pass] + frac * dt[k_pass], np.nan)
    if a.ndim == 3:
        ab = (1 - frac[:, None]) * a[rows, k_pass] + frac[:, None] * a[rows, k_pass + 1]
        return Pass(lateral_offset=np.where(passed[:, None], ab, np.nan), pass_time=time)
    a_pass = (1 - frac) * a[rows, k_pass] + frac * a[rows, k_pass + 1]
    return Pass(lateral_offset=np.where(passed, a_pass, np.nan), pass_time=time)


@njit(cache=True, nogil=True, error_model="numpy")
def _near_crossing(t, a, d, margin, offset, time):
    """:func:`evaluate_near` for planar offsets a (B, K): offset (B,) and time (B,) filled."""
    B, K = d.shape
    first = -1
    for k in range(K):
        for b in range(B):
            if abs(d[b, k]) < margin:
                first = k
                break
        if first >= 0:
            break
    if first < 0:
        first = K - 2
    k0 = max(0, min(first - 1, K - 2))
    for b in range(B):
        offset[b] = np.nan
        time[b] = np.nan
        for k in range(k0, K - 1):
            d0 = d[b, k]
            d1 = d[b, k + 1]
            if d0 > 0 and d1 <= 0:
                frac = d0 / (d0 - d1)
                time[b] = t[k] + frac * (t[k + 1] - t[k])
                offset[b] = (1 - frac) * a[b, k] + frac * a[b, k + 1]
                break
