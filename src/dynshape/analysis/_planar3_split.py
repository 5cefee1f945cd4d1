"""The reference arm's linearised RK4 steps in two passes: the nominal first, then the Jacobians.

:func:`linearise3` gives the states x, F and G of
:func:`~dynshape.analysis._planar_linear.linearise_planar` on a 3-joint chain, bit for bit those of
:func:`~dynshape.analysis._planar3_linear.step3` (the same operations in the same order; the test
compares the bits). :func:`step3` interleaves each stage's forward dynamics (a latency-bound chain:
the next stage needs this one's acceleration) with the stage's Jacobian work; here a block of up to
``BLOCK`` steps is rolled first, keeping each stage's values (:func:`~._planar3_linear.forward3`:
joint origins, centre-of-mass offsets, the Cholesky factor of M, the acceleration, the velocity
and the friction slopes), and then the Jacobians of the whole block are formed in one loop over its
steps with no dependence between them, written on scalars (no scratch arrays) so that LLVM
vectorises it across steps (AVX-512: 8 steps a lane). The stage values are stored step-innermost
(``K[stage, field, step]``) for contiguous vector loads. Angles [rad], torques [N m], the step [s].
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.analysis._planar3_linear import _rnea3, _solve3, _tangent3, forward3, step3
from dynshape.dynamics.friction import friction_slope
from dynshape.dynamics.lane_math import rk4_increment

__all__ = ["BLOCK", "linearise3", "linearise3_stepwise", "roll3"]

#: Steps per block of :func:`linearise3`: the stage values of a block (4 x 27 x BLOCK doubles,
#: 55 kB) stay in the L2 cache and below malloc's mmap threshold (no fresh pages per call).
BLOCK = 64
#: Offsets of the block's rows, unsigned: numba then indexes without the wraparound of negative
#: indices, whose select hides the unit stride from LLVM's loop vectoriser.
_U = tuple(np.uint64(i * BLOCK) for i in range(108))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _fill(P, g, q, v, u, K, b):
    """Stage values at (q, v) under u into K[f * BLOCK + b] (27 fields f); returns the
    acceleration."""
    o, e, chol, acc = forward3(P, g, q, v, u)
    for i in range(6):
        K[i * BLOCK + b] = o[i]
        K[(6 + i) * BLOCK + b] = e[i]
        K[(12 + i) * BLOCK + b] = chol[i]
    for i in range(3):
        K[(18 + i) * BLOCK + b] = acc[i]
        K[(21 + i) * BLOCK + b] = v[i]
        slope = 0.0  # step3 adds nothing without friction, here 0.0: the same but for a zero's sign
        if P[12, i] != 0.0 or P[13, i] != 0.0:
            slope = friction_slope(v[i], P[12, i], P[13, i], P[14, i])
        K[(24 + i) * BLOCK + b] = slope
    return acc


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _row(b0, b1, b2, d):
    """Row entry of da/dx_j = -M^-1 dtau_ID/dx_j (in stage3's order)."""
    acc = 0.0
    acc -= b0 * d[0]
    acc -= b1 * d[1]
    acc -= b2 * d[2]
    return acc


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _jac3(m, izz, gx, gy, K, b):
    """The bottom rows of stage3's A (da/dq, da/dv: 18-tuple, row-major) and B (M^-1: 9-tuple) from
    the stage values of :func:`_fill` (K: that stage's part of the flat block, from field 0)."""
    o = (K[b + _U[0]], K[b + _U[1]], K[b + _U[2]], K[b + _U[3]], K[b + _U[4]], K[b + _U[5]])
    e = (K[b + _U[6]], K[b + _U[7]], K[b + _U[8]], K[b + _U[9]], K[b + _U[10]], K[b + _U[11]])
    l00, l10, l11 = K[b + _U[12]], K[b + _U[13]], K[b + _U[14]]
    l20, l21, l22 = K[b + _U[15]], K[b + _U[16]], K[b + _U[17]]
    acc = (K[b + _U[18]], K[b + _U[19]], K[b + _U[20]])
    v = (K[b + _U[21]], K[b + _U[22]], K[b + _U[23]])
    x00, x10, x20 = _solve3(l00, l10, l11, l20, l21, l22, 1.0, 0.0, 0.0)  # x_ij = (M^-1)_ij
    x01, x11, x21 = _solve3(l00, l10, l11, l20, l21, l22, 0.0, 1.0, 0.0)
    x02, x12, x22 = _solve3(l00, l10, l11, l20, l21, l22, 0.0, 0.0, 1.0)
    w, al, f, _ = _rnea3(gx, gy, o, e, m, izz, v, acc)
    d0 = _tangent3(0, o, e, m, w, al, f)
    d1 = _tangent3(1, o, e, m, w, al, f)
    d2 = _tangent3(2, o, e, m, w, al, f)
    d3 = _tangent3(3, o, e, m, w, al, f)
    d4 = _tangent3(4, o, e, m, w, al, f)
    d5 = _tangent3(5, o, e, m, w, al, f)
    d3 = (d3[0] + K[b + _U[24]], d3[1], d3[2])  # the joint friction's slope
    d4 = (d4[0], d4[1] + K[b + _U[25]], d4[2])
    d5 = (d5[0], d5[1], d5[2] + K[b + _U[26]])
    A = (_row(x00, x01, x02, d0), _row(x00, x01, x02, d1), _row(x00, x01, x02, d2),
         _row(x00, x01, x02, d3), _row(x00, x01, x02, d4), _row(x00, x01, x02, d5),
         _row(x10, x11, x12, d0), _row(x10, x11, x12, d1), _row(x10, x11, x12, d2),
         _row(x10, x11, x12, d3), _row(x10, x11, x12, d4), _row(x10, x11, x12, d5),
         _row(x20, x21, x22, d0), _row(x20, x21, x22, d1), _row(x20, x21, x22, d2),
         _row(x20, x21, x22, d3), _row(x20, x21, x22, d4), _row(x20, x21, x22, d5))
    return A, (x00, x01, x02, x10, x11, x12, x20, x21, x22)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _first(A, B):
    """Stage 0's tangents [kx | ku] (6 x 9, row-major): [A | B] (step3's top rows [0, I | 0])."""
    return (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
            A[0], A[1], A[2], A[3], A[4], A[5], B[0], B[1], B[2],
            A[6], A[7], A[8], A[9], A[10], A[11], B[3], B[4], B[5],
            A[12], A[13], A[14], A[15], A[16], A[17], B[6], B[7], B[8])


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _chain(c, T, A, B):
    """[kx | ku]_st = A_st ([I | 0] + c [kx | ku]_{st-1}) + [0 | B_st], step3's sums term by term
    (the top rows of A are [0, I]: written out, generated by a loop over the entries)."""
    return (0.0 + 1.0 * (c * T[27]),
            0.0 + 1.0 * (c * T[28]),
            0.0 + 1.0 * (c * T[29]),
            1.0 + 1.0 * (c * T[30]),
            0.0 + 1.0 * (c * T[31]),
            0.0 + 1.0 * (c * T[32]),
            0.0 + 1.0 * (c * T[33]),
            0.0 + 1.0 * (c * T[34]),
            0.0 + 1.0 * (c * T[35]),
            0.0 + 1.0 * (c * T[36]),
            0.0 + 1.0 * (c * T[37]),
            0.0 + 1.0 * (c * T[38]),
            0.0 + 1.0 * (c * T[39]),
            1.0 + 1.0 * (c * T[40]),
            0.0 + 1.0 * (c * T[41]),
            0.0 + 1.0 * (c * T[42]),
            0.0 + 1.0 * (c * T[43]),
            0.0 + 1.0 * (c * T[44]),
            0.0 + 1.0 * (c * T[45]),
            0.0 + 1.0 * (c * T[46]),
            0.0 + 1.0 * (c * T[47]),
            0.0 + 1.0 * (c * T[48]),
            0.0 + 1.0 * (c * T[49]),
            1.0 + 1.0 * (c * T[50]),
            0.0 + 1.0 * (c * T[51]),
            0.0 + 1.0 * (c * T[52]),
            0.0 + 1.0 * (c * T[53]),
            (A[0] + A[0] * (c * T[0]) + A[1] * (c * T[9]) + A[2] * (c * T[18])
             + A[3] * (c * T[27]) + A[4] * (c * T[36]) + A[5] * (c * T[45])),
            (A[1] + A[0] * (c * T[1]) + A[1] * (c * T[10]) + A[2] * (c * T[19])
             + A[3] * (c * T[28]) + A[4] * (c * T[37]) + A[5] * (c * T[46])),
            (A[2] + A[0] * (c * T[2]) + A[1] * (c * T[11]) + A[2] * (c * T[20])
             + A[3] * (c * T[29]) + A[4] * (c * T[38]) + A[5] * (c * T[47])),
            (A[3] + A[0] * (c * T[3]) + A[1] * (c * T[12]) + A[2] * (c * T[21])
             + A[3] * (c * T[30]) + A[4] * (c * T[39]) + A[5] * (c * T[48])),
            (A[4] + A[0] * (c * T[4]) + A[1] * (c * T[13]) + A[2] * (c * T[22])
             + A[3] * (c * T[31]) + A[4] * (c * T[40]) + A[5] * (c * T[49])),
            (A[5] + A[0] * (c * T[5]) + A[1] * (c * T[14]) + A[2] * (c * T[23])
             + A[3] * (c * T[32]) + A[4] * (c * T[41]) + A[5] * (c * T[50])),
            (B[0] + A[0] * (c * T[6]) + A[1] * (c * T[15]) + A[2] * (c * T[24])
             + A[3] * (c * T[33]) + A[4] * (c * T[42]) + A[5] * (c * T[51])),
            (B[1] + A[0] * (c * T[7]) + A[1] * (c * T[16]) + A[2] * (c * T[25])
             + A[3] * (c * T[34]) + A[4] * (c * T[43]) + A[5] * (c * T[52])),
            (B[2] + A[0] * (c * T[8]) + A[1] * (c * T[17]) + A[2] * (c * T[26])
             + A[3] * (c * T[35]) + A[4] * (c * T[44]) + A[5] * (c * T[53])),
            (A[6] + A[6] * (c * T[0]) + A[7] * (c * T[9]) + A[8] * (c * T[18])
             + A[9] * (c * T[27]) + A[10] * (c * T[36]) + A[11] * (c * T[45])),
            (A[7] + A[6] * (c * T[1]) + A[7] * (c * T[10]) + A[8] * (c * T[19])
             + A[9] * (c * T[28]) + A[10] * (c * T[37]) + A[11] * (c * T[46])),
            (A[8] + A[6] * (c * T[2]) + A[7] * (c * T[11]) + A[8] * (c * T[20])
             + A[9] * (c * T[29]) + A[10] * (c * T[38]) + A[11] * (c * T[47])),
            (A[9] + A[6] * (c * T[3]) + A[7] * (c * T[12]) + A[8] * (c * T[21])
             + A[9] * (c * T[30]) + A[10] * (c * T[39]) + A[11] * (c * T[48])),
            (A[10] + A[6] * (c * T[4]) + A[7] * (c * T[13]) + A[8] * (c * T[22])
             + A[9] * (c * T[31]) + A[10] * (c * T[40]) + A[11] * (c * T[49])),
            (A[11] + A[6] * (c * T[5]) + A[7] * (c * T[14]) + A[8] * (c * T[23])
             + A[9] * (c * T[32]) + A[10] * (c * T[41]) + A[11] * (c * T[50])),
            (B[3] + A[6] * (c * T[6]) + A[7] * (c * T[15]) + A[8] * (c * T[24])
             + A[9] * (c * T[33]) + A[10] * (c * T[42]) + A[11] * (c * T[51])),
            (B[4] + A[6] * (c * T[7]) + A[7] * (c * T[16]) + A[8] * (c * T[25])
             + A[9] * (c * T[34]) + A[10] * (c * T[43]) + A[11] * (c * T[52])),
            (B[5] + A[6] * (c * T[8]) + A[7] * (c * T[17]) + A[8] * (c * T[26])
             + A[9] * (c * T[35]) + A[10] * (c * T[44]) + A[11] * (c * T[53])),
            (A[12] + A[12] * (c * T[0]) + A[13] * (c * T[9]) + A[14] * (c * T[18])
             + A[15] * (c * T[27]) + A[16] * (c * T[36]) + A[17] * (c * T[45])),
            (A[13] + A[12] * (c * T[1]) + A[13] * (c * T[10]) + A[14] * (c * T[19])
             + A[15] * (c * T[28]) + A[16] * (c * T[37]) + A[17] * (c * T[46])),
            (A[14] + A[12] * (c * T[2]) + A[13] * (c * T[11]) + A[14] * (c * T[20])
             + A[15] * (c * T[29]) + A[16] * (c * T[38]) + A[17] * (c * T[47])),
            (A[15] + A[12] * (c * T[3]) + A[13] * (c * T[12]) + A[14] * (c * T[21])
             + A[15] * (c * T[30]) + A[16] * (c * T[39]) + A[17] * (c * T[48])),
            (A[16] + A[12] * (c * T[4]) + A[13] * (c * T[13]) + A[14] * (c * T[22])
             + A[15] * (c * T[31]) + A[16] * (c * T[40]) + A[17] * (c * T[49])),
            (A[17] + A[12] * (c * T[5]) + A[13] * (c * T[14]) + A[14] * (c * T[23])
             + A[15] * (c * T[32]) + A[16] * (c * T[41]) + A[17] * (c * T[50])),
            (B[6] + A[12] * (c * T[6]) + A[13] * (c * T[15]) + A[14] * (c * T[24])
             + A[15] * (c * T[33]) + A[16] * (c * T[42]) + A[17] * (c * T[51])),
            (B[7] + A[12] * (c * T[7]) + A[13] * (c * T[16]) + A[14] * (c * T[25])
             + A[15] * (c * T[34]) + A[16] * (c * T[43]) + A[17] * (c * T[52])),
            (B[8] + A[12] * (c * T[8]) + A[13] * (c * T[17]) + A[14] * (c * T[26])
             + A[15] * (c * T[35]) + A[16] * (c * T[44]) + A[17] * (c * T[53])))


@njit(cache=True, nogil=True, error_model="numpy")
def _jacobians(m, izz, gx, gy, h, K, nb, s0, F, G, FT):
    """F[s0 + b], G[s0 + b] for b < nb from the block's stage values K (4 x 27 x BLOCK, flat:
    stage, field, step); scratch FT (54 x BLOCK: F's 36 entries then G's 18, step innermost). Flat
    arrays with constant offsets: LLVM then needs only a few alias checks to vectorise the loop."""
    for b in range(np.uint64(nb)):  # independent steps: vectorised across b
        A, B = _jac3(m, izz, gx, gy, K, b)
        T0 = _first(A, B)
        A, B = _jac3(m, izz, gx, gy, K, b + _U[27])
        T1 = _chain(0.5 * h, T0, A, B)
        A, B = _jac3(m, izz, gx, gy, K, b + _U[54])
        T2 = _chain(0.5 * h, T1, A, B)
        A, B = _jac3(m, izz, gx, gy, K, b + _U[81])
        T3 = _chain(h, T2, A, B)
        FT[b + _U[0]] = 1.0 + rk4_increment(h, T0[0], T1[0], T2[0], T3[0])
        FT[b + _U[1]] = 0.0 + rk4_increment(h, T0[1], T1[1], T2[1], T3[1])
        FT[b + _U[2]] = 0.0 + rk4_increment(h, T0[2], T1[2], T2[2], T3[2])
        FT[b + _U[3]] = 0.0 + rk4_increment(h, T0[3], T1[3], T2[3], T3[3])
        FT[b + _U[4]] = 0.0 + rk4_increment(h, T0[4], T1[4], T2[4], T3[4])
        FT[b + _U[5]] = 0.0 + rk4_increment(h, T0[5], T1[5], T2[5], T3[5])
        FT[b + _U[6]] = 0.0 + rk4_increment(h, T0[9], T1[9], T2[9], T3[9])
        FT[b + _U[7]] = 1.0 + rk4_increment(h, T0[10], T1[10], T2[10], T3[10])
        FT[b + _U[8]] = 0.0 + rk4_increment(h, T0[11], T1[11], T2[11], T3[11])
        FT[b + _U[9]] = 0.0 + rk4_increment(h, T0[12], T1[12], T2[12], T3[12])
        FT[b + _U[10]] = 0.0 + rk4_increment(h, T0[13], T1[13], T2[13], T3[13])
        FT[b + _U[11]] = 0.0 + rk4_increment(h, T0[14], T1[14], T2[14], T3[14])
        FT[b + _U[12]] = 0.0 + rk4_increment(h, T0[18], T1[18], T2[18], T3[18])
        FT[b + _U[13]] = 0.0 + rk4_increment(h, T0[19], T1[19], T2[19], T3[19])
        FT[b + _U[14]] = 1.0 + rk4_increment(h, T0[20], T1[20], T2[20], T3[20])
        FT[b + _U[15]] = 0.0 + rk4_increment(h, T0[21], T1[21], T2[21], T3[21])
        FT[b + _U[16]] = 0.0 + rk4_increment(h, T0[22], T1[22], T2[22], T3[22])
        FT[b + _U[17]] = 0.0 + rk4_increment(h, T0[23], T1[23], T2[23], T3[23])
        FT[b + _U[18]] = 0.0 + rk4_increment(h, T0[27], T1[27], T2[27], T3[27])
        FT[b + _U[19]] = 0.0 + rk4_increment(h, T0[28], T1[28], T2[28], T3[28])
        FT[b + _U[20]] = 0.0 + rk4_increment(h, T0[29], T1[29], T2[29], T3[29])
        FT[b + _U[21]] = 1.0 + rk4_increment(h, T0[30], T1[30], T2[30], T3[30])
        FT[b + _U[22]] = 0.0 + rk4_increment(h, T0[31], T1[31], T2[31], T3[31])
        FT[b + _U[23]] = 0.0 + rk4_increment(h, T0[32], T1[32], T2[32], T3[32])
        FT[b + _U[24]] = 0.0 + rk4_increment(h, T0[36], T1[36], T2[36], T3[36])
        FT[b + _U[25]] = 0.0 + rk4_increment(h, T0[37], T1[37], T2[37], T3[37])
        FT[b + _U[26]] = 0.0 + rk4_increment(h, T0[38], T1[38], T2[38], T3[38])
        FT[b + _U[27]] = 0.0 + rk4_increment(h, T0[39], T1[39], T2[39], T3[39])
        FT[b + _U[28]] = 1.0 + rk4_increment(h, T0[40], T1[40], T2[40], T3[40])
        FT[b + _U[29]] = 0.0 + rk4_increment(h, T0[41], T1[41], T2[41], T3[41])
        FT[b + _U[30]] = 0.0 + rk4_increment(h, T0[45], T1[45], T2[45], T3[45])
        FT[b + _U[31]] = 0.0 + rk4_increment(h, T0[46], T1[46], T2[46], T3[46])
        FT[b + _U[32]] = 0.0 + rk4_increment(h, T0[47], T1[47], T2[47], T3[47])
        FT[b + _U[33]] = 0.0 + rk4_increment(h, T0[48], T1[48], T2[48], T3[48])
        FT[b + _U[34]] = 0.0 + rk4_increment(h, T0[49], T1[49], T2[49], T3[49])
        FT[b + _U[35]] = 1.0 + rk4_increment(h, T0[50], T1[50], T2[50], T3[50])
        FT[b + _U[36]] = rk4_increment(h, T0[6], T1[6], T2[6], T3[6])
        FT[b + _U[37]] = rk4_increment(h, T0[7], T1[7], T2[7], T3[7])
        FT[b + _U[38]] = rk4_increment(h, T0[8], T1[8], T2[8], T3[8])
        FT[b + _U[39]] = rk4_increment(h, T0[15], T1[15], T2[15], T3[15])
        FT[b + _U[40]] = rk4_increment(h, T0[16], T1[16], T2[16], T3[16])
        FT[b + _U[41]] = rk4_increment(h, T0[17], T1[17], T2[17], T3[17])
        FT[b + _U[42]] = rk4_increment(h, T0[24], T1[24], T2[24], T3[24])
        FT[b + _U[43]] = rk4_increment(h, T0[25], T1[25], T2[25], T3[25])
        FT[b + _U[44]] = rk4_increment(h, T0[26], T1[26], T2[26], T3[26])
        FT[b + _U[45]] = rk4_increment(h, T0[33], T1[33], T2[33], T3[33])
        FT[b + _U[46]] = rk4_increment(h, T0[34], T1[34], T2[34], T3[34])
        FT[b + _U[47]] = rk4_increment(h, T0[35], T1[35], T2[35], T3[35])
        FT[b + _U[48]] = rk4_increment(h, T0[42], T1[42], T2[42], T3[42])
        FT[b + _U[49]] = rk4_increment(h, T0[43], T1[43], T2[43], T3[43])
        FT[b + _U[50]] = rk4_increment(h, T0[44], T1[44], T2[44], T3[44])
        FT[b + _U[51]] = rk4_increment(h, T0[51], T1[51], T2[51], T3[51])
        FT[b + _U[52]] = rk4_increment(h, T0[52], T1[52], T2[52], T3[52])
        FT[b + _U[53]] = rk4_increment(h, T0[53], T1[53], T2[53], T3[53])
    for b in range(nb):  # step-innermost to F (S, 6, 6), G (S, 6, 3)
        for r in range(6):
            for cc in range(6):
                F[s0 + b, r, cc] = FT[(6 * r + cc) * BLOCK + b]
            for cc in range(3):
                G[s0 + b, r, cc] = FT[(36 + 3 * r + cc) * BLOCK + b]


@njit(cache=True, nogil=True, error_model="numpy")
def linearise3(P, g, x0, tau_hold, h, p, x, F, G):
    """:func:`~dynshape.analysis._planar_linear.linearise_planar` for a 3-joint chain (the same
    arguments but the scratch, the same numbers as :func:`step3`): block by block, the nominal's
    RK4 steps and their stage values, then the block's F and G. Returns -1 or the first step whose
    result is not finite (its F and G filled, as step3 leaves them)."""
    m = (P[5, 0], P[5, 1], P[5, 2])  # scalars, not loads: the vectorised loop needs no alias check on P
    izz = (P[10, 0], P[10, 1], P[10, 2])
    gx, gy = g[0], g[1]
    K = np.empty(4 * 27 * BLOCK)
    FT = np.empty(54 * BLOCK)
    xs = np.empty((2, 3))
    rate = np.empty((2, 4, 3))
    q = x0[:3].copy()
    v = x0[3:].copy()
    for i in range(3):
        x[0, i] = q[i]
        x[0, 3 + i] = v[i]
    S = F.shape[0]
    for s0 in range(0, S, BLOCK):
        nb = min(BLOCK, S - s0)
        bad = -1
        for b in range(nb):
            s = s0 + b
            u = tau_hold[s // p]
            for i in range(3):
                xs[0, i] = q[i]
                xs[1, i] = v[i]
            for st in range(4):  # step3's stages, without the Jacobians
                acc = _fill(P, g, xs[0], xs[1], u, K[st * 27 * BLOCK:], b)
                for i in range(3):
                    rate[0, st, i] = xs[1, i]
                    rate[1, st, i] = acc[i]
                if st < 3:
                    c = h if st == 2 else 0.5 * h
                    for i in range(3):
                        xs[0, i] = q[i] + c * rate[0, st, i]
                        xs[1, i] = v[i] + c * rate[1, st, i]
            finite = True
            for i in range(3):
                q[i] = q[i] + rk4_increment(h, rate[0, 0, i], rate[0, 1, i], rate[0, 2, i], rate[0, 3, i])
                v[i] = v[i] + rk4_increment(h, rate[1, 0, i], rate[1, 1, i], rate[1, 2, i], rate[1, 3, i])
                finite = finite and np.isfinite(q[i]) and np.isfinite(v[i])
            if not finite:
                bad = s
                nb = b + 1
                break
            if (s + 1) % p == 0:
                k = (s + 1) // p
                for i in range(3):
                    x[k, i] = q[i]
                    x[k, 3 + i] = v[i]
        _jacobians(m, izz, gx, gy, h, K, nb, s0, F, G, FT)
        if bad >= 0:
            return bad
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def linearise3_stepwise(P, g, x0, tau_hold, h, p, x, F, G, S3):
    """The same by :func:`step3`, one step and its Jacobians at a time (the reference of the tests and
    ``benchmarks/planar_linear_split.py``; S3: :func:`~._planar3_linear.scratch3`)."""
    q = x0[:3].copy()
    v = x0[3:].copy()
    for i in range(3):
        x[0, i] = q[i]
        x[0, 3 + i] = v[i]
    for s in range(F.shape[0]):
        if not step3(P, g, q, v, tau_hold[s // p], h, F[s], G[s], S3):
            return s
        if (s + 1) % p == 0:
            k = (s + 1) // p
            for i in range(3):
                x[k, i] = q[i]
                x[k, 3 + i] = v[i]
    return -1


@njit(cache=True, nogil=True, error_model="numpy")
def roll3(P, g, q, v, u, h, xs, rate):
    """:func:`step3` without the Jacobians (q, v (3,) updated in place; scratch xs (2, 3), rate
    (2, 4, 3)): the forward dynamics only, the same numbers, without step3's Jacobian branches.
    Returns whether the new state is finite."""
    for i in range(3):
        xs[0, i] = q[i]
        xs[1, i] = v[i]
    for st in range(4):
        acc = forward3(P, g, xs[0], xs[1], u)[3]
        for i in range(3):
            rate[0, st, i] = xs[1, i]
            rate[1, st, i] = acc[i]
        if st < 3:
            c = h if st == 2 else 0.5 * h
            for i in range(3):
                xs[0, i] = q[i] + c * rate[0, st, i]
                xs[1, i] = v[i] + c * rate[1, st, i]
    finite = True
    for i in range(3):
        q[i] = q[i] + rk4_increment(h, rate[0, 0, i], rate[0, 1, i], rate[0, 2, i], rate[0, 3, i])
        v[i] = v[i] + rk4_increment(h, rate[1, 0, i], rate[1, 1, i], rate[1, 2, i], rate[1, 3, i])
        finite = finite and np.isfinite(q[i]) and np.isfinite(v[i])
    return finite
