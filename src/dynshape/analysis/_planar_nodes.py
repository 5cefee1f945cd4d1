"""The planar hit prediction's per-node terms in one compiled loop (step 4 of
:func:`~dynshape.analysis.hit_prediction.predict_hit_from_nominal`, planar tasks).

For each Gauss-Hermite node j of the timing variable, at the sample k of its crossing: the node's
configuration ``q_nom[k] + s_j m_k`` and velocity, the crossing's first-order sensitivities by the
central differences of :meth:`~dynshape.analysis._crossing.BatView.gradients` (the same step, the
same bat frames of :func:`~dynshape.analysis._crossing._bat`), the remainder's covariance
``Sigma_k - m_k m_k^T`` mapped onto the offset and the bat normal's angle, the node's hit probability
and the normal's angle at the contact. The NumPy form it replaces summed the quadratic forms by
``einsum`` and took the normal CDF from SciPy: the numbers agree to rounding, which the central
differences (step 1e-7 rad) amplify to about 1e-9 relative in the moments
(tests/test_prediction_planar_fast.py).

:func:`flow_gap_planar` is the verdict's check of the linear flow against the real one
(:func:`~dynshape.analysis._prediction_steps.flow_gap`) for an open-loop planar chain: the same
rollouts, bat frames and crossings, the same numbers. :func:`nominal_pass` gives the noise-free
swing's offset, normal distance and its exact gradient in one pass, and :func:`lin_table` the
crossing bounds' table that the node track and the flow check then share
(:meth:`~dynshape.analysis._crossing.BatView.track`'s ``lin``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape import ahead
from dynshape.analysis._crossing import BatView, _bat, _gradient, _writable
from dynshape.analysis._near import _near_crossing
from dynshape.analysis._planar_linear import rollout_planar
from dynshape.analysis._planar_odds import _ndtr

__all__ = ["flow_gap_planar", "lin_table", "node_terms", "nominal_pass"]

Array = NDArray[np.float64]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def _angle(u, nx, ny):
    """The bat normal's signed angle to u (the planar direction error of ``BatView.local``)."""
    return math.atan2(u[0] * ny - u[1] * nx, nx * u[0] + ny * u[1])


