"""Joint friction: one smooth law, viscous plus Coulomb, and its derivative (``docs/design.md §8``).

The torque friction applies to a joint moving at rate q' is

    tau_f(q') = -b q' - f tanh(q' / v_s)

with ``b`` the viscous coefficient [N m s/rad] (URDF ``<dynamics damping>``), ``f`` the Coulomb
level [N m] (URDF ``<dynamics friction>``) and ``v_s`` the velocity scale [rad/s] over which the
Coulomb term turns from -f to +f (:data:`VELOCITY_SCALE`). A prismatic joint reads the same law in
[N s/m], [N] and [m/s]. The law is smooth (the planner and the linearisation differentiate it) and
odd; at |q'| = 2 v_s the Coulomb term is 96 % of f, at 3 v_s 99.5 %.

Why tanh and why 0.1 rad/s (the longer argument is in ``docs/guide/friction.md``):

- MuJoCo's ``frictionloss`` is a constraint (an exact, non-smooth dry friction solved by the
  constraint solver), which no compiled RK4 or linearisation can reproduce to 1e-9 rad; the plant
  instead applies this same smooth force per RK4 stage (:mod:`dynshape.simulation.plant`).
- Near rest the Coulomb term acts as a damper of slope f / v_s. An explicit RK4 step of h is stable
  for a damper of rate lambda = (b + f / v_s) / M_ii only while h lambda < 2.78: the smaller v_s,
  the stiffer the law. At 1 ms and v_s = 0.1 rad/s a 1 N m friction stays stable on a joint of
  inertia M_ii above 3.6e-3 kg m^2 (armature included); at v_s = 0.01 rad/s it would need
  3.6e-2 kg m^2. The sigmoid of Gaz et al. (2019), identified on the Panda, has the same shape
  (``f (2 sigma(2 q'/v_s) - 1) = f tanh(q'/v_s)``).

Everything here is a pure function of its arguments: the compiled engines call the scalar kernels
(:func:`friction_resistance`, :func:`friction_slope`) inlined in their own loops, Python callers the
array forms (:func:`joint_friction_torque`, :func:`joint_friction_derivative`), with the same formula.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from dynshape.model.arm import FRICTION_VELOCITY_SCALE

__all__ = [
    "VELOCITY_SCALE",
    "friction_resistance",
    "friction_slope",
    "joint_friction_derivative",
    "joint_friction_torque",
]

#: Velocity scale v_s of the smooth Coulomb term [rad/s] (or [m/s] for a prismatic joint): the
#: model's :data:`~dynshape.model.arm.FRICTION_VELOCITY_SCALE`.
VELOCITY_SCALE = FRICTION_VELOCITY_SCALE


def joint_friction_torque(qd: ArrayLike, damping: ArrayLike, friction: ArrayLike,
                          velocity_scale: ArrayLike = VELOCITY_SCALE) -> NDArray[np.float64]:
    """The friction torque tau_f = -b q' - f tanh(q' / v_s) [N m] at joint rates ``qd`` [rad/s].

    Parameters
    ----------
    qd
        Joint rates (..., n) [rad/s].
    damping, friction
        Viscous coefficients b (n,) [N m s/rad] and Coulomb levels f (n,) [N m], >= 0.
    velocity_scale
        v_s [rad/s], > 0 (scalar or (n,)).

    Returns
    -------
    numpy.ndarray
        tau_f, shaped as ``qd``: the torque friction applies to each joint (it opposes the motion).
    """
    v = np.asarray(qd, dtype=float)
    return -np.asarray(damping, dtype=float) * v - np.asarray(friction, dtype=float) * np.tanh(
        v / np.asarray(velocity_scale, dtype=float))


def joint_friction_derivative(qd: ArrayLike, damping: ArrayLike, friction: ArrayLike,
                              velocity_scale: ArrayLike = VELOCITY_SCALE) -> NDArray[np.float64]:
    """d tau_f / d q' = -b - (f / v_s) (1 - tanh^2(q' / v_s)) [N m s/rad], shaped as ``qd`` (the
    Jacobian is diagonal: each joint's friction depends on its own rate only)."""
    v = np.asarray(qd, dtype=float)
    vs = np.asarray(velocity_scale, dtype=float)
    t = np.tanh(v / vs)
    return -np.asarray(damping, dtype=float) - np.asarray(friction, dtype=float) / vs * (1.0 - t * t)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def friction_resistance(v, b, f, vs):
    """-tau_f = b v + f tanh(v / vs) of one joint at rate v (scalars; the kernels' form: the torque
    the motor spends on friction, which inverse dynamics adds and forward dynamics subtracts)."""
    return b * v + f * math.tanh(v / vs)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def friction_slope(v, b, f, vs):
    """d(-tau_f)/dv = b + (f / vs) (1 - tanh^2(v / vs)) of one joint (scalars)."""
    t = math.tanh(v / vs)
    return b + f / vs * (1.0 - t * t)
