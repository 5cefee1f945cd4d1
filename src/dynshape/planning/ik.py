"""Configurations that put the task point on a target, one redundancy parameter at a time.

Phase 1 searches over the arm's redundancy without moving the task point. It sees that
redundancy through a :class:`TargetIK`: a map from a scalar **redundancy parameter** ``r`` (here
the angle of one free joint, theta_1 in the paper) and a **branch** index (e.g. elbow up or down
of the remaining chain) to a configuration on the target.

Extension contract
------------------
A subclass sets ``bounds`` (lo, hi), the range of ``r`` in [rad], and ``n_branches``, and
implements ``_solve(r, branch, near)`` returning a configuration (n,) in [rad] whose task point
is on the target, or an all-NaN vector when the target is out of reach at ``r`` on that branch
(not an error: the searches skip such values). ``near`` (n,) or ``None`` is a configuration the
answer should stay close to (the previous step of a search), which keeps numerical solvers on
one solution family. Arms with more redundancy are searched over their whole self-motion by
phase 1's ``'manifold'`` method (:mod:`dynshape.planning.self_motion`), which needs no
:class:`TargetIK`, only :func:`project_within_limits`.

Joint limits
------------
:class:`NumericalIK` and :func:`project_within_limits` never leave the joint limits and never wrap
an angle: a joint that reaches a limit stays on it while the others finish the move (an active
set), and a target that cannot be reached inside the limits is reported as such (NaN, or
``converged`` false). Continuous joints have limits of +-inf and are then free. Only the planar
closed form (:class:`Planar2RIK`, the reference arm) returns angles wrapped into [-pi, pi).
"""

from __future__ import annotations

import weakref
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.dynamics import Dynamics
from dynshape.dynamics.chain import chain_parameters
from dynshape.dynamics.chain_eval import chain_table
from dynshape.errors import InvalidInputError, ModelError
from dynshape.model import Arm
from dynshape.planning import _ik_kernel as _kernel
from dynshape.validation import as_vector

__all__ = [
    "NumericalIK",
    "Planar2RIK",
    "TargetIK",
    "default_ik",
    "limit_violations",
    "project_to_target",
    "project_within_limits",
]

Array = NDArray[np.float64]


def _wrap(a: Array) -> Array:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


class TargetIK(ABC):
    """Configurations on a fixed target, parametrised by ``(r, branch)`` (see the module docs)."""

    bounds: tuple[float, float]
    n_branches: int

    def __init__(self, arm: Arm, target: ArrayLike, *, free_joint: int = 0) -> None:
        self.arm = arm
        self.target = as_vector("target", target, arm.m)
        if not 0 <= free_joint < arm.n:
            raise InvalidInputError(f"`free_joint` must be in 0..{arm.n - 1}, got {free_joint}")
        self.free_joint = int(free_joint)
        lo, hi = float(arm.lower_limits[free_joint]), float(arm.upper_limits[free_joint])
        if not (np.isfinite(lo) and np.isfinite(hi)):  # a continuous joint: one turn covers every angle
            lo, hi = -np.pi, np.pi
        self.bounds = (lo, hi)

    def solve(self, r: float, branch: int, *, near: ArrayLike | None = None) -> Array:
        """Configuration (n,) [rad] on the target at parameter ``r`` [rad]; all-NaN if out of reach."""
        if not 0 <= branch < self.n_branches:
            raise InvalidInputError(f"`branch` must be in 0..{self.n_branches - 1}, got {branch}")
        return self._solve(float(r), int(branch), None if near is None else np.asarray(near, float))

    def solve_sweep(self, r: ArrayLike, branch: int) -> Array:
        """Configurations (K, n) [rad] at the parameters ``r`` (K,) [rad] on ``branch``, in order.

        Each solve starts near the previous finite answer (the way a search walks a family);
        a second pass walks back from each finite answer into the unsolved rows before it (a
        family that the branch's seed reaches only further on). Rows out of reach are all-NaN.
        Subclasses with a closed form may override it vectorised.
        """
        if not 0 <= branch < self.n_branches:
            raise InvalidInputError(f"`branch` must be in 0..{self.n_branches - 1}, got {branch}")
        rs = np.atleast_1d(np.asarray(r, dtype=float))
        out = np.empty((rs.size, self.arm.n))
        near = None
        for i, ri in enumerate(rs):
            out[i] = self._solve(float(ri), int(branch), near)
            near = out[i] if np.all(np.isfinite(out[i])) else None
        near = None
        for i in range(rs.size - 1, -1, -1):
            if np.all(np.isfinite(out[i])):
                near = out[i]
            elif near is not None:
                out[i] = self._solve(float(rs[i]), int(branch), near)
                near = out[i] if np.all(np.isfinite(out[i])) else None
        return out

    @abstractmethod
    def _solve(self, r: float, branch: int, near: Array | None) -> Array:
        """See the module's extension contract."""


