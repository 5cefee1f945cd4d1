"""The planner's settings: the paper's parameters (section IV-A; docs/design.md §4, §7), one frozen value.

The defaults are the paper's values from :mod:`dynshape.paper`, which are the reference arm's.
:meth:`PlannerSettings.for_arm` sizes them for any arm (the rule is in its docstring), and
:meth:`PlannerSettings.check` refuses settings whose per-joint vectors do not fit an arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from dynshape import paper
from dynshape.errors import InvalidInputError

if TYPE_CHECKING:
    from dynshape.model import Arm

__all__ = ["DEFAULT_SETTINGS", "MOVING_SPEED", "REFERENCE_INERTIA_MAXIMA", "REFERENCE_REACH",
           "PlannerSettings"]

#: Task speed [m/s] above which a sample counts as "moving" for the alignment statistics.
MOVING_SPEED = 0.05
#: The reference arm's largest diagonal elements of M(q) [kg m^2] (the paper's Fig. 2 values;
#: docs/design.md §3): the per-joint scale of the paper's damping.
REFERENCE_INERTIA_MAXIMA = (1.880, 0.200, 0.024)
#: The reference arm's reach [m] (three 0.2 m links): the scale of the paper's phase-2 stop distance.
REFERENCE_REACH = 0.6
_DIGITS = 3  # significant digits of the sized values (the paper's own precision)


def _round(x: float) -> float:
    """``x`` to :data:`_DIGITS` significant digits (0 stays 0)."""
    if x == 0.0 or not math.isfinite(x):
        return float(x)
    return float(round(x, _DIGITS - 1 - math.floor(math.log10(abs(x)))))


@dataclass(frozen=True)
class PlannerSettings:
    """The paper's parameters (section IV-A; docs/design.md §4). Angles in [rad], SI units.

    ``eps`` phase-1 threshold; ``step_ratio`` the 1/25 of Delta theta_1 = q/25;
    ``max_iterations`` and ``runs`` of the random search; ``gain`` k_s [N]; ``path_damping``
    C_p diagonal (n,) [N m s/rad]; ``max_distance`` phase-2 stop [m]; ``n_via`` via
    configurations; ``brake_damping`` C_b diagonal (n,) [N m s/rad]; ``stop_speed`` braking
    stop [m/s].

    The defaults are the paper's three-joint reference arm's; for any other arm use
    :meth:`for_arm` (``plan_hit(..., settings=None)`` does).
    """

    eps: float = float(np.deg2rad(paper.EPS_DEG))
    step_ratio: float = paper.STEP_RATIO
    max_iterations: int = 20_000
    runs: int = 8
    gain: float = paper.PATH_GAIN
    path_damping: tuple[float, ...] = paper.PATH_DAMPING
    max_distance: float = paper.MAX_DISTANCE
    n_via: int = paper.N_VIA
    brake_damping: tuple[float, ...] = paper.BRAKE_DAMPING
    stop_speed: float = paper.STOP_SPEED

    @classmethod
    def for_arm(cls, arm: Arm, **overrides: object) -> PlannerSettings:
        """The paper's settings sized for ``arm``; ``overrides`` replace fields afterwards.

        The rule (docs/design.md §7, "Arms other than the reference"):

        - **Damping** (``path_damping`` C_p and ``brake_damping`` C_b, one value per joint): joint
          j of an n-joint arm takes the paper's damping *rate* of the reference joint at the same
          relative place along the chain — reference joint ``round(2 j / (n - 1))`` (shoulder,
          elbow, wrist; ``j = 0`` for one joint) — times its own inertia:
          ``C_j = C_ref,i / Mmax_ref,i * Mmax_j``, where ``Mmax`` is the largest diagonal element
          of M(q) over the joint range (:meth:`~dynshape.model.Arm.mass_matrix_diagonal_maxima`;
          the reference's is :data:`REFERENCE_INERTIA_MAXIMA`). So every joint's damper has the
          paper's time constant ``Mmax / C`` (the braking decays, and is as stiff to integrate, as
          on the reference arm), whatever the arm weighs; the torque limits saturate it.
          The UR5 gets C_b = C_ref/Mmax_ref × Mmax of (shoulder, shoulder, elbow, elbow, wrist,
          wrist) and C_p on its last two joints only, like the paper's wrist-only C_p.
        - ``max_distance`` scales with the arm's reach (:meth:`~dynshape.model.Arm.reach`):
          the same 0.7 of the reach as the paper's 0.42 m of 0.6 m.
        - Everything else (``gain``, ``eps``, ``step_ratio``, ``n_via``, ``stop_speed``, the
          search budget) is the paper's.

        Sized values are rounded to three significant digits (the paper's precision), so the
        reference arm (horizontal or vertical) gets exactly :data:`DEFAULT_SETTINGS`.
        """
        n = arm.n
        mmax = np.asarray(arm.mass_matrix_diagonal_maxima(), dtype=float)
        ref = np.asarray(REFERENCE_INERTIA_MAXIMA)
        idx = [round(2 * j / (n - 1)) if n > 1 else 0 for j in range(n)]
        c_p = np.asarray(paper.PATH_DAMPING) / ref
        c_b = np.asarray(paper.BRAKE_DAMPING) / ref
        _, reach = arm.reach()
        sized = cls(
            path_damping=tuple(_round(c_p[i] * mmax[j]) for j, i in enumerate(idx)),
            brake_damping=tuple(_round(c_b[i] * mmax[j]) for j, i in enumerate(idx)),
            max_distance=_round(paper.MAX_DISTANCE * reach / REFERENCE_REACH),
        )
        return replace(sized, **overrides) if overrides else sized  # type: ignore[arg-type]

    def check(self, arm: Arm) -> PlannerSettings:
        """Return ``self`` if its per-joint vectors fit ``arm``.

        Raises
        ------
        InvalidInputError
            Naming the setting whose length is not ``arm.n``, or a negative damping.
        """
        for name in ("path_damping", "brake_damping"):
            values = np.asarray(getattr(self, name), dtype=float).ravel()
            if values.size != arm.n:
                raise InvalidInputError(
                    f"`{name}` has {values.size} values, the arm has {arm.n} joints; "
                    "use PlannerSettings.for_arm(arm)"
                )
            if not np.all(np.isfinite(values)) or np.any(values < 0):
                raise InvalidInputError(f"`{name}` must be finite and >= 0 N m s/rad, got {values.tolist()}")
        return self


#: The paper's settings (the reference arm's).
DEFAULT_SETTINGS = PlannerSettings()
