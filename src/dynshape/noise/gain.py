"""The per-trial torque gain error (:class:`GainError`) and sums of models (:class:`NoiseSum`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynshape.errors import InvalidInputError
from dynshape.noise.base import MAX_GAIN_SPREAD, Array, NoiseModel, _frozen_vector, _values
from dynshape.validation import as_count

__all__ = ["GainError", "NoiseSum", "noise_parts"]


@dataclass(frozen=True)
class GainError(NoiseModel):
    """A torque gain error: tau_applied = (1 + delta_i) tau_nominal,i, delta_i ~ N(0, s_i^2), drawn
    once per trial (the first n draws of its generator) and held for the whole trial.

    It acts on the nominal command only: from a trial's brake trigger on, the braking damper replaces
    the nominal command and applies without a gain error. Its :meth:`NoiseModel.sample` is
    ``delta * torque`` (the form before braking); the engines take ``delta`` apart
    (:meth:`NoiseModel.sample_parts`).

    Parameters
    ----------
    spread
        s (n,), the relative standard deviation of each joint's gain (0.05: 5 %), each in [0, 1].
    """

    spread: Array

    def __post_init__(self) -> None:
        spread = _frozen_vector("spread", self.spread, "(relative)", MAX_GAIN_SPREAD)
        object.__setattr__(self, "spread", spread)

    @classmethod
    def isotropic(cls, spread: float, n: int) -> GainError:
        """The same relative spread on all ``n`` joints."""
        return cls(np.full(as_count("n", n), float(spread)))

    @property
    def n(self) -> int:
        return int(self.spread.size)

    @property
    def uses_torque(self) -> bool:
        return True

    @property
    def gain_spread(self) -> Array:
        return self.spread

    def step_std(self, torque: Array, step: float) -> Array:
        return np.zeros((0, self.n))

    def _sample_torque(self, rng: np.random.Generator, n_steps: int, step: float, torque: Array) -> Array:
        return np.zeros((n_steps, self.n))

    def summary(self) -> str:
        return f"torque gain error s = {_values(self.spread)} (relative, per trial)"

    def describe(self) -> dict[str, object]:
        return {"kind": "gain-error", "spread": self.spread.tolist(), "on": "nominal command, not the brake"}


@dataclass(frozen=True, init=False)
class NoiseSum(NoiseModel):
    """The sum of independent noise models: at most one :class:`GainError` and at most one per-step
    model (e.g. :class:`SignalDependentNoise` + :class:`GainError`).

    A trial draws in a fixed order, whatever the order given: the gain error's delta first, then the
    per-step model's stream (what the compiled engine draws in its kernel); :attr:`models` is in that
    order. Two per-step Gaussian models of one period are one model (their variances add: a white
    noise plus a signal-dependent noise is a signal-dependent noise with that floor), two gain errors
    one gain error (spreads in quadrature); give that one.

    Examples
    --------
    >>> total = NoiseSum(SignalDependentNoise([0.0] * 3, [0.2] * 3), GainError.isotropic(0.05, 3))
    >>> [m["kind"] for m in total.describe()["models"]]
    ['gain-error', 'signal-dependent']
    """

    models: tuple[NoiseModel, ...]

    def __init__(self, *models: NoiseModel) -> None:
        if len(models) == 1 and isinstance(models[0], (tuple, list)):
            models = tuple(models[0])
        if not models:
            raise InvalidInputError("a NoiseSum needs at least one noise model")
        flat: list[NoiseModel] = []
        for m in models:
            if not isinstance(m, NoiseModel):
                raise InvalidInputError(f"a NoiseSum adds NoiseModels, got {type(m).__name__}")
            flat.extend(m.models if isinstance(m, NoiseSum) else (m,))
        if len({m.n for m in flat}) > 1:
            raise InvalidInputError(
                f"the summed models are for different numbers of joints: {[m.n for m in flat]}")
        gains = [m for m in flat if m.gain_spread is not None]
        steps = [m for m in flat if m.gain_spread is None]
        if len(gains) > 1:
            raise InvalidInputError("a NoiseSum takes at most one GainError; give one with the spreads "
                                    "added in quadrature")
        if len(steps) > 1:
            raise InvalidInputError(
                f"a NoiseSum takes at most one per-step noise model, got "
                f"{[type(m).__name__ for m in steps]}; add Gaussian ones into one (a white noise plus a "
                "signal-dependent one is a SignalDependentNoise whose floor is the white noise's variance)")
        object.__setattr__(self, "models", tuple(gains + steps))

    @property
    def gain(self) -> NoiseModel | None:
        """The gain error, or ``None``."""
        return self.models[0] if self.models[0].gain_spread is not None else None

    @property
    def stream(self) -> NoiseModel | None:
        """The per-step model, or ``None``."""
        last = self.models[-1]
        return last if last.gain_spread is None else None

    @property
    def n(self) -> int:
        return self.models[0].n

    @property
    def uses_torque(self) -> bool:
        return any(m.uses_torque for m in self.models)

    @property
    def gain_spread(self) -> Array | None:
        return None if self.gain is None else self.gain.gain_spread

    @property
    def period(self) -> float | None:
        """The per-step model's sample period [s], or ``None``."""
        return getattr(self.stream, "period", None)

    def step_std(self, torque: Array, step: float) -> Array | None:
        return np.zeros((0, self.n)) if self.stream is None else self.stream.step_std(torque, step)

    def _sample(self, rng: np.random.Generator, n_steps: int, step: float) -> Array:
        return self._sample_torque(rng, n_steps, step, None)

    def _sample_torque(self, rng: np.random.Generator, n_steps: int, step: float,
                       torque: Array | None) -> Array:
        stream = self.stream
        if stream is None:
            return np.zeros((n_steps, self.n))
        if stream.uses_torque:
            return stream._sample_torque(rng, n_steps, step, torque)
        return stream._sample(rng, n_steps, step)

    def summary(self) -> str:
        return " + ".join(m.summary() for m in self.models)

    def describe(self) -> dict[str, object]:
        return {"kind": "sum", "models": [m.describe() for m in self.models],
                "draw_order": "gain error first, then the per-step stream"}


def noise_parts(noise: NoiseModel) -> tuple[NoiseModel | None, Array | None]:
    """(the per-step model or ``None``, the gain spread s (n,) or ``None``) of ``noise``."""
    if isinstance(noise, NoiseSum):
        return noise.stream, noise.gain_spread
    if noise.gain_spread is not None:
        return None, noise.gain_spread
    return noise, None
