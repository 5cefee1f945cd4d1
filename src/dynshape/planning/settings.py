"""The planner's settings: the paper's parameters (section IV-A; DESIGN §4), one frozen value.

The defaults are the paper's values from :mod:`dynshape.paper`, which are the reference arm's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynshape import paper

__all__ = ["DEFAULT_SETTINGS", "MOVING_SPEED", "PlannerSettings"]

#: Task speed [m/s] above which a sample counts as "moving" for the alignment statistics.
MOVING_SPEED = 0.05


@dataclass(frozen=True)
class PlannerSettings:
    """The paper's parameters (section IV-A; DESIGN §4). Angles in [rad], SI units.

    ``eps`` phase-1 threshold; ``step_ratio`` the 1/25 of Delta theta_1 = q/25;
    ``max_iterations`` and ``runs`` of the random search; ``gain`` k_s [N]; ``path_damping``
    C_p diagonal [N m s/rad]; ``max_distance`` phase-2 stop [m]; ``n_via`` via configurations;
    ``brake_damping`` C_b diagonal [N m s/rad]; ``stop_speed`` braking stop [m/s].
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


#: The paper's settings.
DEFAULT_SETTINGS = PlannerSettings()
