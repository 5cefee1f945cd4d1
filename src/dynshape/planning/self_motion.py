"""The self-motion manifold at a target, and the descent of the u_max deviation on it.

An arm of n joints with a task of m coordinates has r = n - m redundancy coordinates: the
configurations inside the joint limits whose task point is on a target p_h form an r-dimensional
manifold (the self-motion manifold). Phase 1's ``'manifold'`` method
(:func:`dynshape.planning.phase1.hitting_configurations`) works on it in three steps:

- :func:`sample_self_motion` — scrambled Sobol points in the joint ranges (seeded, reproducible),
  each projected onto p_h inside the limits (:func:`dynshape.planning.ik.project_within_limits`);
- :func:`descend` — from one point, a Levenberg-Marquardt descent of the deviation residual in the
  null-space coordinates ``s`` of the task Jacobian, ``q = project(q0 + Z(q0) s)``, every iterate
  on p_h and inside the limits (a joint on a limit is held there while the step would push it
  out). The residual ``e = B^T u`` is u_max (sign taken toward u_t) in an orthonormal basis B of
  the plane normal to u_t, so ``|e| = sin(deviation)``: m - 1 equations in r unknowns, whose zero
  set is a manifold of dimension r - m + 1 where that is >= 0 (a curve for a 6-joint arm and a 3-D
  direction); the descent converges quadratically onto it, and to a local minimum of the deviation
  where it is empty;
- :func:`cluster` — single-linkage clusters of the converged configurations in joint space
  (:func:`joint_distance`, continuous joints modulo 2 pi).

Joints with infinite limits (continuous joints) are sampled in [-pi, pi) (or a 2 pi window from
their one finite limit); no midpoint of an infinite range is ever used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from dynshape.analysis import axis_angle
from dynshape.dynamics import Dynamics
from dynshape.model import Arm
from dynshape.planning.ik import _bounded_newton

__all__ = [
    "Descent",
    "cluster",
    "continuous_joints",
    "descend",
    "joint_distance",
    "null_space",
    "polish_minimum",
    "sample_self_motion",
    "sampling_box",
]

Array = NDArray[np.float64]
#: Finite-difference step of the residual's derivative along the null space, in [rad].
_FD_STEP = 1e-7
#: Largest joint change of one descent step, in [rad].
_TRUST = 0.3
#: Damping of the descent past which no step improves: a local minimum.
_MAX_DAMPING = 1e6
#: Relative decrease of the residual in one step below which Gauss-Newton hands over to the polish.
_STALL = 1e-2


def continuous_joints(arm: Arm) -> NDArray[np.bool_]:
    """(n,) true for joints without limits: an infinite limit, or the arm's ``continuous`` flags."""
    out = ~(np.isfinite(arm.lower_limits) & np.isfinite(arm.upper_limits))
    flags = getattr(arm, "continuous", None)
    if flags is not None:
        f = np.asarray(flags)
        if f.dtype == bool and f.shape == (arm.n,):
            out |= f
    return out


def sampling_box(arm: Arm) -> tuple[Array, Array]:
    """(lower (n,), upper (n,)) [rad]: the joint limits, a 2 pi window where a limit is infinite."""
    lo, hi = arm.lower_limits.copy(), arm.upper_limits.copy()
    both = ~np.isfinite(lo) & ~np.isfinite(hi)
    lo[both], hi[both] = -np.pi, np.pi
    only_lo = np.isfinite(lo) & ~np.isfinite(hi)
    hi[only_lo] = lo[only_lo] + 2.0 * np.pi
    only_hi = ~np.isfinite(lo) & np.isfinite(hi)
    lo[only_hi] = hi[only_hi] - 2.0 * np.pi
    return lo, hi


def joint_distance(a: Array, b: Array, continuous: NDArray[np.bool_]) -> Array:
    """Euclidean joint-space distance [rad] between ``a`` (..., n) and ``b`` (..., n).

    Differences of ``continuous`` joints (n,) are taken modulo 2 pi (into [-pi, pi)).
    """
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = np.where(continuous, (d + np.pi) % (2.0 * np.pi) - np.pi, d)
    return np.linalg.norm(d, axis=-1)


def null_space(jac: Array) -> Array:
    """Orthonormal basis (n, n - m) of the null space of a task Jacobian ``jac`` (m, n).

    The right singular vectors past the first m; near a singularity the basis keeps n - m columns
    (the singular direction is then not in it).
    """
    m = jac.shape[0]
    _, _, vt = np.linalg.svd(jac)
    return vt[m:].T.copy()


