"""Unvalidated, allocation-light evaluations of one :class:`~dynshape.model.Arm` for the planner's loops.

The public :class:`~dynshape.model.Arm` validates every argument, which costs more than the
Pinocchio call itself inside the planner's inner loops (thousands of evaluations). A
:class:`Kernel` holds its own ``pinocchio.Data`` and skips validation; callers pass finite
float64 vectors of the right length. **Not thread-safe** (one ``Data``): make one per thread.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape.model import Arm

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
        out = np.empty_like(q)
        for i in range(q.shape[0]):
            out[i] = pin.rnea(self.model, self.data, q[i], qd[i], qdd[i])
        return out

    def u_max_batch(self, q: Array) -> Array:
        """u_max (K, m) along configurations (K, n), sign continuous from row to row."""
        out = np.empty((q.shape[0], len(self.axes)))
        for i in range(q.shape[0]):
            out[i] = self.u_max(q[i])[0]
            if i and out[i] @ out[i - 1] < 0:
                out[i] = -out[i]
        return out

    def task_velocity_batch(self, q: Array, qd: Array) -> Array:
        """J(q) q' (K, m) [m/s]."""
        return np.array([self.jacobian(a) @ b for a, b in zip(q, qd)]).reshape(len(q), -1)