#: Planar2RIK's geometry of each arm (or why it has none), read once: it depends on the arm alone.
_PLANAR_GEOMETRY: weakref.WeakKeyDictionary[Arm, tuple | ModelError] = weakref.WeakKeyDictionary()


class Planar2RIK(TargetIK):
    """Closed form for a planar 3R arm: the first joint is ``r``, the last two a 2R subchain.

    Branch 0 has the last joint's relative angle positive ("elbow +"), branch 1 negative. The
    geometry (joint offsets, task point) is read from the arm and checked against its forward
    kinematics on construction; an arm that is not a planar 3R chain raises ``ModelError``.
    """

    n_branches = 2

    def __init__(self, arm: Arm, target: ArrayLike) -> None:
        super().__init__(arm, target, free_joint=0)
        if arm.n != 3 or arm.m != 2:
            raise ModelError(f"Planar2RIK needs a 3-joint arm with a planar task, got n={arm.n}, m={arm.m}")
        if arm not in _PLANAR_GEOMETRY:  # the arm's geometry, read and checked once per arm
            _PLANAR_GEOMETRY[arm] = self._read_geometry(arm)
        found = _PLANAR_GEOMETRY[arm]
        if isinstance(found, ModelError):
            raise ModelError(str(found))
        self._o, self._b, self._len, self._alpha = (a.copy() for a in found)

    def _read_geometry(self, arm: Arm) -> tuple[Array, Array, Array, Array] | ModelError:
        """(first joint's origin, link vectors, their lengths, their angles) at q = 0, checked against
        the forward kinematics at four seeded configurations, or the ModelError that check gives."""
        dyn = Dynamics(arm)
        zero = np.zeros(3)
        *joints, tip = arm.joint_positions(zero)
        self._o = joints[0]
        self._b = np.array([joints[1] - joints[0], joints[2] - joints[1], tip - joints[2]])
        self._len = np.linalg.norm(self._b, axis=1)
        self._alpha = np.arctan2(self._b[:, 1], self._b[:, 0])
        rng = np.random.default_rng(12345)
        for q in rng.uniform(-np.pi, np.pi, size=(4, 3)):
            if np.max(np.abs(self._fk(q) - dyn.position(q))) > 1e-9:
                return ModelError(f"'{arm.urdf_path.name}' is not a planar 3R chain in its task plane; "
                                  "use NumericalIK")
        return self._o, self._b, self._len, self._alpha

    @property
    def geometry(self) -> Array:
        """(9,): the first joint's origin (2) [m], the first link's vector (2) [m], the last two
        links' lengths (2) [m] and the three link angles (3) [rad]: the closed form's numbers, as
        the compiled refinement of phase 1 (:mod:`dynshape.planning._phase1_kernel`) takes them."""
        return np.concatenate([self._o, self._b[0], self._len[1:], self._alpha]).astype(float)

    def _fk(self, q: Array) -> Array:
        c = np.cumsum(q)[:, None]
        rot = np.hstack([np.cos(c + self._alpha[:, None]), np.sin(c + self._alpha[:, None])])
        return self._o + (self._len[:, None] * rot).sum(axis=0)

    @property
    def reach(self) -> tuple[float, float]:
        """(min, max) distance [m] of the task point from the first joint over all configurations."""
        a, b, c = self._len
        return 0.0 if a <= b + c else a - b - c, a + b + c

    def _solve(self, r: float, branch: int, near: Array | None) -> Array:
        return self._closed_form(np.array([r]), branch)[0]

    def solve_sweep(self, r: ArrayLike, branch: int) -> Array:
        """Vectorised closed form (``near`` plays no part in it); see :meth:`TargetIK.solve_sweep`."""
        if not 0 <= branch < self.n_branches:
            raise InvalidInputError(f"`branch` must be in 0..{self.n_branches - 1}, got {branch}")
        return self._closed_form(np.atleast_1d(np.asarray(r, dtype=float)), int(branch))

    def _closed_form(self, r: Array, branch: int) -> Array:
        """Configurations (K, 3) at parameters r (K,); NaN rows where the target is out of reach."""
        d_world = self.target - self._o
        cr, sr = np.cos(r), np.sin(r)
        dx = cr * d_world[0] + sr * d_world[1] - self._b[0, 0]
        dy = -sr * d_world[0] + cr * d_world[1] - self._b[0, 1]
        l2, l3 = self._len[1], self._len[2]
        c = (dx * dx + dy * dy - l2**2 - l3**2) / (2.0 * l2 * l3)
        reach = (c >= -1.0) & (c <= 1.0)
        rel = np.arccos(np.clip(c, -1.0, 1.0)) * (1.0 if branch == 0 else -1.0)
        q3 = rel - self._alpha[2] + self._alpha[1]
        vx = l2 * np.cos(self._alpha[1]) + l3 * np.cos(self._alpha[1] + rel)
        vy = l2 * np.sin(self._alpha[1]) + l3 * np.sin(self._alpha[1] + rel)
        q2 = np.arctan2(dy, dx) - np.arctan2(vy, vx)
        out = _wrap(np.stack([r, q2, q3], axis=1))
        out[~reach] = np.nan
        return out