def sample_self_motion(
    arm: Arm, dyn: Dynamics, target: Array, count: int, seed: int | np.random.Generator,
    *, tol: float = 1e-12,
) -> Array:
    """Configurations (K, n) [rad] on ``target`` (m,) [m] within the limits, K <= ``count``.

    ``count`` scrambled Sobol points in :func:`sampling_box` (the scramble drawn from ``seed``),
    each projected onto the target; the points that do not converge are dropped.
    """
    lo, hi = sampling_box(arm)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    from scipy.stats import qmc  # here: scipy.stats takes about 0.5 s to import, and few runs seed this way

    sobol = qmc.Sobol(d=arm.n, scramble=True, seed=rng)
    pts = qmc.scale(sobol.random(int(count)), lo, hi) if np.any(hi > lo) else np.tile(lo, (count, 1))
    q, ok = _bounded_newton(dyn, pts, target, arm.lower_limits, arm.upper_limits, tol=tol,
                            max_iterations=60)
    return q[ok]


class Deviation:
    """The deviation of u_max from ``u_t`` and its residual ``e = B^T u`` (m - 1), counting calls."""

    def __init__(self, dyn: Dynamics, u_t: Array) -> None:
        self.dyn, self.u_t, self.count = dyn, u_t, 0
        # orthonormal basis of the plane normal to u_t: the last m - 1 left singular vectors
        full, _, _ = np.linalg.svd(u_t[:, None])
        self.basis = full[:, 1:]

    def __call__(self, q: Array) -> tuple[Array, Array, Array]:
        """(residual (K, m - 1), deviation (K,) [rad], u_max (K, m)) at configurations (K, n)."""
        self.count += q.shape[0]
        u, _ = self.dyn.u_max(q)
        u = np.reshape(u, (q.shape[0], -1))
        sign = np.where(u @ self.u_t < 0.0, -1.0, 1.0)
        return (sign[:, None] * u) @ self.basis, np.atleast_1d(axis_angle(u, self.u_t)), u


@dataclass(frozen=True)
class Descent:
    """One descent on the manifold: its iterates, first to last (each on the target).

    ``q`` (H, n) [rad], ``deviation`` (H,) [rad], ``u_max`` (H, m); ``minimum`` whether it stopped
    at a point where no step lowers the deviation any further (rather than at the iteration cap).
    """

    q: Array
    deviation: Array
    u_max: Array
    minimum: bool


def descend(
    arm: Arm, dyn: Dynamics, dev: Deviation, q0: Array, target: Array, *, tol: float,
    max_iterations: int = 30, polish: bool = True,
) -> Descent:
    """Levenberg-Marquardt descent of the residual on the self-motion manifold from ``q0`` (n,).

    Stops when ``sin(deviation) < tol`` (well below the paper's eps; ``minimum`` true). Where the
    residual stops falling above zero (no damped step lowers it by a relative 1e-2), the minimum
    is not a zero and Gauss-Newton would creep: with ``polish`` :func:`polish_minimum` finishes it,
    else the descent ends there with ``minimum`` false. See the module docs.
    """
    lo, hi = arm.lower_limits, arm.upper_limits
    m = arm.m
    e, d, u = dev(q0[None, :])
    q, e, d, u = q0.copy(), e[0], float(d[0]), u[0]
    qs, ds, us = [q.copy()], [d], [u.copy()]
    lam, minimum = 1e-6, False
    if m == 1:
        return Descent(np.array(qs), np.array(ds), np.array(us), True)
    for _ in range(max_iterations):
        norm = float(np.linalg.norm(e))
        if norm < tol:
            minimum = True
            break
        z = null_space(dyn.jacobian(q))
        if z.shape[1] == 0:
            minimum = True
            break
        e_fd, _, _ = dev(q[None, :] + _FD_STEP * z.T)
        grad = (e_fd - e).T / _FD_STEP  # (m - 1, r): de/ds
        at_lo, at_hi = q <= lo, q >= hi
        improved = False
        while lam < _MAX_DAMPING:
            step = _lm_step(grad, e, z, at_lo, at_hi, lam)
            big = np.max(np.abs(step), initial=0.0)
            if big < 1e-14:
                break
            if big > _TRUST:
                step *= _TRUST / big
            qt, ok = _bounded_newton(dyn, (q + step)[None, :], target, lo, hi, tol=1e-13,
                                     max_iterations=30)
            if ok[0]:
                et, dt, ut = dev(qt)
                if np.linalg.norm(et[0]) < norm:
                    q, e, d, u = qt[0], et[0], float(dt[0]), ut[0]
                    qs.append(q.copy())
                    ds.append(d)
                    us.append(u.copy())
                    lam = max(lam / 10.0, 1e-12)
                    improved = True
                    break
            lam *= 10.0
        if not improved or norm - float(np.linalg.norm(e)) < _STALL * norm:
            break
    if polish and np.linalg.norm(e) >= tol:  # a minimum above zero: Gauss-Newton creeps
        return polish_minimum(arm, dyn, dev, Descent(np.array(qs), np.array(ds), np.array(us), False),
                              target)
    return Descent(np.array(qs), np.array(ds), np.array(us), minimum)


