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

The models (docs/design.md §8; docs/guide/noise.md)
---------------------------------------------------
- :class:`GaussianWhiteNoise`: the paper's additive noise, sigma_i fixed per joint;
  :meth:`GaussianWhiteNoise.per_motor` scales sigma_i with each motor's effort limit.
- :class:`SignalDependentNoise`: sigma_i(t)^2 = sigma_0i^2 + k_i^2 tau_i(t)^2 on the *held nominal*
  torque tau (the plan's command, not the noisy or braking torque), drawn like the white noise: a
  unit stream times the time-varying sigma.
- :class:`GainError`: tau_applied = (1 + delta_i) tau_nominal, delta_i ~ N(0, s_i^2) drawn once per
  trial, on the nominal command only (never on the braking damper, which replaces the nominal
  command from the brake trigger on).
- :class:`NoiseSum`: at most one gain error and one per-step model together.

What one trial draws, in order, from its generator: first the gain error delta (n standard normals
times s), if the model has one; then the per-step stream. A model without a gain error draws only its
stream, so the white noise's streams are the ones it always drew.

Extension contract
------------------
A noise model is a frozen dataclass deriving from :class:`NoiseModel`. It provides the property
``n`` (number of joints), implements ``_sample(rng, n_steps, step)`` returning an (n_steps, n)
float64 array in [N m] (inputs already validated) -- or, for a model that depends on the held
nominal torque, sets ``uses_torque`` and implements ``_sample_torque(rng, n_steps, step, torque)`` --
and ``describe()`` returning a JSON-ready dict. A per-trial gain error is the property
``gain_spread``. The public :meth:`NoiseModel.sample` validates the inputs and the output.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import paper
from dynshape.errors import InvalidInputError
from dynshape.validation import as_array, as_count, as_positive, as_vector

__all__ = [
    "DEFAULT_NOISE_PERIOD",
    "MAX_GAIN_SPREAD",
    "MAX_NOISE_K",
    "MAX_NOISE_PERIOD",
    "MAX_NOISE_VARIANCE",
    "PER_MOTOR_RELATIVE",
    "GainError",
    "GaussianWhiteNoise",
    "NoiseModel",
    "NoiseSum",
    "SignalDependentNoise",
    "TrialNoise",
    "noise_parts",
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
        var = as_vector("variance", self.variance).copy()
        if var.size == 0:
            raise InvalidInputError("`variance` must have one entry per joint, got none")
        if np.any(var < 0):
            raise InvalidInputError(
                f"`variance` must be >= 0 N^2 m^2 for every joint, got {var.tolist()}"
            )
        var.setflags(write=False)
        object.__setattr__(self, "variance", var)
        period = _check_period(self.period)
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

    @classmethod
    def per_motor(
        cls, effort_limits_or_arm: object, relative: float = PER_MOTOR_RELATIVE, *,
        period: float = DEFAULT_NOISE_PERIOD,
    ) -> GaussianWhiteNoise:
        """Per-motor noise: sigma_i = ``relative`` * tau_max,i, so sigma_i^2 = (relative tau_max,i)^2
        [N^2 m^2] (the default 4/60 gives the paper's 16 N^2 m^2 on a 60 N m motor).

        Parameters
        ----------
        effort_limits_or_arm
            The motors' torque limits tau_max (n,) [N m], or an object with ``torque_limits`` (an
            :class:`~dynshape.Arm`: the URDF's ``effort``).
        relative
            sigma_i / tau_max,i, > 0 (dimensionless).
        period
            Sample period [s].

        Raises
        ------
        InvalidInputError
            A limit that is not finite and > 0 (a URDF joint without ``effort``, or with 0): per-motor
            noise needs every motor's limit.
        """
        limits = getattr(effort_limits_or_arm, "torque_limits", effort_limits_or_arm)
        try:
            tau_max = np.atleast_1d(np.asarray(limits, dtype=np.float64))
        except (TypeError, ValueError):
            raise InvalidInputError(f"per-motor noise needs effort limits [N m] or an Arm, got "
                                    f"{type(effort_limits_or_arm).__name__}") from None
        if tau_max.ndim != 1 or tau_max.size == 0:
            raise InvalidInputError(
                f"per-motor noise needs one effort limit per joint, got shape {tau_max.shape}")
        bad = ~(np.isfinite(tau_max) & (tau_max > 0))
        if bad.any():
            raise InvalidInputError(
                f"per-motor noise needs a finite effort limit > 0 N m on every joint, got "
                f"{tau_max.tolist()} (joint {int(np.argmax(bad))}); give the URDF's <limit effort=...> or "
                "an explicit --noise-variance")
        rel = as_positive("relative", relative)
        return cls((rel * tau_max) ** 2, period=period)

    @property
    def n(self) -> int:
        return int(self.variance.size)

    def step_std(self, torque: Array, step: float) -> Array | None:
        if as_positive("step", step) < self.period * (1.0 - _RATIO_TOL):
            return None
        return np.sqrt(self.step_variance(step))[None]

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
        if step >= self.period * (1.0 - _RATIO_TOL):
            return rng.standard_normal((n_steps, self.n)) * np.sqrt(self.step_variance(step))
        std = np.sqrt(self.variance)
        return _held_samples(rng, n_steps, step, self.period, lambda rows: std, self.n)

    def describe(self) -> dict[str, object]:
        return {
            "kind": "gaussian-white",
            "variance_N2m2": self.variance.tolist(),
            "period_s": self.period,
            "intensity_N2m2s": self.intensity.tolist(),
        }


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

    def describe(self) -> dict[str, object]:
        return {
            "kind": "signal-dependent",
            "floor_variance_N2m2": self.floor_variance.tolist(),
            "k": self.k.tolist(),
            "period_s": self.period,
            "on": "held nominal torque",
        }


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

