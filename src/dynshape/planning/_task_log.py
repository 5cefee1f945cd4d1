"""The task planner's search log (:mod:`~dynshape.planning.task_planner`): every evaluation, the best,
and what the closest infeasible candidates broke."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["duration_curve"]

Array = NDArray[np.float64]


class _Log:
    """Every evaluation of a search, and the best one (shared by its stages)."""

    def __init__(self) -> None:
        self.history: list[list[float]] = []
        self.value = -np.inf
        self.best: dict | None = None
        #: the smallest total violation seen, and what made it up; the same among the candidates
        #: that kept the joint and velocity limits and the run-up
        self.least: tuple[float, dict[str, float]] = (np.inf, {})
        self.least_deep: tuple[float, dict[str, float]] = (np.inf, {})

    def reason(self) -> str:
        """Why no candidate was feasible: the constraints the closest one broke, and, where some kept
        the joint and velocity limits and the run-up, what the closest of those broke."""
        def parts(broken: dict[str, float]) -> str:
            return ", ".join(f"{name} ({value:.3g})"
                             for name, value in sorted(broken.items(), key=lambda kv: -kv[1]))

        if not self.least[1]:
            return "no candidate could be evaluated"
        out = f"the closest of {len(self.history)} candidates breaks: {parts(self.least[1])}"
        if self.least_deep[1] and self.least_deep[1] != self.least[1]:
            out += (f"; of those that keep the joint and velocity limits and the run-up, the closest "
                    f"breaks: {parts(self.least_deep[1])}")
        return out


def duration_curve(history: Array, dt: float) -> Array:
    """The best predicted success the search found at each duration (D, 2): T [s], P(success)."""
    ok = history[:, 5] == 0
    if not np.any(ok):
        return np.zeros((0, 2))
    T, success = history[ok, 0], history[ok, 4]
    bins = np.round(T / (10 * dt)) * 10 * dt
    keys = np.unique(bins)
    return np.array([[k, success[bins == k].max()] for k in keys])