@njit(cache=True, nogil=True, error_model="numpy")
def node_terms(P, tip, bases, u, t, q_nom, qd_nom, m, sigma, s, t_pass, offset, balls, ball_velocity,
               step, reach, radius, k_pass, rate_d, var_r, var_ang, cov_ang, p_node, ang_nodes,
               ang_contact):
    """Per node j (J = s.size) of the planar prediction: its crossing sample k_pass (J,) (the first
    sample for a node that does not cross, t_pass NaN), the normal distance's rate rate_d, the
    remainder's variances of the offset (var_r) and the normal's angle (var_ang) and their covariance
    (cov_ang), P(|offset| <= reach) p_node (0 without a crossing), the normal's angle at k_pass
    (ang_nodes) and at the contact (ang_contact); all (J,). Inputs: sample times t (K,), the
    nominal's q_nom, qd_nom (K, n), the flow m (K, 2n), the covariances sigma (K, 2n, 2n), the
    crossing offsets (J,), the ball's centre at every sample balls (K, 2) and its velocity (2,),
    the difference step [rad], reach = w/2 + r and the ball's radius r [m]."""
    K, n = q_nom.shape
    J = s.shape[0]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    q = np.empty(n)
    qd = np.empty(n)
    qs = np.empty(n)
    ga = np.empty(n)
    gd = np.empty(n)
    gang = np.empty(n)
    g = np.empty(n)
    gn = np.empty(n)
    t0 = t[0]
    dt = t[1] - t[0]
    moving = ball_velocity[0] != 0.0 or ball_velocity[1] != 0.0
    for j in range(J):
        crossed = np.isfinite(t_pass[j])
        tp = t_pass[j] if crossed else t0
        k = math.floor((tp - t0) / dt + 1e-9)
        k = min(max(k, 0), K - 1)
        k_pass[j] = k
        bx, by = balls[k, 0], balls[k, 1]
        for i in range(n):
            q[i] = s[j] * m[k, i] + q_nom[k, i]
            qd[i] = qd_nom[k, i] + s[j] * m[k, n + i]
        for i in range(n):  # central differences, as BatView.gradients
            for c in range(n):
                qs[c] = q[c]
            qs[i] = q[i] + step
            ap, dp, nx, ny = _bat(P, tip, bases, bx, by, qs, Org, E)
            pp = _angle(u, nx, ny)
            qs[i] = q[i] - step
            am, dm, nx, ny = _bat(P, tip, bases, bx, by, qs, Org, E)
            pm = _angle(u, nx, ny)
            ga[i] = (ap - am) / (2 * step)
            gd[i] = (dp - dm) / (2 * step)
            gang[i] = (pp - pm) / (2 * step)
        _, _, nx, ny = _bat(P, tip, bases, bx, by, q, Org, E)
        ang = _angle(u, nx, ny)
        ra = 0.0
        rd = 0.0
        rg = 0.0
        for i in range(n):
            ra += ga[i] * qd[i]
            rd += gd[i] * qd[i]
            rg += gang[i] * qd[i]
        if moving:  # the ball's own motion moves the offset and the normal distance too
            total = q[0]
            for i in range(1, n):
                total += q[i]
            c, sn = math.cos(total), math.sin(total)
            fx = c * bases[1, 0] - sn * bases[1, 1]
            fy = sn * bases[1, 0] + c * bases[1, 1]
            ra = ra + (fx * ball_velocity[0] + fy * ball_velocity[1])
            rd = rd + (nx * ball_velocity[0] + ny * ball_velocity[1])
        ratio = ra / rd if abs(rd) > 0 else 0.0
        ratio_ang = rg / rd if abs(rd) > 0 else 0.0
        for i in range(n):
            g[i] = ga[i] - ratio * gd[i]
            gn[i] = gang[i] - ratio_ang * gd[i]
        vr = 0.0
        va = 0.0
        ca = 0.0
        for i in range(n):
            for c in range(n):
                rem = sigma[k, i, c] - m[k, i] * m[k, c]
                vr += g[i] * rem * g[c]
                va += gn[i] * rem * gn[c]
                ca += g[i] * rem * gn[c]
        vr = max(vr, 0.0)
        var_r[j] = vr
        var_ang[j] = max(va, 0.0)
        cov_ang[j] = ca
        rate_d[j] = rd
        sd = math.sqrt(vr)
        if not crossed:
            p_node[j] = 0.0
        elif sd > 0:
            p_node[j] = _ndtr((reach - offset[j]) / sd) - _ndtr((-reach - offset[j]) / sd)
        else:
            p_node[j] = 1.0 if abs(offset[j]) <= reach else 0.0
        ang_nodes[j] = ang
        lead = radius / rd if rd < 0 else 0.0
        back = (t_pass[j] if crossed else t[k]) - t[k] + lead
        ang_contact[j] = ang + rg * back


