"""The result of a Monte Carlo run: an :class:`Ensemble` of noisy trials and its statistics.

Errors are task-point positions minus the nominal position at the same control sample. Statistics
are taken at a recorded time (a control sample); directions are task-space vectors (m,) of any
length, and axes have no sign (angles lie in [0, pi/2]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis import axis_angle
from dynshape.control import Controller
from dynshape.errors import InvalidInputError
from dynshape.model import ModelUncertainty
from dynshape.motion import SampledMotion
from dynshape.noise import NoiseModel, trial_seed
from dynshape.validation import as_vector

if TYPE_CHECKING:
    from dynshape.simulation.brake import Brake

__all__ = ["Ensemble"]

Array = NDArray[np.float64]
_TIME_TOL = 1e-9


@dataclass(frozen=True)
class Ensemble:
    """B noisy trials (open loop or closed) of one nominal torque, recorded at its K control samples.

    Attributes
    ----------
    t
        Sample times (K,) [s].
    q, qd
        Joint positions [rad] and velocities [rad/s], (B, K, n).
    position
        Task-point positions [m], (B, K, m).
    torque
        Joint torque the plant applied over each plant step [N m], (B, S, n),
        S = (K - 1) * control_period / timestep.
    nominal
        The nominal torque the trials replayed.
    nominal_position
        The nominal task-point positions (K, m) [m] (forward kinematics of ``nominal.q``).
    timestep
        Plant step [s].
    seed
        The run's seed; trial ``trial_ids[b]`` drew its noise from
        ``noise.trial_generator(seed, trial_ids[b])``.
    trial_ids
        Index of each trial under ``seed`` (B,).
    noise
        The noise model (``None``: noise-free).
    engine
        Name of the rollout engine that produced the trials.
    brake, brake_times
        The braking damper (or ``None``) and each trial's trigger time (B,) [s], ``inf`` = never.
    scene_state
        State of the scene's extra bodies (B, K, e) (a ball: qpos then qvel), or ``None``.
    limit_crossed
        (B,) bool: whether the trial had a joint past its limits after a plant step
        (:attr:`~dynshape.simulation.base.Rollout.limit_crossed`; in the compiled engine such a
        trial went on through the limit, in MuJoCo it was stopped there), or ``None`` (not reported).
    model_error
        The model error each trial drew its own plant from (``None``: every trial simulated the arm);
        trial ``trial_ids[b]``'s plant is ``model_error.draw(arm, seed, trial_ids[b])``.
    controller
        The feedback controller the trials ran (:class:`~dynshape.control.Controller`; trial
        ``trial_ids[b]`` drew its measurement noise from ``measurement_seed(seed, trial_ids[b])``), or
        ``None``: open loop.

    All arrays are read-only.
    """

    t: Array
    q: Array
    qd: Array
    position: Array
    torque: Array
    nominal: SampledMotion
    nominal_position: Array
    timestep: float
    seed: int
    trial_ids: NDArray[np.int64]
    noise: NoiseModel | None
    engine: str
    brake: Brake | None = None
    brake_times: Array | None = None
    scene_state: Array | None = None
    limit_crossed: NDArray[np.bool_] | None = None
    model_error: ModelUncertainty | None = None
    controller: Controller | None = None

    def __post_init__(self) -> None:
        b, k, n = self.q.shape
        m = self.position.shape[-1]
        times = np.full(b, np.inf) if self.brake_times is None else np.asarray(self.brake_times)
        object.__setattr__(self, "brake_times", times)
        shapes = {
            "t": (k,), "qd": (b, k, n), "position": (b, k, m), "nominal_position": (k, m),
            "trial_ids": (b,), "brake_times": (b,),
        }
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise InvalidInputError(f"`{name}` must have shape {shape}, got {getattr(self, name).shape}")
        if self.torque.ndim != 3 or self.torque.shape[0] != b or self.torque.shape[2] != n:
            raise InvalidInputError(f"`torque` must have shape ({b}, S, {n}), got {self.torque.shape}")
        if self.limit_crossed is not None:
            crossed = np.array(self.limit_crossed, dtype=bool)
            if crossed.shape != (b,):
                raise InvalidInputError(f"`limit_crossed` must have shape ({b},), got {crossed.shape}")
            object.__setattr__(self, "limit_crossed", crossed)
            crossed.setflags(write=False)
        for name in ("t", "q", "qd", "position", "torque", "nominal_position", "trial_ids", "brake_times"):
            getattr(self, name).setflags(write=False)

    # -- sizes and lookup -------------------------------------------------------------------
    @property
    def trials(self) -> int:
        """Number of trials B."""
        return int(self.q.shape[0])

    @property
    def samples(self) -> int:
        """Number of recorded samples K."""
        return int(self.t.shape[0])

    def trial_seed(self, index: int) -> np.random.SeedSequence:
        """The seed sequence of the trial in row ``index`` (0 <= index < B)."""
        if not 0 <= int(index) < self.trials:
            raise InvalidInputError(f"`index` must be in [0, {self.trials - 1}], got {index}")
        return trial_seed(self.seed, int(self.trial_ids[int(index)]))

    def sample_index(self, t: float) -> int:
        """Index k of the recorded sample at time ``t`` [s] (must be on the control grid)."""
        tv = float(np.asarray(t, dtype=float))
        k = int(np.argmin(np.abs(self.t - tv)))
        period = self.nominal.control_period
        if not abs(self.t[k] - tv) <= _TIME_TOL + 1e-6 * period:
            raise InvalidInputError(
                f"`t` = {tv:g} s is not a recorded sample; samples run from {self.t[0]:g} s to "
                f"{self.t[-1]:g} s every {period:g} s"
            )
        return k

    # -- errors -----------------------------------------------------------------------------
    def errors(self) -> Array:
        """Position errors (B, K, m) [m]: trial minus nominal position."""
        return self.position - self.nominal_position[None]

    def errors_at(self, t: float) -> Array:
        """Position errors (B, m) [m] at time ``t``."""
        k = self.sample_index(t)
        return self.position[:, k] - self.nominal_position[k]

    def mean(self, t: float) -> Array:
        """Mean task-point position (m,) [m] over the trials at time ``t``."""
        return self.position[:, self.sample_index(t)].mean(axis=0)

    def covariance(self, t: float) -> Array:
        """Sample covariance (m, m) [m^2] of the task-point position at time ``t`` (needs B >= 2)."""
        if self.trials < 2:
            raise InvalidInputError(f"a covariance needs at least 2 trials, the ensemble has {self.trials}")
        return np.atleast_2d(np.cov(self.errors_at(t), rowvar=False))

    def principal_axis(self, t: float) -> Array:
        """Unit eigenvector (m,) of the largest eigenvalue of :meth:`covariance` at ``t``.

        Its sign is fixed so that its largest-magnitude component is positive.
        """
        _, vecs = np.linalg.eigh(self.covariance(t))
        axis = vecs[:, -1]
        return axis * (1.0 if axis[np.argmax(np.abs(axis))] >= 0 else -1.0)

    def axis_angle(self, t: float, direction: ArrayLike) -> float:
        """Angle [rad] in [0, pi/2] between :meth:`principal_axis` at ``t`` and ``direction`` (m,)."""
        return float(axis_angle(self.principal_axis(t), self._direction(direction)))

    def components(self, t: float, direction: ArrayLike) -> tuple[Array, Array]:
        """Each trial's error at ``t`` split along and across ``direction`` (m,).

        Returns
        -------
        along
            Signed component along the unit direction (B,) [m].
        across
            The perpendicular rest of the error (B, m) [m].
        """
        d = self._direction(direction)
        err = self.errors_at(t)
        along = err @ d
        return along, err - along[:, None] * d[None]

    def std_along(self, t: float, direction: ArrayLike) -> float:
        """Standard deviation [m] of the error along ``direction`` at ``t`` (ddof = 1)."""
        along, _ = self.components(t, direction)
        return float(np.std(along, ddof=1)) if self.trials > 1 else 0.0

    def std_across(self, t: float, direction: ArrayLike) -> float:
        """Root of the total variance [m] of the error across ``direction`` at ``t`` (ddof = 1).

        For a planar task this is the standard deviation of the signed perpendicular component.
        """
        _, across = self.components(t, direction)
        if self.trials < 2:
            return 0.0
        return float(np.sqrt(np.sum(np.var(across, axis=0, ddof=1))))

    def describe(self) -> dict[str, object]:
        """A JSON-ready summary of how the ensemble was made."""
        return {
            "trials": self.trials,
            "seed": self.seed,
            "first_trial": int(self.trial_ids[0]),
            "engine": self.engine,
            "timestep_s": self.timestep,
            "control_period_s": self.nominal.control_period,
            "noise": None if self.noise is None else self.noise.describe(),
        }

    def _direction(self, direction: ArrayLike) -> Array:
        d = as_vector("direction", direction, self.position.shape[-1])
        norm = float(np.linalg.norm(d))
        if norm == 0.0:
            raise InvalidInputError("`direction` must be a non-zero vector")
        return d / norm
