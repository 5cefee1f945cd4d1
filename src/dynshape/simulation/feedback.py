"""A closed-loop rollout's feedback inputs (:class:`Feedback`) and the law in NumPy (:class:`FeedbackLoop`).

The law is :mod:`dynshape.control.controller`'s (docs/design.md §8, "Closed loop"). An engine's hooks
receive it as ``TrialStart.feedback``: the gain table K_k, the desired states x_d, the tracked control
periods, and where each trial's measurement noise comes from (explicit standard-normal draws, or its
stream ``measurement_seed(seed, trial)``, or none). The compiled engine runs the law inside its kernel
(:mod:`dynshape.simulation._feedback_lanes`); :class:`FeedbackLoop` is the same law on a batch of
trials in NumPy, for an engine that steps its plant one control period at a time (the MuJoCo plant).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dynshape.control import Controller
from dynshape.control.controller import measurement_seed
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["Feedback", "FeedbackLoop"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Feedback:
    """What the trials of a closed-loop rollout feed back, validated.

    Attributes
    ----------
    controller
        The controller (a feedback one: ``'pd'`` or ``'computed-torque'``).
    gains
        K_k (R, n, 2n) acting on x_d - y (:meth:`~dynshape.control.Controller.gain_table`; R = 1: one
        for every control sample, else R = K).
    desired
        x_d (K, 2n): the nominal's (q, q') at each sample.
    tracked
        Control periods k = 0 .. tracked - 1 with feedback (:attr:`SampledMotion.tracked_periods`).
    rate_step
        The largest change of the command per control sample (n,) [N m] (inf: none).
    measurement
        Explicit standard-normal measurement draws (B, K - 1, 2n), or ``None``.
    seed
        With no explicit draws, trial ``first + b`` draws from ``measurement_seed(seed, first + b)``;
        ``None`` (and no draws): exact measurements (also when the controller has no measurement noise).
    first
        The first trial's index under ``seed``.
    """

    controller: Controller
    gains: Array
    desired: Array
    tracked: int
    rate_step: Array
    measurement: Array | None = None
    seed: int | None = None
    first: int = 0

    @classmethod
    def of(cls, controller: Controller, arm: Arm, nominal: SampledMotion) -> Feedback | None:
        """The feedback of ``controller`` on ``arm`` along ``nominal`` (``None`` for open loop)."""
        if controller.is_open_loop:
            return None
        controller.check_arm(arm)
        gains = np.ascontiguousarray(controller.gain_table(arm, nominal.q), dtype=np.float64)
        desired = np.ascontiguousarray(np.concatenate([nominal.q, nominal.qd], axis=1), dtype=np.float64)
        return cls(controller=controller, gains=gains, desired=desired, tracked=nominal.tracked_periods,
                   rate_step=controller.rate_step(nominal.control_period))

    @property
    def noisy(self) -> bool:
        """Whether the measurements carry noise (explicit draws or a stream, and a standard deviation)."""
        drawn = self.measurement is not None or self.seed is not None
        return self.controller.has_measurement_noise and drawn

    def with_measurement(self, measurement: Array | None, batch: int) -> Feedback:
        """This feedback with explicit draws ``measurement`` (B, K - 1, 2n), checked."""
        if measurement is None:
            return self
        k, n2 = self.desired.shape
        arr = np.asarray(measurement, dtype=np.float64)
        if arr.shape != (batch, k - 1, n2) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"`measurement` must be finite standard-normal draws of shape "
                                    f"({batch}, {k - 1}, {n2}) (trials, control periods, q then q'), got "
                                    f"shape {arr.shape}")
        return replace(self, measurement=np.ascontiguousarray(arr), seed=None)

    def drawn(self, seed: int, first: int) -> Feedback:
        """This feedback with trial ``first + b`` drawing from ``measurement_seed(seed, first + b)``."""
        return replace(self, measurement=None, seed=int(seed), first=int(first))

    def rows(self, lo: int, hi: int) -> Feedback:
        """Trials ``lo ... hi - 1``."""
        if self.measurement is not None:
            return replace(self, measurement=self.measurement[lo:hi])
        return replace(self, first=self.first + lo)

    def draws(self, batch: int) -> Array | None:
        """The standard-normal measurement draws (batch, K - 1, 2n) in NumPy (explicit, or each trial's
        stream), or ``None`` (exact measurements)."""
        if not self.noisy:
            return None
        if self.measurement is not None:
            return self.measurement
        k, n2 = self.desired.shape
        out = np.empty((batch, k - 1, n2))
        rows = min(self.tracked, k - 1)  # the stream draws one row per tracked sample, in order
        out[:, rows:] = 0.0
        for b in range(batch):
            rng = np.random.default_rng(measurement_seed(self.seed, self.first + b))
            out[b, :rows] = rng.standard_normal((rows, n2))  # row by row, in order
        return out


class FeedbackLoop:
    """The law on a batch of B trials in NumPy, one control sample at a time.

    Parameters
    ----------
    feedback
        The feedback inputs (``feedback.rows`` of the batch).
    hold
        The nominal's held torque (K, n) [N m].
    batch
        B.
    """

    def __init__(self, feedback: Feedback, hold: Array, batch: int) -> None:
        self._fb = feedback
        self._hold = np.asarray(hold, dtype=np.float64)
        self._v = feedback.draws(batch)
        c = feedback.controller
        self._std = np.concatenate([c.measurement_std[0], c.measurement_std[1]])
        self._res = c.resolution
        self._ring: list[Array] = []
        self._cmd = np.repeat(self._hold[:1], batch, axis=0)  # c_{-1}

    def command(self, k: int, q: Array, qd: Array) -> Array:
        """c_k (B, n) [N m] from the state (q, q') (B, n) at control sample k (called for k = 0, 1, ...)."""
        fb = self._fb
        if k >= fb.tracked:
            self._cmd = np.repeat(self._hold[k:k + 1], q.shape[0], axis=0)
            return self._cmd
        n = q.shape[1]
        yq, yqd = q, qd
        if self._v is not None:
            v = self._v[:, k] * self._std
            yq, yqd = q + v[:, :n], qd + v[:, n:]
        res = self._res
        with np.errstate(invalid="ignore", divide="ignore"):
            yq = np.where(res > 0, res * np.round(yq / np.where(res > 0, res, 1.0)), yq)
        y = np.concatenate([yq, yqd], axis=1)
        d = fb.controller.delay
        if k == 0:
            self._ring = [y] * (d + 1)
        self._ring = [*self._ring[1:], y]  # y_{k-d} .. y_k
        gains = fb.gains[k if fb.gains.shape[0] > 1 else 0]
        c = self._hold[k] + (fb.desired[k] - self._ring[0]) @ gains.T
        r = fb.rate_step
        if np.any(np.isfinite(r)):
            c = self._cmd + np.clip(c - self._cmd, -r, r)
        self._cmd = c
        return c
