"""The braking damper of docs/design.md §4: ``tau = -clip(C_b qd, -tau_max, tau_max)``.

A :class:`Brake` carries the damping, the saturation and the largest integration step that keeps
the stiff damper stable and accurate; the rollout engines apply it (see :mod:`dynshape.simulation.base`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.paper import BRAKE_DAMPING
from dynshape.validation import as_count, as_positive, as_vector

__all__ = ["Brake", "brake_stiffness"]

Array = NDArray[np.float64]

_RATIO_TOL = 1e-9


@dataclass(frozen=True)
class Brake:
    """The braking damper ``tau = -clip(C_b qd, -tau_max, tau_max)``.

    Attributes
    ----------
    damping
        C_b (n,) in [N m s/rad], >= 0 (the diagonal of a diagonal damping matrix).
    torque_limits
        tau_max (n,) in [N m], > 0 (``inf`` for no saturation).
    max_timestep
        Largest integration step [s] while braking; the plant step is split into equal substeps
        no longer than this. :meth:`for_arm` picks it from the damper's stiffness.
    """

    damping: Array
    torque_limits: Array
    max_timestep: float

    def __post_init__(self) -> None:
        damping = as_vector("damping", self.damping).copy()
        limits = np.asarray(self.torque_limits, dtype=np.float64).ravel().copy()
        if damping.size == 0 or np.any(damping < 0):
            raise InvalidInputError(f"`damping` must be >= 0 N m s/rad per joint, got {damping.tolist()}")
        if limits.shape != damping.shape or np.any(np.isnan(limits)) or np.any(limits <= 0):
            raise InvalidInputError(
                f"`torque_limits` must be {damping.size} values > 0 N m (inf allowed), got {limits.tolist()}"
            )
        for arr in (damping, limits):
            arr.setflags(write=False)
        object.__setattr__(self, "damping", damping)
        object.__setattr__(self, "torque_limits", limits)
        object.__setattr__(self, "max_timestep", as_positive("max_timestep", self.max_timestep))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.damping.size)

    @classmethod
    def for_arm(
        cls,
        arm: Arm,
        damping: ArrayLike | None = None,
        *,
        max_timestep: float | None = None,
        samples: int = 256,
        seed: int = 0,
    ) -> Brake:
        """The brake of ``arm``: saturated at its torque limits (URDF ``effort``).

        Parameters
        ----------
        damping
            C_b (n,) [N m s/rad]; default :data:`BRAKE_DAMPING` (three-joint arms only).
        max_timestep
            Braking integration step bound [s]; default ``1 / lambda_max``, with lambda_max the
            largest eigenvalue of ``M(q)^-1 C_b`` over a seeded sample of ``samples``
            configurations in the joint box (RK4 is stable up to lambda h = 2.78; at 1 it is also
            accurate to ~2 % per step on the fastest mode, which dies out within a few steps). The
            joint friction's slope at rest, b + f / v_s, joins C_b there (``docs/design.md §8``).
        """
        if damping is None:
            if arm.n != len(BRAKE_DAMPING):
                raise InvalidInputError(
                    f"give `damping` for a {arm.n}-joint arm (e.g. "
                    "PlannerSettings.for_arm(arm).brake_damping); the default C_b = "
                    f"{BRAKE_DAMPING} is the paper's three-joint arm's"
                )
            damping = BRAKE_DAMPING
        c_b = as_vector("damping", damping, arm.n)
        limits = arm.torque_limits
        limits = np.where(np.isfinite(limits) & (limits > 0), limits, np.inf)
        if max_timestep is None:
            slope = arm.joint_damping + arm.joint_friction / arm.friction_velocity_scale
            lam = brake_stiffness(arm, c_b + slope if np.any(slope) else c_b, samples=samples, seed=seed)
            max_timestep = 1.0 / lam if lam > 0 else np.inf
        if not np.isfinite(max_timestep):
            max_timestep = 1.0
        return cls(damping=c_b, torque_limits=limits, max_timestep=max_timestep)

    def substeps(self, timestep: float) -> int:
        """Braking substeps per plant step of ``timestep`` [s]."""
        return max(1, int(np.ceil(timestep / self.max_timestep - _RATIO_TOL)))


def brake_stiffness(arm: Arm, damping: ArrayLike, *, samples: int = 256, seed: int = 0) -> float:
    """Largest eigenvalue of ``M(q)^-1 C_b`` [1/s] over a seeded sample of the joint box."""
    c_b = as_vector("damping", damping, arm.n)
    lo = np.maximum(arm.lower_limits, -np.pi)
    hi = np.minimum(arm.upper_limits, np.pi)
    qs = np.random.default_rng(seed).uniform(lo, hi, size=(as_count("samples", samples), arm.n))
    root = np.sqrt(c_b)
    worst = 0.0
    for q in qs:  # eigenvalues of the symmetric C_b^1/2 M^-1 C_b^1/2
        sym = root[:, None] * np.linalg.inv(arm.mass_matrix(q)) * root[None, :]
        worst = max(worst, float(np.linalg.eigvalsh(sym)[-1]))
    return worst
