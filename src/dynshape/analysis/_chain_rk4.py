"""The plant's RK4 step and its Jacobians on a general serial chain, compiled (the general path of
:mod:`dynshape.analysis.covariance` for arms the chain kernel runs: :mod:`dynshape.dynamics.chain_eval`).

What :func:`~dynshape.analysis._rk4.rk4_sweep` and :func:`~dynshape.analysis._rk4._rk4_jacobians` do
with Pinocchio's ``computeABADerivatives`` at every RK4 stage in a Python loop, in one compiled loop:
the same RK4 stages in the same order, the forward dynamics by M qdd = tau - b (M by composite rigid
bodies with the armature on its diagonal, b the RNEA bias, Cholesky), and the derivatives
d qdd/dq = -M^-1 dRNEA/dq, d qdd/dqd = -M^-1 dRNEA/dqd, d qdd/dtau = M^-1 from a closed form of the
RNEA's derivatives in the world frame (below). Pinocchio's ABA reaches the same numbers by other
sums: they agree to rounding (about 1e-13 relative, tested), not bit for bit.

**The derivatives** (spatial vectors at the world origin, Featherstone's conventions: motion (w, v),
force (n, f), ``x`` the motion and ``x*`` the force cross product). Joint k's world twist S_k moves with
the bodies before it: dS_k/dq_j = S_j x S_k for j < k. With V_i, A_i the velocity and acceleration of
body i (A_0 = -gravity), I_i its world inertia, h_i = I_i V_i, f_i = I_i A_i + V_i x* h_i and
F_i = sum_{l>=i} f_l (tau_i = S_i . F_i), turning joint j moves everything after it rigidly except the
parts of V and A that joint j's own motion carries: for l >= j, dV_l/dq_j = S_j x V_l - c_j and
dA_l/dq_j = S_j x A_l - alpha_j - c_j x V_l with c_j = S_j x V_j, alpha_j = S_j x A_j - c_j x V_j.
With the linear map B_l(c) = I_l (c x V_l) + c x* h_l + V_l x* (I_l c) and the composites
Ic_i = sum_{l>=i} I_l, Bc_i = sum_{l>=i} B_l this gives (the S_j x* F terms cancel against dS_i/dq_j)

    dtau_i/dq_j  = -S_i . (Ic_i alpha_j + Bc_i c_j)            (j <= i)
                 =  S_i . (S_j x* F_j - Ic_j alpha_j - Bc_j c_j) (j > i)
    dtau_i/dqd_j =  S_i . (Bc_k S_j - 2 Ic_k c_j),  k = max(i, j)

(dV_l/dqd_j = S_j, dA_l/dqd_j = S_j x V_l - 2 c_j). Joint friction tau_f(qd) is added to the torque
at every stage, and M^-1 dtau_f/dqd to d qdd/dqd, as the NumPy path does.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain import chain_parameters
from dynshape.dynamics.chain_eval import chain_pose, chain_table
from dynshape.dynamics.lane_math import chol, chol_subst
from dynshape.errors import ModelError
from dynshape.model import Arm

__all__ = ["chain_linearise", "chain_rollout", "chain_stage", "friction_rows", "table_of"]

_TABLES: weakref.WeakKeyDictionary[Arm, np.ndarray | None] = weakref.WeakKeyDictionary()


def table_of(arm: Arm) -> np.ndarray | None:
    """The chain kernel's table of ``arm`` (read-only, cached per arm), or ``None`` where the kernel
    does not run it (not a serial chain of revolute and prismatic joints): then Pinocchio's path."""
    if arm not in _TABLES:
        try:
            table = chain_table(chain_parameters(arm), list(arm.task_axes))
            table.flags.writeable = False
        except ModelError:
            table = None
        _TABLES[arm] = table
    return _TABLES[arm]

_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}
#: The small helpers, inlined by LLVM (no reference counting of their array arguments per call).
_INL = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False, "forceinline": True}