def polish_minimum(arm: Arm, dyn: Dynamics, dev: Deviation, run: Descent, target: Array,
                   *, restarts: int = 2) -> Descent:
    """``run`` continued by BFGS on sin^2(deviation) in the chart ``q = project(q + Z(q) s)`` at its
    last point, to a local minimum above zero (``minimum`` true when BFGS converged); BFGS restarts
    in a fresh chart at its end up to ``restarts`` times while that lowers the deviation (a minimum
    at a kink of u_max, where one run stops early on rounding noise)."""
    for _ in range(1 + restarts):
        start = float(run.deviation[-1])
        run = _polish_once(arm, dyn, dev, run, target)
        if not run.deviation[-1] < start:
            break
    return run


def _polish_once(arm: Arm, dyn: Dynamics, dev: Deviation, run: Descent, target: Array) -> Descent:
    """One BFGS run of :func:`polish_minimum` in the chart at ``run``'s last point."""
    lo, hi = arm.lower_limits, arm.upper_limits
    q0 = run.q[-1]
    z = null_space(dyn.jacobian(q0))

    def chart(s: Array) -> Array | None:
        qt, ok = _bounded_newton(dyn, (q0 + z @ s)[None, :], target, lo, hi, tol=1e-13,
                                 max_iterations=30)
        return qt[0] if ok[0] else None

    def f(s: Array) -> float:
        qt = chart(s)
        if qt is None:
            return 4.0
        e, _, _ = dev(qt[None, :])
        return float(e[0] @ e[0])

    start = float(np.sin(run.deviation[-1]) ** 2)
    res = minimize(f, np.zeros(z.shape[1]), method="BFGS",
                   options={"gtol": 1e-9 * max(start, 1e-12), "maxiter": 30, "eps": 1e-8})
    qt = chart(res.x)
    if qt is None or res.fun >= start:
        return Descent(run.q, run.deviation, run.u_max, bool(res.success))
    _, d, u = dev(qt[None, :])
    return Descent(np.vstack([run.q, qt]), np.append(run.deviation, d[0]), np.vstack([run.u_max, u]),
                   bool(res.success))


def _lm_step(grad: Array, e: Array, z: Array, at_lo: NDArray[np.bool_], at_hi: NDArray[np.bool_],
             lam: float) -> Array:
    """The damped Gauss-Newton step dq (n,) in the null space, holding joints pushed past a limit.

    Held joints restrict the null-space coordinates to ``C = null(Z[held])``, a subspace on which
    the residual's derivative is ``grad @ C`` (no new evaluations).
    """
    held = np.zeros(z.shape[0], dtype=bool)
    c = np.eye(z.shape[1])
    for _ in range(z.shape[0]):
        g = grad @ c
        ds = -np.linalg.solve(g.T @ g + lam * np.eye(g.shape[1]), g.T @ e)
        dq = z @ (c @ ds)
        push = ~held & ((at_lo & (dq < 0)) | (at_hi & (dq > 0)))
        if not np.any(push):
            return dq
        held |= push
        c = null_space(z[held])
        if c.shape[1] == 0:
            return np.zeros(z.shape[0])
    return np.zeros(z.shape[0])


def cluster(q: Array, radius: float, continuous: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Single-linkage cluster labels (K,) of configurations ``q`` (K, n), 0, 1, ... in first-seen order.

    Two configurations closer than ``radius`` [rad] (:func:`joint_distance`) share a cluster, and so
    does every chain of such pairs.
    """
    k = q.shape[0]
    labels = np.full(k, -1, dtype=np.int64)
    dist = joint_distance(q[:, None, :], q[None, :, :], continuous) if k else np.zeros((0, 0))
    nxt = 0
    for i in range(k):
        if labels[i] >= 0:
            continue
        stack, labels[i] = [i], nxt
        while stack:
            j = stack.pop()
            for t in np.flatnonzero((dist[j] < radius) & (labels < 0)):
                labels[t] = nxt
                stack.append(int(t))
        nxt += 1
    return labels
