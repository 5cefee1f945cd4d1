"""The plant's RK4 step linearised along a nominal (open or closed loop), as a value
(:class:`LinearSteps`; built by :func:`dynshape.analysis.covariance.linearise_steps`, read by the
covariance and the noise's propagation, :mod:`dynshape.analysis._noise_propagation`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError

__all__ = ["LinearSteps"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LinearSteps:
    """The plant's RK4 step linearised along a nominal: S plant steps, K control samples.

    Attributes
    ----------
    timestep
        Plant step h [s]; ``steps_per_sample`` steps make one control period.
    steps_per_sample
        p = control period / h.
    x
        Noise-free states (q, q') the plant reaches at every control sample, (K, 2n) [rad, rad/s].
    F
        df/dx of every plant step, (S, 2n, 2n), S = (K - 1) p.
    G
        df/dtau of every plant step, (S, 2n, n) [per N m].
    loop
        Under a feedback controller its closed loop (``dynshape.analysis._closed_loop.ClosedLoopSteps``:
        the law, the noise-free closed-loop command, the augmented step with its delay and measurement
        states); x, F and G are then the plant's along the closed-loop rollout. ``None``: open loop.
    """

    timestep: float
    steps_per_sample: int
    x: Array
    F: Array
    G: Array
    loop: Any = None

    def __post_init__(self) -> None:
        k, n2 = self.x.shape
        s = (k - 1) * self.steps_per_sample
        if self.F.shape != (s, n2, n2) or self.G.shape != (s, n2, n2 // 2):
            raise InvalidInputError(
                f"inconsistent linearisation shapes x{self.x.shape} F{self.F.shape} G{self.G.shape}"
            )