class NumericalIK(TargetIK):
    """Damped least squares on the joints other than ``free_joint``, inside the joint limits.

    Branches are seed configurations of those joints (``seeds`` (B, n - 1) [rad]; by default
    two mirrored seeds, +-1 rad on every joint, clipped into the limits). With ``near`` the solver
    starts there instead, so a search stays on its solution family. Converges to ``tol`` [m] or
    returns NaN (also where the target is only reachable outside the limits). No angle is wrapped.
    """

    def __init__(
        self, arm: Arm, target: ArrayLike, *, free_joint: int = 0, seeds: ArrayLike | None = None,
        tol: float = 1e-12, max_iterations: int = 100,
    ) -> None:
        super().__init__(arm, target, free_joint=free_joint)
        rest = arm.n - 1
        if rest < 1:
            raise InvalidInputError(f"NumericalIK needs at least 2 joints, the arm has {arm.n}")
        default = np.array([np.ones(rest), -np.ones(rest)])
        self.seeds = default if seeds is None else np.asarray(seeds, float).reshape(-1, rest)
        self.n_branches = len(self.seeds)
        self._others = [j for j in range(arm.n) if j != free_joint]
        self._kern = Dynamics(arm)
        self._tol = tol
        self._iters = max_iterations
        self._fixed = np.zeros(arm.n, dtype=bool)
        self._fixed[free_joint] = True

    def _solve(self, r: float, branch: int, near: Array | None) -> Array:
        q = np.empty(self.arm.n)
        q[self.free_joint] = r
        q[self._others] = self.seeds[branch] if near is None else near[self._others]
        if not self.bounds[0] <= r <= self.bounds[1]:
            return np.full(self.arm.n, np.nan)
        out, ok = _bounded_newton(self._kern, q[None, :], self.target, self.arm.lower_limits,
                                  self.arm.upper_limits, tol=self._tol, max_iterations=self._iters,
                                  fixed=self._fixed)
        return out[0] if ok[0] else np.full(self.arm.n, np.nan)