def friction_rows(friction: tuple | None, n: int) -> np.ndarray:
    """The joint friction (damping, Coulomb level, velocity scale) as the kernels take it, (3, n);
    (0, n) without any (:func:`~dynshape.analysis._rk4._friction`'s ``None``)."""
    if friction is None:
        return np.empty((0, n))
    rows = [np.broadcast_to(np.asarray(f, dtype=float), (n,)) for f in friction]
    return np.ascontiguousarray(np.stack(rows))


@njit(**_OPT)
def _scratch(n):
    """The scratch of :func:`chain_stage` for n joints."""
    return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty(3), np.empty((3, 3)),
            np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6, 6)), np.empty((n, 6, 6)),
            np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)),
            np.empty((n, 6)), np.empty((n, 6)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)),
            np.empty(n), np.empty((4, 6)), np.empty((3, 3)))


@njit(**_INL)
def _crm(a, b, out):
    """out = a x b (motion vectors)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    out[3] = a[1] * b[5] - a[2] * b[4] + a[4] * b[2] - a[5] * b[1]
    out[4] = a[2] * b[3] - a[0] * b[5] + a[5] * b[0] - a[3] * b[2]
    out[5] = a[0] * b[4] - a[1] * b[3] + a[3] * b[1] - a[4] * b[0]


@njit(**_INL)
def _crf_add(a, f, out):
    """out += a x* f (a motion, f a force)."""
    out[0] += a[1] * f[2] - a[2] * f[1] + a[4] * f[5] - a[5] * f[4]
    out[1] += a[2] * f[0] - a[0] * f[2] + a[5] * f[3] - a[3] * f[5]
    out[2] += a[0] * f[1] - a[1] * f[0] + a[3] * f[4] - a[4] * f[3]
    out[3] += a[1] * f[5] - a[2] * f[4]
    out[4] += a[2] * f[3] - a[0] * f[5]
    out[5] += a[0] * f[4] - a[1] * f[3]


@njit(**_INL)
def _mv(A, x, out):
    """out = A x (6 x 6 times 6)."""
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += A[r, c] * x[c]
        out[r] = s


@njit(**_INL)
def _world_inertia(T, i, R, o, I6, c, RI):
    """Body i's spatial inertia (6, 6) about the world origin in world axes (Featherstone's
    [[I_c + m [c][c]^T, m [c]], [m [c]^T, m 1]])."""
    m = T[i, 16]
    for r in range(3):
        c[r] = o[i, r] + R[i, r, 0] * T[i, 17] + R[i, r, 1] * T[i, 18] + R[i, r, 2] * T[i, 19]
    for r in range(3):
        for k in range(3):
            RI[r, k] = R[i, r, 0] * T[i, 20 + k] + R[i, r, 1] * T[i, 23 + k] + R[i, r, 2] * T[i, 26 + k]
    cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
    for r in range(3):
        for k in range(3):
            s = RI[r, 0] * R[i, k, 0] + RI[r, 1] * R[i, k, 1] + RI[r, 2] * R[i, k, 2]
            s -= m * c[r] * c[k]
            if r == k:
                s += m * cc
            I6[r, k] = s
            I6[3 + r, 3 + k] = m if r == k else 0.0
    # m [c] (upper right) and its transpose -m [c] (lower left)
    I6[0, 3], I6[0, 4], I6[0, 5] = 0.0, -m * c[2], m * c[1]
    I6[1, 3], I6[1, 4], I6[1, 5] = m * c[2], 0.0, -m * c[0]
    I6[2, 3], I6[2, 4], I6[2, 5] = -m * c[1], m * c[0], 0.0
    for r in range(3):
        for k in range(3):
            I6[3 + r, k] = I6[k, 3 + r]


@njit(**_INL)
def _coriolis(I6, V, H, B):
    """B (6, 6): the linear map c -> I (c x V) + c x* H + V x* (I c) (module docs), as X + X^T + [H]
    with X = (V x*) I (I is symmetric and (V x*)^T = -(V x)) and [H] c = c x* H."""
    w0, w1, w2, v0, v1, v2 = V[0], V[1], V[2], V[3], V[4], V[5]
    for k in range(6):  # X = (V x*) I into B, column by column
        t0, t1, t2, b0, b1, b2 = I6[0, k], I6[1, k], I6[2, k], I6[3, k], I6[4, k], I6[5, k]
        B[0, k] = w1 * t2 - w2 * t1 + v1 * b2 - v2 * b1
        B[1, k] = w2 * t0 - w0 * t2 + v2 * b0 - v0 * b2
        B[2, k] = w0 * t1 - w1 * t0 + v0 * b1 - v1 * b0
        B[3, k] = w1 * b2 - w2 * b1
        B[4, k] = w2 * b0 - w0 * b2
        B[5, k] = w0 * b1 - w1 * b0
    for r in range(6):
        for k in range(r + 1):
            x = B[r, k] + B[k, r]
            B[r, k] = x
            B[k, r] = x
    n0, n1, n2, f0, f1, f2 = H[0], H[1], H[2], H[3], H[4], H[5]
    # [H] = [[-[n]x, -[f]x], [-[f]x, 0]]
    B[0, 1] += n2
    B[0, 2] -= n1
    B[1, 0] -= n2
    B[1, 2] += n0
    B[2, 0] += n1
    B[2, 1] -= n0
    for r3 in (0, 3):
        c3 = 3 - r3
        B[r3 + 0, c3 + 1] += f2
        B[r3 + 0, c3 + 2] -= f1
        B[r3 + 1, c3 + 0] -= f2
        B[r3 + 1, c3 + 2] += f0
        B[r3 + 2, c3 + 0] += f1
        B[r3 + 2, c3 + 1] -= f0


@njit(**_INL)  # inlined into _sweep: a call per stage cost as much as a fifth of the stage
def chain_stage(T, q, v, tau, want, W, ddq, Dq, Dv, Mi):
    """Forward dynamics qdd (n,) at (q, v) under the total torque ``tau`` (friction included) into
    ``ddq``; with ``want`` also d qdd/dq, d qdd/dqd (friction's slope not included) and M^-1 into
    Dq, Dv, Mi (n, n) each (module docs). W: the scratch of :func:`_scratch`."""
    R, o, z, p, Rt, S, V, AB, Iw, Ic, Bc, H, Fa, Cj, Al, rI, rB, M, dtq, dtv, tmp, six, R3 = W
    y, zv, w1, w2 = six[0], six[1], six[2], six[3]
    n = q.size
    chain_pose(T, q, p, Rt, R, o, z)
    for i in range(n):
        zi0, zi1, zi2 = z[i, 0], z[i, 1], z[i, 2]
        if T[i, 0] == 0.0:  # revolute: (z, o x z)
            S[i, 0], S[i, 1], S[i, 2] = zi0, zi1, zi2
            S[i, 3] = o[i, 1] * zi2 - o[i, 2] * zi1
            S[i, 4] = o[i, 2] * zi0 - o[i, 0] * zi2
            S[i, 5] = o[i, 0] * zi1 - o[i, 1] * zi0
        else:
            S[i, 0], S[i, 1], S[i, 2] = 0.0, 0.0, 0.0
            S[i, 3], S[i, 4], S[i, 5] = zi0, zi1, zi2
        for r in range(6):
            V[i, r] = (V[i - 1, r] if i > 0 else 0.0) + S[i, r] * v[i]
        _crm(S[i], V[i], Cj[i])  # c_i = S_i x V_i
        for r in range(6):
            if i > 0:
                prev = AB[i - 1, r]
            else:
                prev = 0.0 if r < 3 else -T[n, r - 3]
            AB[i, r] = prev - Cj[i, r] * v[i]  # + (V_i x S_i) qd_i: the bias acceleration
        _world_inertia(T, i, R, o, Iw[i], w1, R3)
        _mv(Iw[i], V[i], H[i])
    for i in range(n - 1, -1, -1):  # the composites, the bias forces and M
        for r in range(6):
            for c in range(6):
                Ic[i, r, c] = Iw[i, r, c] + (Ic[i + 1, r, c] if i + 1 < n else 0.0)
        _mv(Iw[i], AB[i], Fa[i])
        _crf_add(V[i], H[i], Fa[i])
        if i + 1 < n:
            for r in range(6):
                Fa[i, r] += Fa[i + 1, r]
        _mv(Ic[i], S[i], rI[i])
    for i in range(n):
        b = 0.0
        for r in range(6):
            b += S[i, r] * Fa[i, r]
        ddq[i] = tau[i] - b
        for j in range(i + 1):
            mij = 0.0
            for r in range(6):
                mij += rI[i, r] * S[j, r]
            M[i, j] = mij
            M[j, i] = mij
        M[i, i] += T[i, 29]
    chol(M)
    chol_subst(M, ddq)
    if not want:
        return
    for j in range(n):  # M^-1 by columns (chol_subst of the unit vector e_j, its leading zeros skipped:
        for i in range(n):  # the same numbers, they stay +0)
            tmp[i] = 1.0 if i == j else 0.0
        for i in range(j, n):
            t = tmp[i]
            for k in range(j, i):
                t -= M[i, k] * tmp[k]
            tmp[i] = t / M[i, i]
        for i in range(n - 1, -1, -1):
            t = tmp[i]
            for k in range(i + 1, n):
                t -= M[k, i] * tmp[k]
            tmp[i] = t / M[i, i]
        for i in range(n):
            Mi[i, j] = tmp[i]
    for r in range(6):
        w1[r] = 0.0
    for i in range(n):  # A_i (in AB) with qdd, alpha_i
        for r in range(6):
            w1[r] += S[i, r] * ddq[i]
            AB[i, r] += w1[r]
        _crm(S[i], AB[i], Al[i])
        _crm(Cj[i], V[i], w2)
        for r in range(6):
            Al[i, r] -= w2[r]
    for i in range(n - 1, -1, -1):  # F_i, Bc_i and rB_i = Bc_i^T S_i
        _mv(Iw[i], AB[i], Fa[i])
        _crf_add(V[i], H[i], Fa[i])
        if i + 1 < n:
            for r in range(6):
                Fa[i, r] += Fa[i + 1, r]
        _coriolis(Iw[i], V[i], H[i], Bc[i])
        if i + 1 < n:
            for r in range(6):
                for c in range(6):
                    Bc[i, r, c] += Bc[i + 1, r, c]
        for c in range(6):
            s = 0.0
            for r in range(6):
                s += Bc[i, r, c] * S[i, r]
            rB[i, c] = s
    for j in range(n):
        for r in range(6):  # y_j = S_j x* F_j - Ic_j alpha_j - Bc_j c_j; zv_j = Bc_j S_j - 2 Ic_j c_j
            y[r] = 0.0
        _crf_add(S[j], Fa[j], y)
        _mv(Ic[j], Al[j], w1)
        _mv(Bc[j], Cj[j], w2)
        for r in range(6):
            y[r] -= w1[r] + w2[r]
        _mv(Bc[j], S[j], zv)
        _mv(Ic[j], Cj[j], w1)
        for r in range(6):
            zv[r] -= 2.0 * w1[r]
        for i in range(n):
            sq = 0.0
            sv = 0.0
            if j <= i:
                for r in range(6):
                    sq -= rI[i, r] * Al[j, r] + rB[i, r] * Cj[j, r]
                    sv += rB[i, r] * S[j, r] - 2.0 * rI[i, r] * Cj[j, r]
            else:
                for r in range(6):
                    sq += S[i, r] * y[r]
                    sv += S[i, r] * zv[r]
            dtq[i, j] = sq
            dtv[i, j] = sv
    for i in range(n):  # Dq = -M^-1 dtau/dq, Dv = -M^-1 dtau/dqd (axpy form: the same sums)
        for j in range(n):
            Dq[i, j] = 0.0
            Dv[i, j] = 0.0
        for k in range(n):
            mik = Mi[i, k]
            for j in range(n):
                Dq[i, j] -= mik * dtq[k, j]
                Dv[i, j] -= mik * dtv[k, j]


@njit(**_INL)
def _torque(u, vs, fr, out):
    """out = u + tau_f(vs) (:func:`~dynshape.model.friction.joint_friction_torque`), or u."""
    for i in range(u.size):
        out[i] = u[i]
        if fr.shape[0] > 0:
            out[i] += -fr[0, i] * vs[i] - fr[1, i] * math.tanh(vs[i] / fr[2, i])


@njit(**_OPT)
def _sweep(T, fr, x0, tau, h, p, s0, s1, out, F, G):
    """Steps s0 .. s1 - 1 of the plant's RK4 (:func:`~dynshape.analysis._rk4.rk4_sweep`'s stages and
    order) from x0 (2n,); the state after every p-th step into ``out[(s + 1) // p - s0 // p]``; with F
    (S, 2n, 2n) and G (S, 2n, n) not empty also step s's Jacobians (``_rk4_jacobians``' chaining) into
    F[s], G[s]. Returns the first step whose state is not finite, or -1."""
    n = x0.size // 2
    want = F.shape[0] > 0
    W = _scratch(n)
    q, v = x0[:n].copy(), x0[n:].copy()
    qs, vs, us, a = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    vel, acc = np.empty((4, n)), np.empty((4, n))
    Dq, Dv, Mi = np.empty((4, n, n)), np.empty((4, n, n)), np.empty((4, n, n))
    kx, ku = np.empty((4, 2 * n, 2 * n)), np.empty((4, 2 * n, n))
    X, U = np.empty((2 * n, 2 * n)), np.empty((2 * n, n))
    half, sixth = 0.5 * h, h / 6.0
    first = s0 // p
    for s in range(s0, s1):
        u = tau[s // p]
        for i in range(n):
            qs[i], vs[i] = q[i], v[i]
        for stage in range(4):
            _torque(u, vs, fr, us)
            chain_stage(T, qs, vs, us, want, W, a, Dq[stage], Dv[stage], Mi[stage])
            if want and fr.shape[0] > 0:  # d qdd/d qd += M^-1 d tau_f / d qd
                for j in range(n):
                    t = math.tanh(vs[j] / fr[2, j])
                    slope = -fr[0, j] - fr[1, j] / fr[2, j] * (1.0 - t * t)
                    for i in range(n):
                        Dv[stage, i, j] += Mi[stage, i, j] * slope
            for i in range(n):
                vel[stage, i] = vs[i]
                acc[stage, i] = a[i]
            if stage < 3:
                c = h if stage == 2 else half
                for i in range(n):
                    qs[i] = q[i] + c * vel[stage, i]
                    vs[i] = v[i] + c * a[i]
        finite = True
        for i in range(n):
            q[i] = q[i] + sixth * (vel[0, i] + 2.0 * vel[1, i] + 2.0 * vel[2, i] + vel[3, i])
            v[i] = v[i] + sixth * (acc[0, i] + 2.0 * acc[1, i] + 2.0 * acc[2, i] + acc[3, i])
            finite = finite and math.isfinite(q[i]) and math.isfinite(v[i])
        if want:
            _chain_jacobians(Dq, Dv, Mi, h, kx, ku, X, U, F[s], G[s])
        if (s + 1) % p == 0:
            row = out[(s + 1) // p - first]
            for i in range(n):
                row[i] = q[i]
                row[n + i] = v[i]
        if not finite:
            return s
    return -1


@njit(**_OPT)
def _chain_jacobians(Dq, Dv, Mi, h, kx, ku, X, U, F, G):
    """F (2n, 2n) and G (2n, n) of one RK4 step from its stages' derivatives (4, n, n) each, chained as
    :func:`~dynshape.analysis._rk4._rk4_jacobians` does: k_x^s = A_s (1 + c_s k_x^{s-1}),
    k_u^s = A_s (c_s k_u^{s-1}) + B_s with A_s = [[0, 1], [Dq_s, Dv_s]] and B_s = [[0], [M_s^-1]]."""
    n = Dq.shape[1]
    m = 2 * n
    for r in range(n):  # the first stage at X = 1, U = 0: k_x^0 = A_0, k_u^0 = B_0 (the same numbers as the
        for c in range(m):  # products below, whose other terms are exact zeros)
            kx[0, r, c] = 1.0 if c == n + r else 0.0
            kx[0, n + r, c] = Dq[0, r, c] if c < n else Dv[0, r, c - n]
        for c in range(n):
            ku[0, r, c] = 0.0
            ku[0, n + r, c] = Mi[0, r, c]
    for stage in range(1, 4):
        c_s = h if stage == 3 else 0.5 * h
        for r in range(m):
            for c in range(m):
                X[r, c] = (1.0 if r == c else 0.0) + c_s * kx[stage - 1, r, c]
            for c in range(n):
                U[r, c] = c_s * ku[stage - 1, r, c]
        for r in range(n):  # top: X's lower half; bottom: Dq X_top + Dv X_bottom
            for c in range(m):
                kx[stage, r, c] = X[n + r, c]
            for c in range(n):
                ku[stage, r, c] = U[n + r, c]
        for r in range(n):  # row by row in axpy form (vectorised over the columns; the same sums)
            for c in range(m):
                kx[stage, n + r, c] = 0.0
            for c in range(n):
                ku[stage, n + r, c] = 0.0
            for k in range(n):
                a, b = Dq[stage, r, k], Dv[stage, r, k]
                for c in range(m):
                    kx[stage, n + r, c] += a * X[k, c] + b * X[n + k, c]
                for c in range(n):
                    ku[stage, n + r, c] += a * U[k, c] + b * U[n + k, c]
            for c in range(n):
                ku[stage, n + r, c] += Mi[stage, r, c]
    sixth = h / 6.0
    for r in range(m):
        for c in range(m):
            F[r, c] = (1.0 if r == c else 0.0) + sixth * (kx[0, r, c] + 2.0 * kx[1, r, c] + 2.0 * kx[2, r, c]
                                                          + kx[3, r, c])
        for c in range(n):
            G[r, c] = sixth * (ku[0, r, c] + 2.0 * ku[1, r, c] + 2.0 * ku[2, r, c] + ku[3, r, c])


def chain_linearise(T: np.ndarray, friction: tuple | None, x0: np.ndarray, tau: np.ndarray, h: float, p: int,
                    x: np.ndarray, F: np.ndarray, G: np.ndarray) -> int:
    """The noise-free rollout x (K, 2n) of every p-th state from x0 and the S steps' F (S, 2n, 2n) and G
    (S, 2n, n), S = F.shape[0] (:func:`~dynshape.analysis.covariance.linearise_steps`' general path);
    the first step whose state is not finite, or -1."""
    x[0] = x0
    return int(_sweep(T, friction_rows(friction, x0.size // 2), np.ascontiguousarray(x0, dtype=float),
                      np.ascontiguousarray(tau, dtype=float), float(h), int(p), 0, F.shape[0], x, F, G))


def chain_rollout(T: np.ndarray, friction: tuple | None, x0: np.ndarray, tau: np.ndarray, h: float, p: int,
                  s0: int, s1: int, out: np.ndarray) -> None:
    """:func:`~dynshape.analysis._rk4.rk4_rollout` compiled: steps s0 .. s1 - 1 from x0, out[0] = x0,
    the rest NaN after a divergence."""
    n = x0.size // 2
    out[0] = x0
    bad = _sweep(T, friction_rows(friction, n), np.ascontiguousarray(x0, dtype=float),
                 np.ascontiguousarray(tau, dtype=float), float(h), int(p), int(s0), int(s1), out,
                 np.empty((0, 2 * n, 2 * n)), np.empty((0, 2 * n, n)))
    if bad >= 0:  # diverged: the rest is not a state
        out[(bad + 1) // p - s0 // p + ((bad + 1) % p == 0):] = np.nan