@njit(cache=True, nogil=True, error_model="numpy")
def flow_gap_planar(P, g, tip, bases, t, state, m, k_star, tau_hold, h, p, balls, nodes, a_lin, d_lin,
                    margin, S, S3):
    """:func:`~dynshape.analysis._prediction_steps.flow_gap` of an open-loop planar chain: the largest
    gap [m] between the crossing offsets of the linear motions state + s m (their offsets a_lin and
    distances d_lin (J, K) at the nodes s = nodes (J,)) and of the plant's RK4 from the linear state 10
    samples before the earlier of its crossing and k_star, to 40 after the later (inf where one does
    not cross). P, g, tip, bases: the chain's table, gravity, tip and bat frames at q = 0; balls (K,
    2) the ball's centre at each sample; tau_hold (K, n), h, p and (S, S3) as in rollout_planar."""
    K = t.shape[0]
    n = state.shape[1] // 2
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    one_a = np.empty((1, K))
    one_d = np.empty((1, K))
    off = np.empty(1)
    tim = np.empty(1)
    x0 = np.empty(2 * n)
    worst = 0.0
    for j in range(nodes.shape[0]):
        for k in range(K):
            one_a[0, k] = a_lin[j, k]
            one_d[0, k] = d_lin[j, k]
        _near_crossing(t, one_a, one_d, margin, off, tim)
        t_lin = tim[0]
        off_lin = off[0]
        if not np.isfinite(t_lin):
            return np.inf
        k_lin = math.floor((t_lin - t[0]) / (t[1] - t[0]))
        k0 = max(0, min(k_lin, k_star) - 10)
        k_end = min(K - 1, max(k_lin, k_star) + 40)
        for i in range(2 * n):
            x0[i] = state[k0, i] + nodes[j] * m[k0, i]
        L = k_end + 1 - k0
        real = np.empty((L, 2 * n))
        rollout_planar(P, g, x0, tau_hold, h, p, k0 * p, k_end * p, real, S, S3)
        ra = np.empty((1, L))
        rd = np.empty((1, L))
        for i in range(L):
            ra[0, i], rd[0, i], _, _ = _bat(P, tip, bases, balls[k0 + i, 0], balls[k0 + i, 1], real[i, :n],
                                            Org, E)
        _near_crossing(t[k0:k_end + 1], ra, rd, margin, off, tim)
        diff = off[0] - off_lin
        gap = math.sqrt(diff * diff)
        worst = max(worst, gap if np.isfinite(gap) else np.inf)
    return worst


@njit(cache=True, nogil=True, error_model="numpy")
def _planar_nominal(P, tip, bases, ball, q_nom, a, d, grad):
    """Along the configurations q_nom (K, n), the ball's centre at ball (K, 2): the offset a (K,), the
    normal distance d (K,) (:func:`~dynshape.analysis._crossing._planar_track`'s, the same numbers)
    and its gradient grad (K, n) (:func:`~dynshape.analysis._crossing._gradient`)."""
    K, n = q_nom.shape
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    for k in range(K):
        a[k], d[k], nx, ny = _bat(P, tip, bases, ball[k, 0], ball[k, 1], q_nom[k], Org, E)
        _gradient(tip, ball[k, 0], ball[k, 1], Org, nx, ny, grad[k])


def lin_table(d: Array, grad: Array, dq: Array) -> Array:
    """(K, 3): the nominal's normal distance d (K,), grad(d) . dq_k and |dq_k|_1 (grad, dq (K, n)), the
    bounds' table of :func:`~dynshape.analysis._crossing._planar_track` (its own sums, in its order)."""
    lin = np.empty((d.shape[0], 3))
    lin[:, 0] = d
    lin[:, 1] = np.sum(grad * dq, axis=1)
    lin[:, 2] = np.sum(np.abs(dq), axis=1)
    return lin


def nominal_pass(view: BatView, q_nom: Array, t: Array | None = None) -> tuple[Array, Array, Array]:
    """A compiled planar view's (offset a, normal distance d) (K,) each of
    :meth:`~dynshape.analysis._crossing.BatView.local` along q_nom (K, n), the ball at the times t
    (K,) [s] (the same numbers), and d's exact gradient (K, n) [m/rad]."""
    ahead.wait_for(ahead.CROSSING)
    K, n = q_nom.shape
    a, d, grad = np.empty(K), np.empty(K), np.empty((K, n))
    chain = view.dyn.planar
    _planar_nominal(chain.table, chain.tip, view.bases, _writable(view.balls((K,), t)),
                    np.ascontiguousarray(q_nom, dtype=float), a, d, grad)
    return a, d, grad