def default_ik(arm: Arm, target: ArrayLike) -> TargetIK:
    """:class:`Planar2RIK` where the arm is a planar 3R chain, else :class:`NumericalIK`."""
    if arm.n == 3 and arm.m == 2:
        try:
            return Planar2RIK(arm, target)
        except ModelError:
            pass
    return NumericalIK(arm, target)


def project_to_target(arm: Arm, q: ArrayLike, target: ArrayLike, *, tol: float = 1e-13) -> Array:
    """The configuration nearest ``q`` (n,) [rad] (minimum-norm Newton steps) on ``target`` (m,).

    Raises ``InvalidInputError`` if it does not converge within 50 steps.
    """
    dyn = Dynamics(arm)
    qv = arm.check_q(q).copy()
    p = as_vector("target", target, arm.m)
    for _ in range(50):
        err = p - dyn.position(qv)
        if np.linalg.norm(err) < tol:
            return qv
        qv += np.linalg.pinv(dyn.jacobian(qv)) @ err
    raise InvalidInputError(f"cannot move {np.rad2deg(q).round(3).tolist()} deg onto the target {p}")


def project_within_limits(
    arm: Arm, q: ArrayLike, target: ArrayLike, *, tol: float = 1e-12, max_iterations: int = 100,
) -> tuple[Array, NDArray[np.bool_]]:
    """Move every configuration of ``q`` (K, n) [rad] onto ``target`` (m,) [m] inside the limits.

    Damped least-squares (Newton) steps from each row, clipped into the joint limits with an active
    set: a joint on a limit that a step would push out is held there. Nothing is wrapped.

    Returns
    -------
    q, converged
        The configurations (K, n) [rad], each within the limits, and (K,) whether the task point
        is within ``tol`` [m] of the target (rows that are not stay where the solver stopped).
    """
    qb = arm.check_q_batch(np.atleast_2d(q))
    p = as_vector("target", target, arm.m)
    table = _chain_table(arm)
    if table is not None:  # compiled, row by row (a planar arm too: the same iterates to rounding)
        res, ok = np.empty(qb.shape), np.empty(qb.shape[0], dtype=bool)
        _kernel.bounded_newton(table, np.ascontiguousarray(qb, dtype=float), p,
                               arm.lower_limits.astype(float), arm.upper_limits.astype(float), float(tol),
                               int(max_iterations), np.ones(arm.n, dtype=bool), _MAX_STEP, res, ok)
        return res, ok
    return _bounded_newton(Dynamics(arm), qb, p, arm.lower_limits, arm.upper_limits, tol=tol,
                           max_iterations=max_iterations)


_CHAIN_TABLES: weakref.WeakKeyDictionary[Arm, Array | None] = weakref.WeakKeyDictionary()


def _chain_table(arm: Arm) -> Array | None:
    """The general-chain kernel's table of ``arm``'s serial chain, a planar one's too (remembered per
    arm), or None (not a serial chain: NumPy's projection). For a planar arm only
    :func:`project_within_limits` runs the kernel (the task planner projects its hitting
    configurations about 30 times a plan, up to 40 Newton steps each from a far guess, where
    NumPy's per-call overhead was the cost); the self-motion tracer keeps NumPy's iterates."""
    if arm not in _CHAIN_TABLES:
        try:
            _CHAIN_TABLES[arm] = chain_table(chain_parameters(arm), list(arm.task_axes))
        except ModelError:
            _CHAIN_TABLES[arm] = None
    return _CHAIN_TABLES[arm]


