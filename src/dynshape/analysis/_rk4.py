"""The plant's RK4 step on Pinocchio (the general path of the linearisation and its rollouts) and its
Jacobians chained through the four stages (:mod:`dynshape.analysis.covariance`'s module docs)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape.dynamics.friction import joint_friction_derivative, joint_friction_torque
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["_friction", "_hold", "_rk4_jacobians", "_rk4_step"]

Array = NDArray[np.float64]


def _friction(arm: Arm) -> tuple | None:
    """The joint friction of ``arm`` as :func:`_rk4_step` takes it, or ``None`` without any."""
    if not (np.any(arm.joint_damping) or np.any(arm.joint_friction)):
        return None
    return arm.joint_damping, arm.joint_friction, arm.friction_velocity_scale


def _hold(nominal: SampledMotion) -> Array:
    return np.ascontiguousarray(nominal.tau_hold, dtype=float)


def _rk4_step(model: pin.Model, data: pin.Data, q: Array, v: Array, u: Array, h: float,
              derivs: Array | None = None, friction: tuple | None = None) -> tuple[Array, Array]:
    """One RK4 step of length h [s] under held torque u, as the plant takes it; with ``derivs``
    (3, 4, n, n) also the ABA derivatives (dq, dqd, dtau) at its four stages. ``friction``: the
    joint friction's (damping, friction, velocity scale) (:mod:`dynshape.dynamics.friction`), added to
    u at every stage with its slope in dqd (armature: in ``model``'s own), or ``None``."""
    qs, vs = q, v
    vel, acc = [], []
    for stage in range(4):
        us = u if friction is None else u + joint_friction_torque(vs, *friction)
        if derivs is None:
            a = np.array(pin.aba(model, data, qs, vs, us))
        else:
            derivs[0, stage], derivs[1, stage], derivs[2, stage] = pin.computeABADerivatives(
                model, data, qs, vs, us)
            if friction is not None:  # d qdd/d qd += M^-1 d tau_f / d qd
                derivs[1, stage] += derivs[2, stage] * joint_friction_derivative(vs, *friction)[None, :]
            a = np.array(data.ddq)
        vel.append(vs)
        acc.append(a)
        if stage < 3:
            c = h if stage == 2 else 0.5 * h
            qs, vs = q + c * vs, v + c * a
    q_next = q + h / 6.0 * (vel[0] + 2.0 * vel[1] + 2.0 * vel[2] + vel[3])
    return q_next, v + h / 6.0 * (acc[0] + 2.0 * acc[1] + 2.0 * acc[2] + acc[3])


def _rk4_jacobians(dq: Array, dv: Array, minv: Array, h: float) -> tuple[Array, Array]:
    """F (S, 2n, 2n) and G (S, 2n, n) of RK4 steps from the stage derivatives (S, 4, n, n) each."""
    S, _, n, _ = dq.shape
    A = np.zeros((S, 4, 2 * n, 2 * n))
    A[:, :, :n, n:] = np.eye(n)
    A[:, :, n:, :n] = dq
    A[:, :, n:, n:] = dv
    B = np.zeros((S, 4, 2 * n, n))
    B[:, :, n:, :] = minv
    eye = np.eye(2 * n)
    kx = [A[:, 0]]
    ku = [B[:, 0]]
    for stage, c in ((1, 0.5 * h), (2, 0.5 * h), (3, h)):
        kx.append(A[:, stage] @ (eye + c * kx[-1]))
        ku.append(A[:, stage] @ (c * ku[-1]) + B[:, stage])
    F = eye + h / 6.0 * (kx[0] + 2.0 * kx[1] + 2.0 * kx[2] + kx[3])
    G = h / 6.0 * (ku[0] + 2.0 * ku[1] + 2.0 * ku[2] + ku[3])
    return F, G

