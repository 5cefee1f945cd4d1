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

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.lane_math import tanh as _tanh
from dynshape.errors import InvalidInputError
from dynshape.model.arm import Arm
from dynshape.model.friction import FRICTION_VELOCITY_SCALE, joint_friction_derivative, joint_friction_torque

__all__ = [
    "RK4_REAL_LIMIT",
    "VELOCITY_SCALE",
    "check_friction_step",
    "friction_rate",
    "friction_resistance",
    "friction_slope",
    "joint_friction_derivative",
    "joint_friction_torque",
]

#: Velocity scale v_s of the smooth Coulomb term [rad/s] (or [m/s] for a prismatic joint): the
#: model's :data:`~dynshape.model.friction.FRICTION_VELOCITY_SCALE`.
VELOCITY_SCALE = FRICTION_VELOCITY_SCALE


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def friction_resistance(v, b, f, vs):
    """-tau_f = b v + f tanh(v / vs) of one joint at rate v (scalars; the kernels' form: the torque
    the motor spends on friction, which inverse dynamics adds and forward dynamics subtracts). The
    tanh is :func:`dynshape.dynamics.lane_math.tanh` (libm's to about 1e-15, and it vectorises)."""
    return b * v + f * _tanh(v / vs)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def friction_slope(v, b, f, vs):
    """d(-tau_f)/dv = b + (f / vs) (1 - tanh^2(v / vs)) of one joint (scalars)."""
    t = _tanh(v / vs)
    return b + f / vs * (1.0 - t * t)


#: |h lambda| up to which classical RK4 is stable on a real, decaying mode (its stability region
#: reaches -2.785 on the real axis).
RK4_REAL_LIMIT = 2.785


def friction_rate(arm: Arm, *, samples: int = 16, seed: int = 0) -> tuple[float, int]:
    """The fastest decay rate lambda [1/s] that the joint friction gives the arm near rest, and the
    joint (index) its mode moves most.

    Near q' = 0 the friction is a damper D = diag(b + f / v_s), and q'' = -M^-1 D q' decays at the
    eigenvalues of M^-1 D (those of D^1/2 M^-1 D^1/2, real and >= 0); the largest over a seeded sample
    of configurations in the joint box (its middle included). An explicit RK4 step of h is stable on
    it only while h lambda <= :data:`RK4_REAL_LIMIT`.
    """
    d = np.asarray(arm.joint_damping) + np.asarray(arm.joint_friction) / arm.friction_velocity_scale
    if not np.any(d):
        return 0.0, 0
    lo, hi = np.maximum(arm.lower_limits, -np.pi), np.minimum(arm.upper_limits, np.pi)
    rng = np.random.default_rng(seed)
    qs = np.vstack([np.clip(arm.range_middle, lo, hi), rng.uniform(lo, hi, size=(samples, arm.n))])
    root = np.sqrt(d)
    best, joint = 0.0, 0
    for q in qs:
        vals, vecs = np.linalg.eigh(root[:, None] * np.linalg.inv(arm.mass_matrix(q)) * root[None, :])
        if vals[-1] > best:
            best, joint = float(vals[-1]), int(np.argmax(np.abs(vecs[:, -1] / np.where(root > 0, root, 1.0))))
    return best, joint


def check_friction_step(arm: Arm, timestep: float) -> None:
    """Raise if an explicit RK4 step of ``timestep`` [s] is unstable on ``arm``'s joint friction near
    rest (:func:`friction_rate`), naming the joint and the fixes.

    Raises
    ------
    InvalidInputError
        h lambda > :data:`RK4_REAL_LIMIT`: the simulation would diverge from rest.
    """
    if not (np.any(arm.joint_damping) or np.any(arm.joint_friction)):
        return
    rate, j = friction_rate(arm)
    if rate * timestep <= RK4_REAL_LIMIT:
        return
    name = arm.joint_names[j]
    b, f, a = arm.joint_damping[j], arm.joint_friction[j], arm.joint_armature[j]
    raise InvalidInputError(
        f"the joint friction of '{name}' (damping {b:g} N m s/rad, Coulomb {f:g} N m over "
        f"{arm.friction_velocity_scale:g} rad/s, armature {a:g} kg m^2) decays at {rate:.3g} 1/s near rest, "
        f"too fast for an RK4 step of {timestep:g} s (stable up to {RK4_REAL_LIMIT / rate:.3g} s): a smaller "
        "--timestep, more armature (Arm.with_joint_dynamics(armature=...): a motor's reflected rotor "
        "inertia, which the URDF does not give), or --joint-dynamics ignore")