#: Largest change of any joint in one step of :func:`_bounded_newton`, in [rad] (a trust region
#: for seeds far from the target).
_MAX_STEP = 0.4


def _bounded_newton(
    dyn: Dynamics, q: Array, target: Array, lower: Array, upper: Array, *, tol: float,
    max_iterations: int, fixed: NDArray[np.bool_] | None = None,
) -> tuple[Array, NDArray[np.bool_]]:
    """Batched projection onto ``target`` inside [lower, upper]; see :func:`project_within_limits`.

    ``q`` (K, n), trusted; ``fixed`` (n,) joints that never move. The damping is the squared
    error plus a tiny bias (Levenberg-Marquardt for IK), so the steps are Newton's near the target.
    General serial chains run the compiled row-by-row form (:mod:`dynshape.planning._ik_kernel`).
    """
    movable = np.ones(q.shape[1], dtype=bool) if fixed is None else ~fixed
    if dyn.chain_table is not None:  # general serial chains: compiled, row by row
        res, ok = np.empty(q.shape), np.empty(q.shape[0], dtype=bool)
        _kernel.bounded_newton(dyn.chain_table, np.ascontiguousarray(q, dtype=float), target,
                               np.ascontiguousarray(lower, dtype=float),
                               np.ascontiguousarray(upper, dtype=float), float(tol), int(max_iterations),
                               movable, _MAX_STEP, res, ok)
        return res, ok
    out = np.clip(np.array(q, dtype=float), lower, upper)
    k, n = out.shape
    m = target.shape[0]
    done = np.zeros(k, dtype=bool)
    eye = np.eye(m)
    for _ in range(max_iterations + 1):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        qa = out[act]
        err = target - dyn.position(qa).reshape(act.size, m)
        norm = np.linalg.norm(err, axis=1)
        hit = norm < tol
        done[act[hit]] = True
        if np.all(hit):
            break
        act, qa, err, norm = act[~hit], qa[~hit], err[~hit], norm[~hit]
        jac = dyn.jacobian(qa).reshape(act.size, m, n)
        free = np.broadcast_to(movable, qa.shape).copy()
        at_lo, at_hi = qa <= lower, qa >= upper
        lam = (norm**2 + 1e-10)[:, None, None] * eye
        for _ in range(n):  # active set: hold the joints a step would push out of the limits
            jf = jac * free[:, None, :]
            rhs = np.linalg.solve(jf @ jf.transpose(0, 2, 1) + lam, err[..., None])[..., 0]
            dq = np.einsum("kmn,km->kn", jf, rhs)
            push = free & ((at_lo & (dq < 0)) | (at_hi & (dq > 0)))
            if not np.any(push):
                break
            free &= ~push
        big = np.max(np.abs(dq), axis=1, initial=0.0)
        dq *= np.minimum(1.0, _MAX_STEP / np.maximum(big, 1e-300))[:, None]
        out[act] = np.clip(qa + dq, lower, upper)
    return out, done


def limit_violations(arm: Arm, q: ArrayLike) -> list[str]:
    """Each joint of ``q`` (n,) [rad] outside its limits, described: name, angle and excess in deg."""
    qv = np.asarray(q, dtype=float)
    out = []
    for j, name in enumerate(arm.joint_names):
        lo, hi = arm.lower_limits[j], arm.upper_limits[j]
        if qv[j] < lo - 1e-9:
            out.append(f"{name} at {np.rad2deg(qv[j]):.2f} deg is {np.rad2deg(lo - qv[j]):.2f} deg "
                       f"below its lower limit {np.rad2deg(lo):.2f} deg")
        elif qv[j] > hi + 1e-9:
            out.append(f"{name} at {np.rad2deg(qv[j]):.2f} deg is {np.rad2deg(qv[j] - hi):.2f} deg "
                       f"above its upper limit {np.rad2deg(hi):.2f} deg")
    return out
