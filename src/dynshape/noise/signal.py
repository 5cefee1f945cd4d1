"""Noise that grows with the command: :class:`SignalDependentNoise`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dynshape.errors import InvalidInputError
from dynshape.noise.base import (
    _RATIO_TOL,
    DEFAULT_NOISE_PERIOD,
    MAX_NOISE_K,
    MAX_NOISE_VARIANCE,
    Array,
    NoiseModel,
    _check_period,
    _frozen_vector,
    _held_samples,
    _ms,
    _values,
)
from dynshape.validation import as_count, as_positive

__all__ = ["SignalDependentNoise"]


@dataclass(frozen=True)
class SignalDependentNoise(NoiseModel):
    """Gaussian torque noise that grows with the command: sigma_i(t)^2 = sigma_0i^2 + k_i^2 tau_i(t)^2.

    ``tau`` is the *held nominal* torque (the plan's command on the plant-step grid, the ``torque``
    of :meth:`NoiseModel.sample`), so the noise does not feed back on itself and the prediction
    stays linear (Todorov 2005's control-dependent noise, on the nominal). The draw is the white
    noise's (:class:`GaussianWhiteNoise` with the same period and step rules), a unit standard
    normal stream times the time-varying sigma:

    - step >= period: one draw per plant step of variance sigma(tau_s)^2 period / step, sigma from
      that step's torque (constant over a step, which lies in one control period);
    - step < period: sample j is held from ``j * period`` on, its sigma read from the torque of the
      plant step in which it starts (held samples keep their sigma even where the command changes
      under them; a step straddling two samples gets the exact average of the held signal).

    Parameters
    ----------
    floor_variance
        sigma_0^2 (n,) [N^2 m^2], each >= 0 (0: no floor).
    k
        The coefficient of variation k (n,), dimensionless (standard deviation per N m of
        command), each >= 0.
    period
        Sample period Delta_n [s] (default 0.1 ms).

    Examples
    --------
    >>> noise = SignalDependentNoise([0.0, 0.0, 0.0], [0.1, 0.1, 0.1])
    >>> torque = np.full((300, 3), 10.0)
    >>> float(noise.variance_at(torque)[0, 0])  # (0.1 * 10 N m)^2
    1.0
    >>> noise.sample(np.random.default_rng(0), 300, 1e-3, torque=torque).shape
    (300, 3)
    """

    floor_variance: Array
    k: Array
    period: float = DEFAULT_NOISE_PERIOD

    def __post_init__(self) -> None:
        floor = _frozen_vector("floor_variance", self.floor_variance, "N^2 m^2", MAX_NOISE_VARIANCE)
        k = _frozen_vector("k", self.k, "(dimensionless)", MAX_NOISE_K)
        if k.size != floor.size:
            raise InvalidInputError(f"`k` has {k.size} entries and `floor_variance` {floor.size}: give one "
                                    "of each per joint")
        object.__setattr__(self, "floor_variance", floor)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "period", _check_period(self.period))

    @classmethod
    def for_joints(cls, floor_variance: ArrayLike, k: ArrayLike, n: int, *,
                   period: float = DEFAULT_NOISE_PERIOD) -> SignalDependentNoise:
        """``floor_variance`` [N^2 m^2] and ``k`` each as one value for all ``n`` joints or one per joint."""
        count = as_count("n", n)
        out = []
        for name, value in (("noise_variance", floor_variance), ("noise_k", k)):
            arr = np.atleast_1d(np.asarray(value, dtype=float))
            if arr.ndim != 1 or arr.size not in (1, count):
                raise InvalidInputError(f"`{name}` needs 1 or {count} values, got {arr.size}")
            out.append(np.broadcast_to(arr, (count,)).copy())
        return cls(out[0], out[1], period=period)

    @property
    def n(self) -> int:
        return int(self.k.size)

    @property
    def uses_torque(self) -> bool:
        return True

    def variance_at(self, torque: ArrayLike) -> Array:
        """sigma^2 (..., n) [N^2 m^2] of one sample under the held torque ``torque`` (..., n) [N m]."""
        tau = np.asarray(torque, dtype=np.float64)
        return self.floor_variance + (self.k * tau) ** 2

    def step_std(self, torque: Array, step: float) -> Array | None:
        if as_positive("step", step) < self.period * (1.0 - _RATIO_TOL):
            return None
        return np.sqrt(self.variance_at(torque) * min(1.0, self.period / step))

    def _sample_torque(self, rng: np.random.Generator, n_steps: int, step: float, torque: Array) -> Array:
        if step >= self.period * (1.0 - _RATIO_TOL):
            scale = self.step_std(torque, step)
            return rng.standard_normal((n_steps, self.n)) * scale
        return _held_samples(rng, n_steps, step, self.period, self._held_std(torque), self.n)

    def _held_std(self, torque: Array) -> Callable[[Array], Array]:
        def std(rows: Array) -> Array:
            return np.sqrt(self.variance_at(torque[rows])) if torque.shape[0] else np.zeros(self.n)
        return std

    def summary(self) -> str:
        return (f"signal-dependent noise sigma^2 = {_values(self.floor_variance)} N^2 m^2 + (k tau)^2, "
                f"k = {_values(self.k)}, every {_ms(self.period)}")

    def describe(self) -> dict[str, object]:
        return {
            "kind": "signal-dependent",
            "floor_variance_N2m2": self.floor_variance.tolist(),
            "k": self.k.tolist(),
            "period_s": self.period,
            "on": "held nominal torque",
        }
