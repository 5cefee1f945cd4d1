"""The plant's RK4 step on Pinocchio and its Jacobians chained through the four stages
(:mod:`dynshape.analysis.covariance`'s module docs): the general path of the linearisation and its
rollouts for an arm the chain kernel does not run (a branched tree, another joint type), and the
reference the compiled chain path (:mod:`dynshape.analysis._chain_rk4`) is tested against."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape.dynamics.friction import joint_friction_derivative, joint_friction_torque
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["_friction", "_hold", "_rk4_jacobians", "_rk4_step", "rk4_rollout", "rk4_sweep"]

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



def rk4_sweep(model: pin.Model, data: pin.Data, x0: Array, tau: Array, h: float, p: int, s0: int, s1: int,
              out: Array, stages: Array | None = None, friction: tuple | None = None) -> int:
    """Steps s0 .. s1 - 1 of :func:`_rk4_step` in one loop (the same arithmetic in the same order, so
    the same numbers bit for bit, at half its Python overhead): from x0 (2n,) at step s0 under the
    held torque ``tau[s // p]``, the state after every p-th step written to
    ``out[(s + 1) // p - s0 // p]``, with ``stages`` (S, 4, 3, n, n) also the ABA derivatives
    (dq, dqd, dtau) of step s's four stages in ``stages[s]`` (one assignment per stage;
    ``stages[:, :, j]`` is :func:`_rk4_step`'s ``derivs[j]``). Returns the first step whose state is
    not finite, or -1."""
    n = x0.size // 2
    q, v = x0[:n].astype(float), x0[n:].astype(float)
    aba, aba_derivatives = pin.aba, pin.computeABADerivatives
    half, sixth = 0.5 * h, h / 6.0
    first = s0 // p
    for s in range(s0, s1):
        u = tau[s // p]
        qs, vs = q, v
        step = None if stages is None else stages[s]
        for stage in range(4):
            us = u if friction is None else u + joint_friction_torque(vs, *friction)
            if step is None:
                a = np.array(aba(model, data, qs, vs, us))
            else:
                step[stage] = aba_derivatives(model, data, qs, vs, us)
                if friction is not None:  # d qdd/d qd += M^-1 d tau_f / d qd
                    step[stage, 1] += step[stage, 2] * joint_friction_derivative(vs, *friction)[None, :]
                a = np.array(data.ddq)
            if stage == 0:
                v0, a0 = vs, a
            elif stage == 1:
                v1, a1 = vs, a
            elif stage == 2:
                v2, a2 = vs, a
            if stage < 3:
                c = h if stage == 2 else half
                qs, vs = q + c * vs, v + c * a
        q = q + sixth * (v0 + 2.0 * v1 + 2.0 * v2 + vs)
        v = v + sixth * (a0 + 2.0 * a1 + 2.0 * a2 + a)
        if (s + 1) % p == 0:
            row = out[(s + 1) // p - first]
            row[:n] = q
            row[n:] = v
            if not np.isfinite(row).all():
                return s
        elif not (np.isfinite(q).all() and np.isfinite(v).all()):
            return s
    return -1


def rk4_rollout(model: pin.Model, data: pin.Data, x0: Array, tau: Array, h: float, p: int, s0: int, s1: int,
                out: Array, friction: tuple | None = None) -> None:
    """:func:`rk4_sweep` without the derivatives and without the finiteness check (the rollouts of
    :func:`~dynshape.analysis.covariance.rollout_from`); out[0] is x0."""
    out[0] = x0
    bad = rk4_sweep(model, data, x0, tau, h, p, s0, s1, out, None, friction)
    if bad >= 0:  # diverged: the rest is not a state
        out[(bad + 1) // p - s0 // p + ((bad + 1) % p == 0):] = np.nan
