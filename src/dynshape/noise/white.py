"""The paper's additive noise: :class:`GaussianWhiteNoise` (and its per-motor form)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dynshape.errors import InvalidInputError
from dynshape.noise.base import (
    _RATIO_TOL,
    DEFAULT_NOISE_PERIOD,
    MAX_NOISE_VARIANCE,
    PER_MOTOR_RELATIVE,
    Array,
    NoiseModel,
    _check_period,
    _held_samples,
    _ms,
    _values,
)
from dynshape.validation import as_count, as_positive, as_vector

__all__ = ["GaussianWhiteNoise"]


@dataclass(frozen=True)
class GaussianWhiteNoise(NoiseModel):
    """Zero-mean Gaussian white torque noise, independent per joint, zero-order held.

    Parameters
    ----------
    variance
        Per-sample variance sigma^2 (n,) in [N^2 m^2], one per joint, each >= 0.
    period
        Sample period Delta_n in [s], > 0 (default 0.1 ms).
    per_motor_relative
        Set by :meth:`per_motor`: the variance is ``(per_motor_relative * tau_max)^2`` (said in
        :meth:`describe` and :meth:`summary`; the draws depend on the variance alone). ``None``: given
        directly.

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
    per_motor_relative: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.variance, (int, float, np.number)) and not isinstance(self.variance, bool):
            raise InvalidInputError(  # the joints' count is not known here (issue 26: a cryptic shape error)
                f"`variance` must hold one value per joint [N^2 m^2], got the single number "
                f"{self.variance!r}; for the same variance on every joint of an n-joint arm use "
                f"GaussianWhiteNoise.isotropic({self.variance!r}, n)")
        if self.per_motor_relative is not None:
            object.__setattr__(self, "per_motor_relative", as_positive("per_motor_relative",
                                                                       self.per_motor_relative))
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
        return cls((rel * tau_max) ** 2, period=period, per_motor_relative=rel)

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
        out: dict[str, object] = {
            "kind": "gaussian-white",
            "variance_N2m2": self.variance.tolist(),
            "period_s": self.period,
            "intensity_N2m2s": self.intensity.tolist(),
        }
        if self.per_motor_relative is not None:
            out["per_motor_relative"] = self.per_motor_relative
        return out

    def summary(self) -> str:
        if self.per_motor_relative is not None:
            return (f"per-motor white noise sigma_i = {self.per_motor_relative:.4g} tau_max,i "
                    f"(sigma^2 = {_values(self.variance)} N^2 m^2) every {_ms(self.period)}")
        return f"white noise sigma^2 = {_values(self.variance)} N^2 m^2 every {_ms(self.period)}"
