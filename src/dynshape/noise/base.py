"""The noise-model contract (:class:`NoiseModel`), per-trial generators and the helpers the models share
(see :mod:`dynshape.noise`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import paper
from dynshape.errors import InvalidInputError
from dynshape.validation import as_array, as_count, as_positive, as_vector

__all__ = ["DEFAULT_NOISE_PERIOD", "MAX_GAIN_SPREAD", "MAX_NOISE_K", "MAX_NOISE_PERIOD", "MAX_NOISE_VARIANCE",
           "PER_MOTOR_RELATIVE", "NoiseModel", "TrialNoise", "as_noise", "trial_generator", "trial_seed"]

Array = NDArray[np.float64]

#: Longest noise sample period [s]: one draw per second already holds over a whole swing.
MAX_NOISE_PERIOD = 1.0
#: Largest per-sample variance [N^2 m^2] (a 1e6 N m standard deviation).
MAX_NOISE_VARIANCE = 1e12
#: Default noise sample period Delta_n in [s]: the paper's (0.1 ms; docs/design.md §4).
DEFAULT_NOISE_PERIOD = paper.NOISE_PERIOD
#: The per-motor level: sigma_i = PER_MOTOR_RELATIVE * tau_max,i, the paper's 4 N m standard deviation on
#: its 60 N m middle joint (sigma^2 = 16 N^2 m^2; issue 23).
PER_MOTOR_RELATIVE = 4.0 / 60.0
#: Largest signal-dependent coefficient k (dimensionless: the noise's standard deviation per N m).
MAX_NOISE_K = 100.0
#: Largest relative gain-error spread s (a 100 % standard deviation).
MAX_GAIN_SPREAD = 1.0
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


@dataclass(frozen=True)
class TrialNoise:
    """What one trial draws: the additive torque on the plant-step grid and the gain error.

    Attributes
    ----------
    additive
        (n_steps, n) [N m], applied over each plant step (braking or not).
    gain
        (n,) the relative gain error delta (tau_applied = (1 + delta) tau_nominal before the brake
        trigger), or ``None`` for a model without one.
    """

    additive: Array
    gain: Array | None = None


class NoiseModel(ABC):
    """A torque disturbance sampled on a simulator's step grid (see the module's contract)."""

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @property
    def uses_torque(self) -> bool:
        """Whether a draw needs the held nominal torque (``sample(..., torque=...)``)."""
        return False

    @property
    def gain_spread(self) -> Array | None:
        """The gain error's standard deviation s (n,) (relative), drawn once per trial; ``None``: none."""
        return None

    def step_std(self, torque: Array, step: float) -> Array | None:
        """The standard deviations of this model's per-step stream when it is exactly one scaled
        standard normal per plant step and joint, in (step, joint) order (what the compiled engine
        draws in its kernel): (1, n) for all steps alike, (R, n) for R rows of ``torque`` (the held
        torque of each row, e.g. of each control sample), (0, n) when the model draws nothing per
        step; ``None`` when its draw has another structure (e.g. samples held over several steps)."""
        return None

    def _check_torque(self, torque: ArrayLike | None, steps: int) -> Array | None:
        if torque is None:
            if self.uses_torque:
                raise InvalidInputError(
                    f"{type(self).__name__} depends on the nominal torque: give `torque` ({steps}, {self.n}) "
                    "[N m], the held nominal torque on the plant-step grid")
            return None
        return as_array("torque", torque, shape=(steps, self.n))

    def sample(self, rng: np.random.Generator, n_steps: int, step: float, *,
               torque: ArrayLike | None = None) -> Array:
        """Noise torque held over each of ``n_steps`` simulator steps of ``step`` [s].

        Parameters
        ----------
        rng
            The trial's generator (:func:`trial_generator`).
        n_steps, step
            The plant-step grid: ``n_steps`` steps of ``step`` [s].
        torque
            The held nominal torque (n_steps, n) [N m] on that grid (row ``s`` over step ``s``);
            required when :attr:`uses_torque`, ignored otherwise.

        Returns
        -------
        numpy.ndarray
            (n_steps, n) in [N m]; row ``s`` is the torque over ``[s * step, (s + 1) * step)`` added to
            the nominal command: the per-step stream plus ``delta * torque`` for a gain error (the form
            before any braking; :meth:`sample_parts` keeps the two apart).
        """
        draw = self.sample_parts(rng, n_steps, step, torque=torque)
        if draw.gain is None:
            return draw.additive
        tau = self._check_torque(torque, draw.additive.shape[0])
        return draw.additive + draw.gain * tau

    def sample_parts(self, rng: np.random.Generator, n_steps: int, step: float, *,
                     torque: ArrayLike | None = None) -> TrialNoise:
        """:meth:`sample` with the per-step stream and the per-trial gain error apart (what the
        engines apply: the gain acts on the nominal command, not on the braking damper)."""
        if not isinstance(rng, np.random.Generator):
            raise InvalidInputError(
                f"`rng` must be a numpy.random.Generator, got {type(rng).__name__}"
            )
        steps = as_count("n_steps", n_steps, minimum=0)
        dt = as_positive("step", step)
        tau = self._check_torque(torque, steps)
        spread = self.gain_spread
        gain = None if spread is None else rng.standard_normal(self.n) * spread  # first: the gain error
        out = np.asarray(self._sample_torque(rng, steps, dt, tau) if self.uses_torque
                         else self._sample(rng, steps, dt), dtype=np.float64)
        if out.shape != (steps, self.n):
            raise InvalidInputError(
                f"{type(self).__name__}._sample returned shape {out.shape}, expected {(steps, self.n)}"
            )
        return TrialNoise(out, gain)

    def sample_trials(
        self, seed: int, n_steps: int, step: float, *, trials: int, first_trial: int = 0,
        torque: ArrayLike | None = None,
    ) -> Array:
        """Noise of trials ``first_trial, ..., first_trial + trials - 1`` under ``seed``.

        Each trial draws from :func:`trial_generator`, so the result for one trial does not
        depend on which other trials are drawn with it. ``torque``: as in :meth:`sample`.

        Returns
        -------
        numpy.ndarray
            (trials, n_steps, n) in [N m], batch axis first.
        """
        additive, gain = self.sample_trials_parts(seed, n_steps, step, trials=trials, first_trial=first_trial,
                                                  torque=torque)
        if gain is not None:
            additive += gain[:, None, :] * np.asarray(torque, dtype=np.float64)[None]
        return additive

    def sample_trials_parts(
        self, seed: int, n_steps: int, step: float, *, trials: int, first_trial: int = 0,
        torque: ArrayLike | None = None,
    ) -> tuple[Array, Array | None]:
        """:meth:`sample_trials` apart: the per-step streams (trials, n_steps, n) [N m] and the gain
        errors (trials, n), or ``None`` for a model without one."""
        count = as_count("trials", trials, minimum=1)
        first = as_count("first_trial", first_trial, minimum=0)
        base = _check_seed(seed)
        steps = as_count("n_steps", n_steps, minimum=0)
        tau = self._check_torque(torque, steps)
        out = np.empty((count, steps, self.n))
        gain = None if self.gain_spread is None else np.empty((count, self.n))
        for b in range(count):
            draw = self.sample_parts(trial_generator(base, first + b), steps, step, torque=tau)
            out[b] = draw.additive
            if gain is not None:
                gain[b] = draw.gain
        return out, gain

    def _sample(self, rng: np.random.Generator, n_steps: int, step: float) -> Array:
        """(n_steps, n) noise torques [N m] for validated inputs (a model that ignores the torque)."""
        raise NotImplementedError(f"{type(self).__name__} implements neither _sample nor _sample_torque")

    def _sample_torque(self, rng: np.random.Generator, n_steps: int, step: float, torque: Array) -> Array:
        """(n_steps, n) per-step noise torques [N m] under the held nominal ``torque`` (n_steps, n),
        for validated inputs (a model with :attr:`uses_torque`)."""
        return self._sample(rng, n_steps, step)

    @abstractmethod
    def describe(self) -> dict[str, object]:
        """A JSON-ready description (kind and parameters in SI units)."""

    def summary(self) -> str:
        """One line for a report: the model and its parameters."""
        return str(self.describe().get("kind", type(self).__name__))


