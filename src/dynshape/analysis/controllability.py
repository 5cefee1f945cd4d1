"""Output controllability of the linearised arm (paper section II-A, eq. (2)) and its SVD.

Linearised about a configuration at rest, ``M dq'' + G dq = dtau`` with ``G = dg/dq``, the arm
is the state-space system with state ``x = (dq, dq')``::

    A = [[0, I], [-M^-1 G, 0]],   B = [[0], [M^-1]],   C = [J, 0].

Its output controllability matrix ``C [B, AB, ..., A^(2n-1) B]`` has the blocks
``J [0, M^-1, 0, (-M^-1 G) M^-1, 0, ..., 0, (-M^-1 G)^(n-1) M^-1]``. That is eq. (2) of the
paper; the paper's last exponent "2n-1" counts the block index, of which every second block is
zero, so the last non-zero block carries the power n-1. Without gravity N reduces to
``J [0, M^-1, 0, ...]`` and its singular directions are those of ``J M^-1``.

``u_max`` is the top *left* singular vector of N (a task-space unit vector). Singular vectors have
no intrinsic sign; here, as everywhere in dynshape, the sign is fixed so that the largest-magnitude
component is positive (:func:`dynshape.dynamics.canonical_sign`), and
:func:`singular_directions_along` can instead keep it continuous along a trajectory.
Angles between ``u_max`` and a direction therefore use ``|u_max . d|``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.dynamics import canonical_sign, continuous_sign
from dynshape.dynamics.friction import joint_friction_derivative
from dynshape.errors import InvalidInputError
from dynshape.model import Arm

__all__ = [
    "LinearArm",
    "SingularDirections",
    "axis_angle",
    "controllability_from_state_space",
    "linearise",
    "output_controllability",
    "singular_directions",
    "singular_directions_along",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LinearArm:
    """The arm linearised at rest at one configuration: ``x' = A x + B dtau``, ``dp = C x``.

    Attributes: ``A`` (2n, 2n), ``B`` (2n, n), ``C`` (m, 2n); state ``x = (dq, dq')``.
    """

    A: Array
    B: Array
    C: Array

    def __post_init__(self) -> None:
        n2 = self.A.shape[0]
        if self.A.shape != (n2, n2) or n2 % 2 or self.B.shape != (n2, n2 // 2) or self.C.shape[1] != n2:
            raise InvalidInputError(
                f"inconsistent state-space shapes A{self.A.shape} B{self.B.shape} C{self.C.shape}"
            )


@dataclass(frozen=True)
class SingularDirections:
    """The SVD summary of N at one configuration or along a batch of configurations.

    Attributes
    ----------
    sigma
        Singular values, descending: (r,) or (K, r) with r = min(m, 2n^2).
    u_max
        Unit top left singular vector in task space: (m,) or (K, m).
    ratio
        sigma_1 / sigma_2: () or (K,); ``inf`` for a one-dimensional task.
    """

    sigma: Array
    u_max: Array
    ratio: Array

    def __post_init__(self) -> None:
        if self.sigma.shape[:-1] != self.u_max.shape[:-1] or self.ratio.shape != self.sigma.shape[:-1]:
            raise InvalidInputError(
                f"inconsistent shapes sigma{self.sigma.shape} u_max{self.u_max.shape} "
                f"ratio{self.ratio.shape}"
            )


def linearise(arm: Arm, q: ArrayLike) -> LinearArm:
    """The state-space model (A, B, C) of the arm linearised at rest at ``q`` (n,) [rad]; M with the
    armature, and the joint friction's slope at rest, -M^-1 diag(b + f / v_s), in A's lower right
    block (zero without friction; ``docs/design.md §8``)."""
    qv = arm.check_q(q)
    n = arm.n
    minv = np.linalg.inv(arm.mass_matrix(qv))
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ arm.gravity_derivative(qv)
    if np.any(arm.joint_damping) or np.any(arm.joint_friction):
        a[n:, n:] = minv * joint_friction_derivative(np.zeros(n), arm.joint_damping, arm.joint_friction,
                                                     arm.friction_velocity_scale)[None, :]
    b = np.zeros((2 * n, n))
    b[n:, :] = minv
    c = np.zeros((arm.m, 2 * n))
    c[:, :n] = arm.jacobian(qv)
    return LinearArm(A=a, B=b, C=c)


def output_controllability(arm: Arm, q: ArrayLike) -> Array:
    """The output controllability matrix N of eq. (2) at ``q`` (n,): shape (m, 2n * n).

    Built from its closed-form blocks ``J [0, M^-1, 0, (-M^-1 G) M^-1, ...]``.
    """
    qv = arm.check_q(q)
    n = arm.n
    jac = arm.jacobian(qv)
    minv = np.linalg.inv(arm.mass_matrix(qv))
    step = -minv @ arm.gravity_derivative(qv)
    blocks = []
    power = minv
    for k in range(2 * n):
        if k % 2 == 0:
            blocks.append(np.zeros((arm.m, n)))
        else:
            blocks.append(jac @ power)
            power = step @ power
    return np.hstack(blocks)


def controllability_from_state_space(system: LinearArm) -> Array:
    """``C [B, AB, ..., A^(2n-1) B]`` (m, 2n * n), computed directly from (A, B, C)."""
    n2 = system.A.shape[0]
    blocks = []
    ab = system.B
    for _ in range(n2):
        blocks.append(system.C @ ab)
        ab = system.A @ ab
    return np.hstack(blocks)


def _summarise(n_mats: Array) -> SingularDirections:
    u, s, _ = np.linalg.svd(n_mats, full_matrices=False)
    u_max = canonical_sign(u[..., :, 0])
    with np.errstate(divide="ignore"):
        ratio = s[..., 0] / s[..., 1] if s.shape[-1] > 1 else np.full(s.shape[:-1], np.inf)
    return SingularDirections(sigma=s, u_max=u_max, ratio=np.asarray(ratio, dtype=float))


def singular_directions(arm: Arm, q: ArrayLike) -> SingularDirections:
    """sigma, u_max and sigma_1/sigma_2 of N at one configuration ``q`` (n,) [rad]."""
    return _summarise(output_controllability(arm, q))


def singular_directions_along(
    arm: Arm, q: ArrayLike, *, continuous: bool = False
) -> SingularDirections:
    """The same along a trajectory: ``q`` (K, n) in, ``sigma`` (K, r), ``u_max`` (K, m) out.

    With ``continuous=True`` the sign of each ``u_max`` is chosen to agree with the previous one,
    which draws a smooth field along a path.
    """
    qs = arm.check_q_batch(q)
    mats = np.stack([output_controllability(arm, row) for row in qs]) if len(qs) else np.zeros(
        (0, arm.m, 2 * arm.n * arm.n)
    )
    out = _summarise(mats)
    if continuous:
        out = SingularDirections(sigma=out.sigma, u_max=continuous_sign(out.u_max), ratio=out.ratio)
    return out


def axis_angle(u: ArrayLike, direction: ArrayLike) -> Array:
    """Angle in [rad] in [0, pi/2] between the axis ``u`` and ``direction`` (sign-free).

    Both (..., m); ``u`` need not be unit. Zero-length directions give NaN. Computed as
    ``2 atan2(|a - b|, |a + b|)`` of the unit vectors with ``b`` flipped onto ``a``'s side, which
    stays accurate for tiny angles (``arccos`` of the dot product cannot resolve below ~1e-8 rad).
    """
    ua = np.asarray(u, dtype=float)
    da = np.asarray(direction, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = ua / np.linalg.norm(ua, axis=-1, keepdims=True)
        b = da / np.linalg.norm(da, axis=-1, keepdims=True)
        side = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
        b = b * side
        return 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
