"""The controller's law in the compiled rollout (:func:`._rollout.rollout_chunk`), lane by lane.

The law is :mod:`dynshape.control.controller`'s: at control sample k a block of lanes measures
``y_k = (quantise(q_k + v_q), q'_k + v_qd)``, keeps it in a ring of ``d + 1`` samples per lane (the
delay; before the swing ``y_{j<0} = y_0``), and commands ``c_k = tau_hold[k] + K_k (x_d,k - y_{k-d})``,
limited in rate, until the nominal's tracked periods end (then ``c_k = tau_hold[k]``). The kernel
adds ``(1 - brk) ((c_k - tau_hold[k]) + delta c_k)`` to each plant step's noise row, so that the
steps apply ``(1 + delta) c_k + w`` and record it, with no change to the step itself.

The measurement noise is drawn per lane from trial b's own stream ``measurement_seed(seed, b)``
(:func:`dynshape.simulation._rng.seed_stream`: SeedSequence's entropy of the spawn key
``(b, MEASUREMENT_STREAM)``, PCG64, NumPy's ziggurat: :mod:`._rng`), 2 n standard normals per control
sample, q's n first. The products with the standard deviations and the quantisation are compiled
without fast-math and out of line (:func:`measure`, :func:`scaled_rows`), so that ``y`` is NumPy's bit
for bit given the same state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.lane_math import FAST as _FAST

__all__ = ["command", "measure", "scaled_rows"]

_U = np.uint64


@njit(cache=True, nogil=True)
def scaled_rows(meas, b0, k, std, out, nl):
    """out[j, ln] = meas[b0 + ln, k, j] * std[j]: explicit standard-normal draws (B, K - 1, 2n) scaled
    as NumPy scales them (no fast-math: no contraction into a later sum)."""
    for j in range(out.shape[0]):
        c = std[j]
        for ln in range(nl):
            out[j, ln] = meas[b0 + ln, k, j] * c


@njit(cache=True, nogil=True)
def measure(cur, q_row, qd_row, v, res, out, nl):
    """out (2n, L) = the measurement of lanes [0, nl): (res * rint((q + v_q) / res), q' + v_qd) with q, q'
    the rows ``q_row``, ``qd_row`` of the slot ``cur`` and v (2n, L) the scaled noise (res 0: no
    rounding). Without fast-math, so that it is NumPy's ``res * np.round(x / res)`` bit for bit."""
    n = res.shape[0]
    for i in range(n):
        r = res[i]
        yq, q, vq = out[i], cur[q_row + i], v[i]
        if r > 0.0:
            for ln in range(nl):
                yq[ln] = r * np.rint((q[ln] + vq[ln]) / r)
        else:
            for ln in range(nl):
                yq[ln] = q[ln] + vq[ln]
        yd, qd, vd = out[n + i], cur[qd_row + i], v[n + i]
        for ln in range(nl):
            yd[ln] = qd[ln] + vd[ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def command(gains, desired, hold_k, y, rate, limited, cmd, acc, nl):
    """cmd (n, L) <- tau_hold[k] + K_k (x_d,k - y) of lanes [0, nl), each change from the previous cmd
    clipped to +-rate (n,) [N m] when ``limited``; gains K_k (n, 2n), desired x_d,k (2n,), y (2n, L),
    acc (L,) scratch."""
    n = hold_k.shape[0]
    m = desired.shape[0]
    for i in range(n):
        h = hold_k[i]
        for ln in range(nl):
            acc[ln] = h
        for j in range(m):
            g, xd = gains[i, j], desired[j]
            if g != 0.0:
                yj = y[j]
                for ln in range(nl):
                    acc[ln] += g * (xd - yj[ln])
        if limited:
            r = rate[i]
            for ln in range(nl):
                prev = cmd[i, ln]
                cmd[i, ln] = prev + min(max(acc[ln] - prev, -r), r)
        else:
            for ln in range(nl):
                cmd[i, ln] = acc[ln]