def _values(values: Array) -> str:
    """One value when all joints share it, else all of them, in ``g`` format."""
    shown = values[:1] if np.all(values == values[0]) else values
    return ", ".join(f"{v:g}" for v in shown)


def _ms(period: float) -> str:
    return f"{period * 1e3:g} ms"


def _check_period(period: float) -> float:
    value = as_positive("period", period)
    if value > MAX_NOISE_PERIOD:
        raise InvalidInputError(f"`period` must be at most {MAX_NOISE_PERIOD:g} s, got {value:g} s")
    return value


def _frozen_vector(name: str, value: ArrayLike, unit: str, largest: float, size: int | None = None) -> Array:
    """``value`` as a read-only vector of one entry >= 0 [unit] per joint, each at most ``largest``."""
    arr = as_vector(name, value, size).copy()
    if arr.size == 0:
        raise InvalidInputError(f"`{name}` must have one entry per joint, got none")
    if np.any(arr < 0) or np.any(arr > largest):
        raise InvalidInputError(
            f"`{name}` must be in [0, {largest:g}] {unit} for every joint, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _held_samples(rng: np.random.Generator, n_steps: int, step: float, period: float,
                  std: Callable[[Array], Array], n: int) -> Array:
    """The zero-order-held samples of period ``period`` on a grid of ``step`` < ``period`` [s]: sample j
    is ``standard_normal * std(idx_j)``, ``idx_j`` (count,) the plant step where sample j starts
    (the row of the torque that sets its sigma; clipped to the last step), exactly the white noise's
    draws when ``std`` does not depend on the step."""
    ratio = period / step
    whole = round(ratio)
    if abs(ratio - whole) < _RATIO_TOL * ratio:
        count = -(-n_steps // whole)
        held = rng.standard_normal((count, n)) * std(np.arange(count) * whole)
        return np.repeat(held, whole, axis=0)[:n_steps]
    # Exact step averages of the held signal through its running integral.
    count = int(np.ceil(n_steps * step / period)) + 1
    starts = np.floor(np.arange(count) * period / step + _RATIO_TOL).astype(int)
    starts = np.minimum(starts, max(n_steps - 1, 0))
    samples = rng.standard_normal((count, n)) * std(starts)
    cum = np.vstack([np.zeros((1, n)), np.cumsum(samples, axis=0) * period])
    edges = np.arange(n_steps + 1) * step
    idx = np.minimum(np.floor(edges / period).astype(int), count - 1)
    integral = cum[idx] + (edges - idx * period)[:, None] * samples[idx]
    return np.diff(integral, axis=0) / step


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

