"""Unvalidated, allocation-light evaluations of one :class:`~dynshape.model.Arm` for the planner's loops.

The public :class:`~dynshape.model.Arm` validates every argument, which costs more than the
Pinocchio call itself inside the planner's inner loops (thousands of evaluations). A
:class:`Kernel` holds its own ``pinocchio.Data`` and skips validation; callers pass finite
float64 vectors of the right length. **Not thread-safe** (one ``Data``): make one per thread.

Where the arm is a planar chain (:func:`dynshape.planar_chain.planar_chain`), the batch methods
and u_max use its compiled closed forms (``Kernel.chain``; u_max only without in-plane gravity);
everything else, and every other arm, goes through Pinocchio.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape import planar_chain as _planar
from dynshape.model import Arm
from dynshape.planar_chain import PlanarChain

Array = NDArray[np.float64]
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Kernel:
    """Fast kinematics, dynamics and u_max of ``arm`` (inputs are trusted, SI units)."""

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.model = arm.model
        self.data = arm.model.createData()
        self.fid = arm.model.getFrameId(arm.tip_frame)
        self.axes = list(arm.task_axes)
        self.n = arm.n
        self.has_gravity = arm.has_gravity
        #: The planar-chain closed forms, or ``None`` (then Pinocchio is used throughout).
        self.chain: PlanarChain | None = _planar.planar_chain(arm)
        #: The chain when its closed-form u_max applies (no in-plane gravity), else ``None``.
        self.u_chain: PlanarChain | None = (
            self.chain if self.chain is not None and not self.chain.has_gravity else None
        )

    def position(self, q: Array) -> Array:
        """Task point (m,) [m]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.fid].translation[self.axes].copy()

    def jacobian(self, q: Array) -> Array:
        """Task Jacobian (m, n) [m/rad]."""
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.fid, _LWA)
        return jac[self.axes, :].copy()

    def mass_matrix(self, q: Array) -> Array:
        """M(q) (n, n), symmetric."""
        mm = pin.crba(self.model, self.data, q)
        return np.triu(mm) + np.triu(mm, 1).T

    def output_matrix(self, q: Array) -> Array:
        """The non-zero blocks of N (eq. (2)) side by side, (m, n * n); same left singular vectors."""
        jac = self.jacobian(q)
        minv = np.linalg.inv(self.mass_matrix(q))
        if not self.has_gravity:
            return jac @ minv
        step = -minv @ np.array(
            pin.computeGeneralizedGravityDerivatives(self.model, self.data, q), dtype=float
        )
        blocks, power = [], minv
        for _ in range(self.n):
            blocks.append(jac @ power)
            power = step @ power
        return np.hstack(blocks)

    def u_max(self, q: Array) -> tuple[Array, float]:
        """(u_max (m,), sigma_1 / sigma_2) at ``q``; u_max's sign is arbitrary."""
        if self.u_chain is not None:
            u, ratio = self.u_chain.u_max(q[None, :])
            return u[0], float(ratio[0])
        u, s, _ = np.linalg.svd(self.output_matrix(q), full_matrices=False)
        ratio = float(s[0] / s[1]) if s.size > 1 and s[1] > 0 else float("inf")
        return u[:, 0], ratio

    def forward_dynamics(self, q: Array, qd: Array, tau: Array) -> Array:
        """q'' (n,) [rad/s^2]."""
        return np.array(pin.aba(self.model, self.data, q, qd, tau), dtype=float)

    def inverse_dynamics(self, q: Array, qd: Array, qdd: Array) -> Array:
        """tau (n,) [N m]."""
        return np.array(pin.rnea(self.model, self.data, q, qd, qdd), dtype=float)

    def inverse_dynamics_batch(self, q: Array, qd: Array, qdd: Array) -> Array:
        """tau (K, n) [N m] for (K, n) inputs."""
        if self.chain is not None:
            return self.chain.inverse_dynamics(q, qd, qdd)
        out = np.empty_like(q)
        for i in range(q.shape[0]):
            out[i] = pin.rnea(self.model, self.data, q[i], qd[i], qdd[i])
        return out

    def forward_dynamics_batch(self, q: Array, qd: Array, tau: Array) -> Array:
        """q'' (K, n) [rad/s^2] for (K, n) inputs."""
        if self.chain is not None:
            return self.chain.forward_dynamics(q, qd, tau)
        out = np.empty_like(q)
        for i in range(q.shape[0]):
            out[i] = pin.aba(self.model, self.data, q[i], qd[i], tau[i])
        return out

    def position_batch(self, q: Array) -> Array:
        """Task points (K, m) [m] for configurations (K, n)."""
        if self.chain is not None:
            return self.chain.position(q)
        return np.array([self.position(row) for row in q]).reshape(len(q), len(self.axes))

    def u_max_each(self, q: Array) -> tuple[Array, Array]:
        """(u_max (K, m), sigma_1 / sigma_2 (K,)) at each configuration (K, n), signs arbitrary."""
        if self.u_chain is not None:
            return self.u_chain.u_max(q)
        pairs = [self.u_max(row) for row in q]
        return (np.array([p[0] for p in pairs]).reshape(len(q), len(self.axes)),
                np.array([p[1] for p in pairs], dtype=float))

    def u_max_batch(self, q: Array) -> Array:
        """u_max (K, m) along configurations (K, n), sign continuous from row to row."""
        out = self.u_max_each(q)[0]
        if len(out) > 1:
            flip = np.concatenate([[1.0], np.sign(np.sum(out[1:] * out[:-1], axis=1))])
            flip[flip == 0] = 1.0
            out = out * np.cumprod(flip)[:, None]
        return out

    def task_velocity_batch(self, q: Array, qd: Array) -> Array:
        """J(q) q' (K, m) [m/s]."""
        if self.chain is not None:
            return np.einsum("kmn,kn->km", self.chain.jacobian(q), qd)
        return np.array([self.jacobian(a) @ b for a, b in zip(q, qd)]).reshape(len(q), -1)
