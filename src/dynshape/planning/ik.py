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
one solution family. Arms with more redundancy can be searched by a subclass whose ``r`` walks
a one-dimensional slice of their self-motion, or by a later multi-parameter search.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.dynamics import Dynamics
from dynshape.errors import InvalidInputError, ModelError
from dynshape.model import Arm
from dynshape.validation import as_vector

__all__ = ["NumericalIK", "Planar2RIK", "TargetIK", "default_ik", "project_to_target"]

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
        self.bounds = (float(arm.lower_limits[free_joint]), float(arm.upper_limits[free_joint]))

    def solve(self, r: float, branch: int, *, near: ArrayLike | None = None) -> Array:
        """Configuration (n,) [rad] on the target at parameter ``r`` [rad]; all-NaN if out of reach."""
        if not 0 <= branch < self.n_branches:
            raise InvalidInputError(f"`branch` must be in 0..{self.n_branches - 1}, got {branch}")
        return self._solve(float(r), int(branch), None if near is None else np.asarray(near, float))

    def solve_sweep(self, r: ArrayLike, branch: int) -> Array:
        """Configurations (K, n) [rad] at the parameters ``r`` (K,) [rad] on ``branch``, in order.

        Each solve starts near the previous finite answer (the way a search walks a family);
        rows out of reach are all-NaN. Subclasses with a closed form may override it vectorised.
        """
        if not 0 <= branch < self.n_branches:
            raise InvalidInputError(f"`branch` must be in 0..{self.n_branches - 1}, got {branch}")
        rs = np.atleast_1d(np.asarray(r, dtype=float))
        out = np.empty((rs.size, self.arm.n))
        near = None
        for i, ri in enumerate(rs):
            out[i] = self._solve(float(ri), int(branch), near)
            near = out[i] if np.all(np.isfinite(out[i])) else None
        return out

    @abstractmethod
    def _solve(self, r: float, branch: int, near: Array | None) -> Array:
        """See the module's extension contract."""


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
                raise ModelError(
                    f"'{arm.urdf_path.name}' is not a planar 3R chain in its task plane; "
                    "use NumericalIK"
                )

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
    """Damped least squares on the joints other than ``free_joint`` (any serial arm).

    Branches are seed configurations of those joints (``seeds`` (B, n - 1) [rad]; by default
    two mirrored seeds, +-1 rad on every joint). With ``near`` the solver starts there instead,
    so a search stays on its solution family. Converges to ``tol`` [m] or returns NaN.
    """

    def __init__(
        self, arm: Arm, target: ArrayLike, *, free_joint: int = 0, seeds: ArrayLike | None = None,
        tol: float = 1e-12, max_iterations: int = 100,
    ) -> None:
        super().__init__(arm, target, free_joint=free_joint)
        rest = arm.n - 1
        default = np.array([np.ones(rest), -np.ones(rest)])
        self.seeds = default if seeds is None else np.asarray(seeds, float).reshape(-1, rest)
        self.n_branches = len(self.seeds)
        self._others = [j for j in range(arm.n) if j != free_joint]
        self._kern = Dynamics(arm)
        self._tol = tol
        self._iters = max_iterations

    def _solve(self, r: float, branch: int, near: Array | None) -> Array:
        q = np.empty(self.arm.n)
        q[self.free_joint] = r
        q[self._others] = self.seeds[branch] if near is None else near[self._others]
        lam = 1e-6
        for _ in range(self._iters):
            err = self.target - self._kern.position(q)
            if np.linalg.norm(err) < self._tol:
                return _wrap(q)
            jac = self._kern.jacobian(q)[:, self._others]
            step = jac.T @ np.linalg.solve(jac @ jac.T + lam * np.eye(len(err)), err)
            q[self._others] += step
        return np.full(self.arm.n, np.nan)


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
