"""The one front door for fast kinematics, dynamics and u_max of an :class:`~dynshape.model.Arm`.

The public :class:`~dynshape.model.Arm` validates every argument, which costs more than the
Pinocchio call itself inside the planner's loops (thousands of evaluations). :class:`Dynamics` skips
validation (callers pass finite float64 arrays of the right shape) and takes a batch axis: every
method accepts one configuration (n,) or a batch (K, n), batch axis first, and returns the same
rank. Batches of a planar chain (:func:`dynshape.dynamics.planar.planar_chain`) run the compiled
closed forms; batches of any other serial chain run the compiled general-chain kernel
(:mod:`dynshape.dynamics.chain_eval`: task point, Jacobian, M); every single configuration goes
through Pinocchio (one call is cheaper there). u_max and eq. (2)'s N take the planar closed form
whenever it applies (a planar chain without in-plane gravity), the general-chain kernel for every
non-planar chain (one or many configurations: N under gravity is n blocks, 270 us in NumPy and
Pinocchio, ~10 us compiled), and Pinocchio otherwise (a planar chain under in-plane gravity, so that
the reference arm's numbers stay bit for bit). ``Dynamics(arm, compiled=False)`` is the Pinocchio
reference for all of it.

u_max has one sign convention everywhere (:func:`canonical_sign`): its largest-magnitude component
is positive; :meth:`Dynamics.u_max_along` instead keeps the sign continuous along a trajectory.

**Not thread-safe**: a :class:`Dynamics` holds one ``pinocchio.Data``; make one per thread.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape.dynamics import chain_eval as _ce
from dynshape.dynamics import chain_lanes as _cl
from dynshape.dynamics.chain import ChainParameters, chain_parameters
from dynshape.dynamics.friction import joint_friction_derivative, joint_friction_torque
from dynshape.dynamics.lane_math import LANES
from dynshape.dynamics.planar import PlanarChain, planar_chain
from dynshape.errors import ModelError
from dynshape.model import Arm

__all__ = ["Dynamics", "canonical_sign", "continuous_sign"]

Array = NDArray[np.float64]
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def canonical_sign(u: Array) -> Array:
    """Flip each row of ``u`` (..., m) so that its largest-magnitude component is positive."""
    idx = np.argmax(np.abs(u), axis=-1)
    sign = np.sign(np.take_along_axis(u, idx[..., None], axis=-1))
    sign[sign == 0] = 1.0
    return u * sign


def continuous_sign(u: Array) -> Array:
    """Flip rows of ``u`` (K, m) so that each agrees in sign with the previous one (a smooth field)."""
    if len(u) < 2:
        return u
    flip = np.concatenate([[1.0], np.sign(np.sum(u[1:] * u[:-1], axis=1))])
    flip[flip == 0] = 1.0
    return u * np.cumprod(flip)[:, None]


class Dynamics:
    """Fast kinematics, dynamics and u_max of ``arm``; inputs trusted, (n,) or (K, n), SI units.

    Attributes
    ----------
    arm
        The robot.
    planar
        The arm's planar-chain closed forms, or ``None``.
    chain
        The arm's serial-chain parameters when the compiled general-chain kernel is in use, else
        ``None``.
    compiled
        Whether a non-planar serial chain runs the compiled general-chain kernel (else Pinocchio).
    """

    def __init__(self, arm: Arm, *, compiled: bool = True) -> None:
        self.arm = arm
        self._model = arm.model
        self._data = arm.model.createData()
        self._fid = arm.model.getFrameId(arm.tip_frame)
        self._axes = list(arm.task_axes)
        self.planar: PlanarChain | None = planar_chain(arm)
        self._table: Array | None = None
        self.chain: ChainParameters | None = None
        if compiled and self.planar is None:
            try:
                self.chain = chain_parameters(arm)
                self._table = _ce.chain_table(self.chain, self._axes)
            except ModelError:  # not a serial chain of revolute and prismatic joints: Pinocchio
                self._table, self.chain = None, None
        self._gravity = arm.has_gravity
        self._friction = (arm.joint_damping, arm.joint_friction, arm.friction_velocity_scale) if (
            np.any(arm.joint_damping) or np.any(arm.joint_friction)) else None
        self._lanes: tuple | None = None  # the compiled inverse dynamics' arguments and scratch
        self._e1, self._e2, self._e3 = np.empty(0), np.empty((0, 0)), np.empty((0, 0, 0))
        self._cols = self.n * self.n if self._gravity else self.n

    @property
    def compiled(self) -> bool:
        """Whether the compiled general-chain kernel is in use."""
        return self._table is not None

    @property
    def chain_table(self) -> Array | None:
        """The general-chain kernel's table (:func:`~dynshape.dynamics.chain_eval.chain_table`), or
        ``None`` when the arm does not run it (planar chains, Pinocchio fallback)."""
        return self._table

    def _eval(self, q: Array, what: int) -> dict[str, Array]:
        """Run the general-chain kernel for the bits ``what`` on q (K, n); the outputs asked for."""
        K, n, m = q.shape[0], self.n, self.m
        e2, e3 = self._e2, self._e3
        P = np.empty((K, m)) if what & _ce.KINEMATICS else e2
        J = np.empty((K, m, n)) if what & _ce.KINEMATICS else e3
        M = np.empty((K, n, n)) if what & _ce.MASS else e3
        N = np.empty((K, m, self._cols)) if what & _ce.OUTPUT else e3
        U = np.empty((K, m)) if what & _ce.U_MAX else e2
        ratio = np.empty(K) if what & _ce.U_MAX else self._e1
        _ce.chain_eval(self._table, np.ascontiguousarray(q, dtype=float), what, P, J, M, e2, e3, N, U,
                       ratio)
        return {"P": P, "J": J, "M": M, "N": N, "U": U, "ratio": ratio}

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm.n

    @property
    def m(self) -> int:
        """Number of task coordinates."""
        return self.arm.m

    @property
    def planar_u_max(self) -> PlanarChain | None:
        """The planar chain when its closed-form u_max applies (no in-plane gravity), else ``None``."""
        return self.planar if self.planar is not None and not self.planar.has_gravity else None

    # -- kinematics ------------------------------------------------------------------------------
    def position(self, q: Array) -> Array:
        """Task point (m,) or (K, m) [m]."""
        if q.ndim == 2:
            if self.planar is not None:
                return self.planar.position(q)
            if self._table is not None:
                return self._eval(q, _ce.KINEMATICS)["P"]
            return np.array([self.position(row) for row in q]).reshape(len(q), self.m)
        pin.framesForwardKinematics(self._model, self._data, q)
        return self._data.oMf[self._fid].translation[self._axes].copy()

    def jacobian(self, q: Array) -> Array:
        """Task Jacobian (m, n) or (K, m, n) [m/rad]."""
        if q.ndim == 2:
            if self.planar is not None:
                return self.planar.jacobian(q)
            if self._table is not None:
                return self._eval(q, _ce.KINEMATICS)["J"]
            return np.array([self.jacobian(row) for row in q]).reshape(len(q), self.m, self.n)
        jac = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        return jac[self._axes, :].copy()

    def task_velocity(self, q: Array, qd: Array) -> Array:
        """J(q) q' (m,) or (K, m) [m/s]."""
        if q.ndim == 2:
            return np.einsum("kmn,kn->km", self.jacobian(q), qd)
        return self.jacobian(q) @ qd

    # -- dynamics --------------------------------------------------------------------------------
    def mass_matrix(self, q: Array) -> Array:
        """M(q) (n, n) or (K, n, n) [kg m^2], symmetric."""
        if q.ndim == 2:
            if self.planar is not None:
                return self.planar.mass_matrix(q)
            if self._table is not None:
                return self._eval(q, _ce.MASS)["M"]
            return np.array([self.mass_matrix(row) for row in q]).reshape(len(q), self.n, self.n)
        mm = pin.crba(self._model, self._data, q)
        return np.triu(mm) + np.triu(mm, 1).T

    def inverse_dynamics(self, q: Array, qd: Array, qdd: Array) -> Array:
        """tau = M qdd + h + g - tau_f(qd), (n,) or (K, n) [N m] (M with the armature, tau_f the joint
        friction: the torque the motors must give)."""
        if q.ndim == 2:
            if self.planar is not None:
                return self.planar.inverse_dynamics(q, qd, qdd)
            if self.chain is not None:
                return self._inverse_dynamics_compiled(q, qd, qdd)
            out = np.empty_like(q)
            for i in range(q.shape[0]):
                out[i] = pin.rnea(self._model, self._data, q[i], qd[i], qdd[i])
            return out - self.friction_torque(qd)
        tau = np.array(pin.rnea(self._model, self._data, q, qd, qdd), dtype=float)
        return tau - self.friction_torque(qd)

    def friction_torque(self, qd: Array) -> Array:
        """The joint friction tau_f(q') (n,) or (K, n) [N m] (:mod:`dynshape.dynamics.friction`);
        zeros for an arm without it."""
        if self._friction is None:
            return np.zeros_like(qd)
        return joint_friction_torque(qd, *self._friction)

    def _inverse_dynamics_compiled(self, q: Array, qd: Array, qdd: Array) -> Array:
        """Batched inverse dynamics (K, n) by the compiled chain kernel (recursive Newton-Euler)."""
        c = self.chain
        assert c is not None
        if self._lanes is None:
            self._lanes = (c.lanes(),
                           _cl.chain_scratch(self.n, np.ascontiguousarray(c.gravity, dtype=float)),
                           np.zeros((self.n, self.n, LANES)))
        args, S, Mm = self._lanes
        out = np.empty((q.shape[0], self.n))
        _cl.chain_id(args, S, Mm, np.ascontiguousarray(q, dtype=float),
                     np.ascontiguousarray(qd, dtype=float), np.ascontiguousarray(qdd, dtype=float), out)
        return out

    def forward_dynamics(self, q: Array, qd: Array, tau: Array) -> Array:
        """q'' (n,) or (K, n) [rad/s^2]."""
        if q.ndim == 2:
            if self.planar is not None:
                return self.planar.forward_dynamics(q, qd, tau)
            if self._friction is not None:
                tau = tau + self.friction_torque(qd)
            out = np.empty_like(q)
            for i in range(q.shape[0]):
                out[i] = pin.aba(self._model, self._data, q[i], qd[i], tau[i])
            return out
        if self._friction is not None:
            tau = tau + self.friction_torque(qd)
        return np.array(pin.aba(self._model, self._data, q, qd, tau), dtype=float)

    def forward_dynamics_derivatives(self, q: Array, qd: Array, tau: Array) -> tuple[Array, Array, Array]:
        """(dq''/dq, dq''/dq', dq''/dtau), each (n, n), at one state (Pinocchio's ABA derivatives, copied;
        the joint friction's slope joins dq''/dq' as M^-1 d tau_f/dq')."""
        if self._friction is None:
            d_q, d_v, d_tau = pin.computeABADerivatives(self._model, self._data, q, qd, tau)
            return np.array(d_q, dtype=float), np.array(d_v, dtype=float), np.array(d_tau, dtype=float)
        d_q, d_v, d_tau = pin.computeABADerivatives(self._model, self._data, q, qd,
                                                    tau + self.friction_torque(qd))
        d_tau = np.array(d_tau, dtype=float)
        slope = joint_friction_derivative(qd, *self._friction)
        return np.array(d_q, dtype=float), np.array(d_v, dtype=float) + d_tau * slope[None, :], d_tau

    # -- u_max (eq. (2)) ---------------------------------------------------------------------------
    def output_matrix(self, q: Array) -> Array:
        """The non-zero blocks of N (eq. (2)) side by side at one configuration, (m, n * n).

        They have N's left singular vectors and values (N's other blocks are zero).
        """
        if self._table is not None:
            return self._eval(q[None, :], _ce.OUTPUT)["N"][0]
        jac = self.jacobian(q)
        minv = np.linalg.inv(self.mass_matrix(q))
        if not self.arm.has_gravity:
            return jac @ minv
        step = -minv @ np.array(
            pin.computeGeneralizedGravityDerivatives(self._model, self._data, q), dtype=float
        )
        blocks, power = [], minv
        for _ in range(self.n):
            blocks.append(jac @ power)
            power = step @ power
        return np.hstack(blocks)

    def u_max(self, q: Array) -> tuple[Array, Array]:
        """(u_max, sigma_1 / sigma_2): ((m,), ()) or ((K, m), (K,)), in the canonical sign."""
        chain = self.planar_u_max
        if self._table is not None:
            if q.ndim == 2:
                out = self._eval(q, _ce.U_MAX)
                return out["U"], out["ratio"]
            U, ratio = np.empty((1, self.m)), np.empty(1)
            _ce.chain_eval(self._table, q[None, :], _ce.U_MAX, self._e2, self._e3, self._e3, self._e2,
                           self._e3, self._e3, U, ratio)
            return U[0], ratio[0]
        if q.ndim == 2:
            if chain is not None:
                u, ratio = chain.u_max(q)
                return canonical_sign(u), ratio
            pairs = [self.u_max(row) for row in q]
            return (np.array([p[0] for p in pairs]).reshape(len(q), self.m),
                    np.array([p[1] for p in pairs], dtype=float))
        if chain is not None:
            u, ratio = chain.u_max(q[None, :])
            return canonical_sign(u[0]), ratio[0]
        u, s, _ = np.linalg.svd(self.output_matrix(q), full_matrices=False)
        ratio = s[0] / s[1] if s.size > 1 and s[1] > 0 else np.inf
        return canonical_sign(u[:, 0]), np.float64(ratio)

    def task_terms(self, q: Array) -> tuple[Array, Array, Array]:
        """(task points (K, m) [m], Jacobians (K, m, n) [m/rad], u_max (K, m) in the canonical sign)
        at configurations (K, n): :meth:`position`, :meth:`jacobian` and :meth:`u_max`'s numbers, in
        one pass of the general-chain kernel where the arm runs it."""
        if self._table is not None:
            out = self._eval(q, _ce.KINEMATICS | _ce.U_MAX)
            return out["P"], out["J"], out["U"]
        return self.position(q), self.jacobian(q), self.u_max(q)[0]

    def u_max_along(self, q: Array) -> Array:
        """u_max (K, m) along configurations (K, n), its sign continuous from row to row."""
        return continuous_sign(self.u_max(q)[0])
