"""Monte Carlo of noisy open-loop trials: nominal torque in, ensemble out.

:func:`monte_carlo` draws each trial's noise (:mod:`dynshape.noise`, one seeded generator per
trial), hands the nominal torque and the noise to a :class:`RolloutEngine`, and wraps the states
it returns into an :class:`~dynshape.ensemble.Ensemble`. The engine is chosen by a parameter:
``"mujoco"`` (:class:`~dynshape.mujoco_engine.MujocoEngine`, the plant) is built in, and other
engines register in :data:`ENGINES`.

What a trial applies
--------------------
Over plant step ``s`` (length ``timestep``, which divides the control period) the motors apply
``tau_hold[k] + w[s]``, where ``k`` is the control period containing the step (the controller's
zero-order hold) and ``w`` the noise on the plant-step grid. From the control sample at or after a
trial's brake time the nominal torque is replaced by the braking damper
``-clip(C_b qd, -tau_max, tau_max)``, evaluated continuously on the simulated velocity; the
noise stays (it is the motors' own disturbance, not part of the command; each plant step's noise
is held over that step's braking substeps, which keeps its intensity). The damper is stiff
(``M^-1 C_b`` reaches ~1.7e4 1/s on the reference arm), so braking is integrated with the plant's
integrator at a step of at most :attr:`Brake.max_timestep`, each plant step split into equal
substeps; before the trigger nothing changes.

Extension contract (engines)
----------------------------
A subclass of :class:`RolloutEngine` sets the class attribute ``name``, calls
``super().__init__(arm, timestep=...)`` and implements ``_rollout`` for validated inputs (see its
docstring), returning a :class:`Rollout`. The public :meth:`RolloutEngine.rollout` validates the
inputs and the result.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.brake import PAPER_BRAKE_DAMPING, Brake, brake_stiffness
from dynshape.ensemble import Ensemble
from dynshape.errors import InvalidInputError, SimulationError
from dynshape.model import Arm
from dynshape.noise import NoiseModel, as_noise
from dynshape.nominal import NominalTorque
from dynshape.progress import Progress
from dynshape.validation import as_array, as_count, as_positive

__all__ = [
    "ENGINES",
    "PAPER_BRAKE_DAMPING",
    "Brake",
    "Rollout",
    "RolloutEngine",
    "brake_stiffness",
    "make_engine",
    "monte_carlo",
]

Array = NDArray[np.float64]
ProgressCallback = Callable[[int], None]

_RATIO_TOL = 1e-9


@dataclass(frozen=True)
class Rollout:
    """What an engine returns for a batch of B trials over K control samples.

    Attributes
    ----------
    q, qd
        Joint positions [rad] and velocities [rad/s] at every control sample, (B, K, n).
    position
        Task-point position [m] at every control sample, (B, K, m).
    torque
        Joint torque [N m] the actuators applied over each plant step, (B, S, n) with
        S = (K - 1) * steps per control period (while braking: its value at the step's start).
    scene_state
        State of what a scene adds beyond the arm (e.g. a free ball: its qpos then qvel) at every
        control sample, (B, K, e); ``None`` when the engine simulates the arm alone.
    """

    q: Array
    qd: Array
    position: Array
    torque: Array
    scene_state: Array | None = None


class RolloutEngine(ABC):
    """Rolls out open-loop trials of a nominal torque plus noise (see the module's contract).

    Parameters
    ----------
    arm
        The robot.
    timestep
        Plant integration step [s]; it must divide the control period.
    """

    name: ClassVar[str] = "abstract"

    def __init__(self, arm: Arm, *, timestep: float) -> None:
        if not isinstance(arm, Arm):
            raise InvalidInputError(f"`arm` must be a dynshape.Arm, got {type(arm).__name__}")
        self._arm = arm
        self._timestep = as_positive("timestep", timestep)

    @property
    def arm(self) -> Arm:
        """The robot this engine simulates."""
        return self._arm

    @property
    def timestep(self) -> float:
        """Plant integration step [s]."""
        return self._timestep

    def steps_per_period(self, control_period: float) -> int:
        """Plant steps per control period; raises if the timestep does not divide it."""
        ratio = as_positive("control_period", control_period) / self._timestep
        whole = round(ratio)
        if whole < 1 or abs(ratio - whole) > _RATIO_TOL * ratio:
            raise InvalidInputError(
                f"the plant timestep {self._timestep:g} s must divide the control period "
                f"{control_period:g} s (e.g. {control_period:g} s or {control_period / 2:g} s)"
            )
        return int(whole)

    def rollout(
        self,
        nominal: NominalTorque,
        noise: ArrayLike,
        *,
        q0: ArrayLike | None = None,
        qd0: ArrayLike | None = None,
        brake: Brake | None = None,
        brake_times: ArrayLike | None = None,
        on_progress: ProgressCallback | None = None,
    ) -> Rollout:
        """Roll out B trials of ``nominal.tau_hold`` plus ``noise``, open loop.

        Parameters
        ----------
        nominal
            The nominal torque (K samples, control period ``nominal.control_period``).
        noise
            Noise torque per plant step (B, S, n) [N m], S = (K - 1) * :meth:`steps_per_period`.
        q0, qd0
            Initial joint positions [rad] / velocities [rad/s], (n,) or (B, n); default the
            nominal's first sample.
        brake
            The braking damper, applied from each trial's ``brake_times``.
        brake_times
            Trigger time per trial (B,) or one for all, in [s]; ``inf`` = never. Braking starts at
            the first control sample at or after it.
        on_progress
            Called with the number of trials finished since the last call.
        """
        arm, n = self._arm, self._arm.n
        steps = self._plant_steps(nominal)
        w = as_array("noise", noise, shape=(None, steps, n))
        batch = w.shape[0]
        if batch == 0:
            raise InvalidInputError("`noise` must hold at least one trial (shape (B, S, n), B >= 1)")
        q_init, qd_init, start = self._trial_inputs(nominal, batch, q0, qd0, brake, brake_times)
        out = self._rollout(nominal, w, q_init, qd_init, brake, start, on_progress)
        k, m = nominal.t.shape[0], arm.m
        for name, shape in (("q", (batch, k, n)), ("qd", (batch, k, n)), ("position", (batch, k, m)),
                            ("torque", (batch, steps, n))):
            arr = getattr(out, name)
            if arr.shape != shape:
                raise SimulationError(f"engine '{self.name}' returned `{name}` {arr.shape}, expected {shape}")
        bad = ~np.all(np.isfinite(out.q), axis=(1, 2)) | ~np.all(np.isfinite(out.qd), axis=(1, 2))
        if bad.any():
            first = int(np.argmax(bad))
            raise SimulationError(
                f"engine '{self.name}': {int(bad.sum())} trial(s) diverged (first: row {first})"
            )
        return out

    def rollout_sampled(
        self,
        nominal: NominalTorque,
        noise: NoiseModel,
        *,
        seed: int,
        trials: int,
        first_trial: int = 0,
        q0: ArrayLike | None = None,
        qd0: ArrayLike | None = None,
        brake: Brake | None = None,
        brake_times: ArrayLike | None = None,
        on_progress: ProgressCallback | None = None,
    ) -> Rollout:
        """:meth:`rollout` of trials ``first_trial ...`` of ``noise`` under ``seed``.

        The default draws ``noise.sample_trials(...)`` whole, then rolls out; an engine may
        override it to draw the same numbers alongside the integration.
        """
        steps = nominal.n_steps * self.steps_per_period(nominal.control_period)
        w = noise.sample_trials(seed, steps, self.timestep, trials=trials, first_trial=first_trial)
        return self.rollout(nominal, w, q0=q0, qd0=qd0, brake=brake, brake_times=brake_times,
                            on_progress=on_progress)

    def _plant_steps(self, nominal: NominalTorque) -> int:
        """Check ``nominal`` against the arm; the number of plant steps S it spans."""
        if not isinstance(nominal, NominalTorque):
            raise InvalidInputError(f"`nominal` must be a NominalTorque, got {type(nominal).__name__}")
        if nominal.q.shape[1] != self._arm.n:
            raise InvalidInputError(
                f"the nominal torque has {nominal.q.shape[1]} joints, the arm has {self._arm.n}"
            )
        return nominal.n_steps * self.steps_per_period(nominal.control_period)

    def _trial_inputs(
        self, nominal: NominalTorque, batch: int, q0: ArrayLike | None, qd0: ArrayLike | None,
        brake: Brake | None, brake_times: ArrayLike | None,
    ) -> tuple[Array, Array, NDArray[np.int64]]:
        """Validated initial states (B, n) each and brake-start samples (B,) for ``batch`` trials."""
        q_init = self._initial("q0", nominal.q[0] if q0 is None else q0, batch)
        qd_init = self._initial("qd0", nominal.qd[0] if qd0 is None else qd0, batch)
        if not self._arm.within_limits(q_init, tol=1e-6):
            raise InvalidInputError("`q0` must lie within the joint limits")
        return q_init, qd_init, self._brake_start(nominal, brake, brake_times, batch)

    def _initial(self, name: str, value: ArrayLike, batch: int) -> Array:
        arr = np.asarray(value, dtype=np.float64)
        n = self._arm.n
        arr = as_array(name, arr, shape=(n,) if arr.ndim == 1 else (batch, n))
        return np.broadcast_to(arr, (batch, n)).copy()

    def _brake_start(
        self, nominal: NominalTorque, brake: Brake | None, brake_times: ArrayLike | None, batch: int
    ) -> NDArray[np.int64]:
        last = nominal.n_steps
        if brake is None:
            if brake_times is not None:
                raise InvalidInputError("`brake_times` needs a `brake` (e.g. Brake.for_arm(arm))")
            return np.full(batch, last, dtype=np.int64)
        if not isinstance(brake, Brake) or brake.n != self._arm.n:
            raise InvalidInputError(f"`brake` must be a Brake for {self._arm.n} joints, got {brake!r}")
        if brake_times is None:
            raise InvalidInputError("a `brake` needs `brake_times` (one per trial or one for all, [s])")
        times = np.asarray(brake_times, dtype=np.float64)
        if times.ndim == 0:
            times = np.full(batch, float(times))
        if times.shape != (batch,) or np.any(np.isnan(times)):
            raise InvalidInputError(
                f"`brake_times` must be one time [s] or {batch} times (inf = never), no NaN; "
                f"got shape {times.shape}"
            )
        rel = (times - nominal.t[0]) / nominal.control_period
        with np.errstate(invalid="ignore"):
            start = np.where(np.isfinite(rel), np.ceil(np.clip(rel, 0, last) - 1e-9), last)
        return start.astype(np.int64)

    @abstractmethod
    def _rollout(
        self,
        nominal: NominalTorque,
        noise: Array,
        q0: Array,
        qd0: Array,
        brake: Brake | None,
        brake_start: NDArray[np.int64],
        on_progress: ProgressCallback | None,
    ) -> Rollout:
        """Simulate validated inputs.

        ``noise`` (B, S, n) [N m] on the plant-step grid; ``q0``, ``qd0`` (B, n);
        ``brake_start`` (B,) the control sample from which trial b brakes (K - 1 = never).
        Call ``on_progress(count)`` as trials finish, if given.
        """


def _mujoco_engine(arm: Arm, **options: object) -> RolloutEngine:
    from dynshape.mujoco_engine import MujocoEngine

    return MujocoEngine(arm, **options)  # type: ignore[arg-type]


def _numba_engine(arm: Arm, **options: object) -> RolloutEngine:
    from dynshape.fast_engine import NumbaEngine

    return NumbaEngine(arm, **options)  # type: ignore[arg-type]


#: Engine factories by name; each takes ``(arm, **options)``.
ENGINES: dict[str, Callable[..., RolloutEngine]] = {"mujoco": _mujoco_engine, "numba": _numba_engine}


def make_engine(name: str, arm: Arm, **options: object) -> RolloutEngine:
    """Build the engine called ``name`` (one of :data:`ENGINES`) for ``arm`` with ``options``."""
    if name not in ENGINES:
        raise InvalidInputError(f"unknown engine '{name}'; choose one of {', '.join(ENGINES)}")
    return ENGINES[name](arm, **options)


def monte_carlo(
    arm: Arm,
    nominal: NominalTorque,
    noise: NoiseModel | None,
    *,
    trials: int = 50,
    seed: int = 0,
    first_trial: int = 0,
    engine: str | RolloutEngine = "mujoco",
    threads: int | None = None,
    q0: ArrayLike | None = None,
    qd0: ArrayLike | None = None,
    brake: Brake | None = None,
    brake_times: ArrayLike | None = None,
    progress: bool | None = None,
) -> Ensemble:
    """Roll out ``trials`` noisy open-loop trials of ``nominal`` and return their ensemble.

    Parameters
    ----------
    arm
        The robot.
    nominal
        Nominal torque from :func:`~dynshape.nominal.nominal_torque` (K samples).
    noise
        The torque noise, or ``None`` for noise-free trials.
    trials
        Number of trials B >= 1.
    seed
        Seed; trial i draws from ``trial_generator(seed, i)`` (:mod:`dynshape.noise`).
    first_trial
        Index of the first trial: ``trials=1, first_trial=i`` regenerates trial i alone.
    engine
        An engine name from :data:`ENGINES` (default ``"mujoco"``) or an engine instance.
    threads
        Worker threads for a named engine (default all available cores).
    q0, qd0, brake, brake_times
        As in :meth:`RolloutEngine.rollout`.
    progress
        Show a progress line on stderr: ``None`` (default) when stderr is a terminal.

    Returns
    -------
    Ensemble
        States and task-point positions (B, K, ...) with the seed and per-trial indices.
    """
    count = as_count("trials", trials, minimum=1)
    first = as_count("first_trial", first_trial, minimum=0)
    model = as_noise(noise, arm.n)
    if isinstance(engine, RolloutEngine):
        if threads is not None:
            raise InvalidInputError("`threads` applies to a named engine; set it on the instance")
        if engine.arm.joint_names != arm.joint_names or engine.arm.urdf_path != arm.urdf_path:
            raise InvalidInputError("`engine` simulates another arm than `arm`")
        eng = engine
    else:
        eng = make_engine(engine, arm, **({} if threads is None else {"threads": threads}))
    if not isinstance(nominal, NominalTorque):
        raise InvalidInputError(f"`nominal` must be a NominalTorque, got {type(nominal).__name__}")
    common = {"q0": q0, "qd0": qd0, "brake": brake, "brake_times": brake_times}
    with Progress(count, label=f"{eng.name} rollouts", enabled=progress) as bar:
        if model is None:
            as_count("seed", seed, minimum=0)
            steps = nominal.n_steps * eng.steps_per_period(nominal.control_period)
            out = eng.rollout(nominal, np.zeros((count, steps, arm.n)), on_progress=bar.update,
                              **common)
        else:
            out = eng.rollout_sampled(nominal, model, seed=seed, trials=count, first_trial=first,
                                      on_progress=bar.update, **common)
    times = np.full(count, np.inf)
    if brake is not None:
        times = np.broadcast_to(np.asarray(brake_times, dtype=float), (count,)).copy()
    return Ensemble(
        t=nominal.t.copy(),
        q=out.q,
        qd=out.qd,
        position=out.position,
        torque=out.torque,
        nominal=nominal,
        nominal_position=arm.position_batch(nominal.q),
        timestep=eng.timestep,
        seed=int(seed),
        trial_ids=np.arange(first, first + count, dtype=np.int64),
        noise=model,
        engine=eng.name,
        brake=brake,
        brake_times=times,
        scene_state=out.scene_state,
    )
