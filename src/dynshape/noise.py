"""Torque-noise models: the disturbance added to the nominal torque in each noisy trial.

The paper's noise (docs/design.md §4) is :class:`GaussianWhiteNoise`: independent per joint,
a per-sample variance sigma^2 [N^2 m^2] drawn every sample period ``period`` (Delta_n) and held
(zero-order hold). What drives the end-point error is the intensity sigma^2 Delta_n [N^2 m^2 s].

A simulator asks for the noise on its own step grid (step Delta):

- Delta >= Delta_n: the period-averaged form, one independent draw per step with variance
  sigma^2 Delta_n / Delta. This is exactly the average of the Delta / Delta_n held samples inside
  the step when that ratio is an integer; otherwise it keeps the intensity and drops the small
  correlation between neighbouring steps.
- Delta < Delta_n: each sample is held over the steps it covers. When Delta_n / Delta is an
  integer the samples are repeated exactly; otherwise each step gets the exact average of the
  held signal over it.

Randomness is explicit and replayable: trial ``i`` of seed ``s`` draws from its own generator
``np.random.default_rng(np.random.SeedSequence(s, spawn_key=(i,)))``, which is the ``i``-th child
of ``np.random.SeedSequence(s).spawn(...)``. So one trial can be regenerated alone and equals that
trial in any batch. The global ``np.random`` state is never touched. The compiled simulator draws
these same streams inside its kernels (:mod:`dynshape.simulation._rng` reproduces PCG64, SeedSequence
and the ziggurat bit for bit), so both engines see identical noise.

Extension contract
------------------
A noise model is a frozen dataclass deriving from :class:`NoiseModel`. It provides the property
``n`` (number of joints), implements ``_sample(rng, n_steps, step)`` returning an (n_steps, n)
float64 array in [N m] (inputs already validated), and ``describe()`` returning a JSON-ready dict.
The public :meth:`NoiseModel.sample` validates the inputs and the output.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import paper
from dynshape.errors import InvalidInputError
from dynshape.validation import as_count, as_positive, as_vector

__all__ = [
    "DEFAULT_NOISE_PERIOD",
    "MAX_NOISE_PERIOD",
    "MAX_NOISE_VARIANCE",
    "GaussianWhiteNoise",
    "NoiseModel",
    "trial_generator",
    "trial_seed",
]

Array = NDArray[np.float64]

#: Longest noise sample period [s]: one draw per second already holds over a whole swing.
MAX_NOISE_PERIOD = 1.0
#: Largest per-sample variance [N^2 m^2] (a 1e6 N m standard deviation).
MAX_NOISE_VARIANCE = 1e12
#: Default noise sample period Delta_n in [s]: the paper's (0.1 ms; docs/design.md §4).
DEFAULT_NOISE_PERIOD = paper.NOISE_PERIOD
_RATIO_TOL = 1e-9


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError(f"`seed` must be a non-negative integer, got {seed!r}")
    return int(seed)


def trial_seed(seed: int, trial: int) -> np.random.SeedSequence:
    """The seed sequence of trial ``trial`` (0-based) under ``seed``.

    Equal to ``np.random.SeedSequence(seed).spawn(trial + 1)[trial]``.
    """
    return np.random.SeedSequence(_check_seed(seed), spawn_key=(as_count("trial", trial, minimum=0),))


def trial_generator(seed: int, trial: int) -> np.random.Generator:
    """A fresh ``numpy.random.Generator`` for trial ``trial`` under ``seed``."""
    return np.random.default_rng(trial_seed(seed, trial))


class NoiseModel(ABC):
    """A torque disturbance sampled on a simulator's step grid (see the module's contract)."""

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    def sample(self, rng: np.random.Generator, n_steps: int, step: float) -> Array:
        """Noise torque held over each of ``n_steps`` simulator steps of ``step`` [s].

        Returns
        -------
        numpy.ndarray
            (n_steps, n) in [N m]; row ``s`` is the torque over ``[s * step, (s + 1) * step)``.
        """
        if not isinstance(rng, np.random.Generator):
            raise InvalidInputError(
                f"`rng` must be a numpy.random.Generator, got {type(rng).__name__}"
            )
        steps = as_count("n_steps", n_steps, minimum=0)
        dt = as_positive("step", step)
        out = np.asarray(self._sample(rng, steps, dt), dtype=np.float64)
        if out.shape != (steps, self.n):
            raise InvalidInputError(
                f"{type(self).__name__}._sample returned shape {out.shape}, expected {(steps, self.n)}"
            )
        return out

    def sample_trials(
        self, seed: int, n_steps: int, step: float, *, trials: int, first_trial: int = 0
    ) -> Array:
        """Noise of trials ``first_trial, ..., first_trial + trials - 1`` under ``seed``.

        Each trial draws from :func:`trial_generator`, so the result for one trial does not
        depend on which other trials are drawn with it.

        Returns
        -------
        numpy.ndarray
            (trials, n_steps, n) in [N m], batch axis first.
        """
        count = as_count("trials", trials, minimum=1)
        first = as_count("first_trial", first_trial, minimum=0)
        base = _check_seed(seed)
        out = np.empty((count, as_count("n_steps", n_steps, minimum=0), self.n))
        for b in range(count):
            out[b] = self.sample(trial_generator(base, first + b), n_steps, step)
        return out

    @abstractmethod
    def _sample(self, rng: np.random.Generator, n_steps: int, step: float) -> Array:
        """(n_steps, n) noise torques [N m] for validated inputs."""

    @abstractmethod
    def describe(self) -> dict[str, object]:
        """A JSON-ready description (kind and parameters in SI units)."""


@dataclass(frozen=True)
class GaussianWhiteNoise(NoiseModel):
    """Zero-mean Gaussian white torque noise, independent per joint, zero-order held.

    Parameters
    ----------
    variance
        Per-sample variance sigma^2 (n,) in [N^2 m^2], one per joint, each >= 0.
    period
        Sample period Delta_n in [s], > 0 (default 0.1 ms).

    Examples
    --------
    >>> noise = GaussianWhiteNoise([4.0, 4.0, 4.0])
    >>> noise.sample(np.random.default_rng(0), 300, 1e-3).shape
    (300, 3)
    >>> float(noise.step_variance(1e-3)[0])  # period-averaged: 4 * 0.1 ms / 1 ms
    0.4
    """

    variance: Array
    period: float = DEFAULT_NOISE_PERIOD

    def __post_init__(self) -> None:
        if isinstance(self.variance, (int, float, np.number)) and not isinstance(self.variance, bool):
            raise InvalidInputError(  # the joints' count is not known here (issue 26: a cryptic shape error)
                f"`variance` must hold one value per joint [N^2 m^2], got the single number "
                f"{self.variance!r}; for the same variance on every joint of an n-joint arm use "
                f"GaussianWhiteNoise.isotropic({self.variance!r}, n)")
        var = as_vector("variance", self.variance).copy()
        if var.size == 0:
            raise InvalidInputError("`variance` must have one entry per joint, got none")
        if np.any(var < 0):
            raise InvalidInputError(
                f"`variance` must be >= 0 N^2 m^2 for every joint, got {var.tolist()}"
            )
        var.setflags(write=False)
        object.__setattr__(self, "variance", var)
        period = as_positive("period", self.period)
        if period > MAX_NOISE_PERIOD:
            raise InvalidInputError(f"`period` must be at most {MAX_NOISE_PERIOD:g} s, got {period:g} s")
        if np.any(var > MAX_NOISE_VARIANCE):
            raise InvalidInputError(
                f"`variance` must be at most {MAX_NOISE_VARIANCE:g} N^2 m^2 per joint, got {var.tolist()}")
        object.__setattr__(self, "period", period)

    @classmethod
    def isotropic(
        cls, variance: float, n: int, *, period: float = DEFAULT_NOISE_PERIOD
    ) -> GaussianWhiteNoise:
        """The same variance [N^2 m^2] on all ``n`` joints."""
        return cls(np.full(as_count("n", n), float(variance)), period=period)

    @classmethod
    def for_joints(
        cls, variance: ArrayLike, n: int, *, period: float = DEFAULT_NOISE_PERIOD
    ) -> GaussianWhiteNoise:
        """``variance`` [N^2 m^2] as one value for all ``n`` joints or one per joint (raises naming
        ``noise_variance`` otherwise)."""
        var = np.atleast_1d(np.asarray(variance, dtype=float))
        if var.size == 1:
            var = np.full(as_count("n", n), float(var[0]))
        if var.ndim != 1 or var.size != n:
            raise InvalidInputError(f"`noise_variance` needs 1 or {n} values, got {var.size}")
        return cls(var, period=period)

    @property
    def n(self) -> int:
        return int(self.variance.size)

    @property
    def intensity(self) -> Array:
        """sigma^2 Delta_n (n,) in [N^2 m^2 s]: what drives the error."""
        return self.variance * self.period

    def step_variance(self, step: float) -> Array:
        """Variance (n,) [N^2 m^2] of the noise on a grid of ``step`` [s] when ``step >= period``.

        For ``step < period`` the held samples keep their variance sigma^2 (averaging over a step
        that straddles two samples lowers it slightly).
        """
        dt = as_positive("step", step)
        return self.variance * min(1.0, self.period / dt)

    def _sample(self, rng: np.random.Generator, n_steps: int, step: float) -> Array:
        std = np.sqrt(self.variance)
        if step >= self.period * (1.0 - _RATIO_TOL):
            return rng.standard_normal((n_steps, self.n)) * np.sqrt(self.step_variance(step))
        ratio = self.period / step
        whole = round(ratio)
        if abs(ratio - whole) < _RATIO_TOL * ratio:
            count = -(-n_steps // whole)
            held = rng.standard_normal((count, self.n)) * std
            return np.repeat(held, whole, axis=0)[:n_steps]
        # Exact step averages of the held signal through its running integral.
        count = int(np.ceil(n_steps * step / self.period)) + 1
        samples = rng.standard_normal((count, self.n)) * std
        cum = np.vstack([np.zeros((1, self.n)), np.cumsum(samples, axis=0) * self.period])
        edges = np.arange(n_steps + 1) * step
        idx = np.minimum(np.floor(edges / self.period).astype(int), count - 1)
        integral = cum[idx] + (edges - idx * self.period)[:, None] * samples[idx]
        return np.diff(integral, axis=0) / step

    def describe(self) -> dict[str, object]:
        return {
            "kind": "gaussian-white",
            "variance_N2m2": self.variance.tolist(),
            "period_s": self.period,
            "intensity_N2m2s": self.intensity.tolist(),
        }


def as_noise(noise: NoiseModel | None, n: int) -> NoiseModel | None:
    """Check that ``noise`` is ``None`` or a :class:`NoiseModel` for ``n`` joints."""
    if noise is None:
        return None
    if not isinstance(noise, NoiseModel):
        raise InvalidInputError(
            f"`noise` must be a NoiseModel (e.g. GaussianWhiteNoise) or None, got {type(noise).__name__}"
        )
    if noise.n != n:
        raise InvalidInputError(f"`noise` is for {noise.n} joints, the arm has {n}: give a noise model for "
                                f"{n} joints (e.g. GaussianWhiteNoise.isotropic(variance, {n}))")
    return noise

