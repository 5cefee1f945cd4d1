"""The smooth joint-friction law every engine, the inverse dynamics and the linearisation share
(docs/design.md §8 "Joint friction and armature"; :mod:`dynshape.dynamics.friction` argues v_s and
holds the compiled scalar forms): tau_f = -b q' - f tanh(q'/v_s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FRICTION_VELOCITY_SCALE", "joint_friction_derivative", "joint_friction_torque"]

#: Velocity scale v_s [rad/s] of the smooth Coulomb friction f tanh(q'/v_s) of every joint
#: (:mod:`dynshape.dynamics.friction` argues the value).
FRICTION_VELOCITY_SCALE = 0.1


def joint_friction_torque(qd: ArrayLike, damping: ArrayLike, friction: ArrayLike,
                          velocity_scale: ArrayLike = FRICTION_VELOCITY_SCALE) -> NDArray[np.float64]:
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
                              velocity_scale: ArrayLike = FRICTION_VELOCITY_SCALE) -> NDArray[np.float64]:
    """d tau_f / d q' = -b - (f / v_s) (1 - tanh^2(q' / v_s)) [N m s/rad], shaped as ``qd`` (the
    Jacobian is diagonal: each joint's friction depends on its own rate only)."""
    v = np.asarray(qd, dtype=float)
    vs = np.asarray(velocity_scale, dtype=float)
    t = np.tanh(v / vs)
    return -np.asarray(damping, dtype=float) - np.asarray(friction, dtype=float) / vs * (1.0 - t * t)
