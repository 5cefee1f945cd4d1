"""The rollout-engine contract: :class:`RolloutEngine` and what it returns, :class:`Rollout`.

Engines (the MuJoCo plant, :mod:`dynshape.simulation.mujoco_engine`; the compiled simulator,
:mod:`dynshape.simulation.numba_engine`) subclass :class:`RolloutEngine`; the table of engines by name
is :mod:`dynshape.simulation.engines`, and :func:`~dynshape.simulation.monte_carlo.monte_carlo` runs
them.

What a trial applies
--------------------
Over plant step ``s`` (length ``timestep``, which divides the control period) the motors apply
``tau_hold[k] + w[s]``, where ``k`` is the control period containing the step (the controller's
zero-order hold) and ``w`` the noise on the plant-step grid. From the control sample at or after a
trial's brake time the nominal torque is replaced by the braking damper
``-clip(C_b qd, -tau_max, tau_max)``, evaluated continuously on the simulated velocity; the
noise stays (it is the motors' own disturbance, not part of the command; each plant step's noise
is held over that step's braking substeps, which keeps its intensity). A per-trial gain error
``delta`` (B, n) (:class:`~dynshape.noise.GainError`) scales the nominal command only:
``(1 + delta) tau_hold[k] + w[s]`` before the brake trigger, the damper plus ``w`` after it. The
noise models that depend on the torque (:class:`~dynshape.noise.SignalDependentNoise`) are drawn on
the held nominal ``tau_hold`` repeated over the plant steps (:meth:`RolloutEngine.held_torque`),
the same in every engine. The damper is stiff
(``M^-1 C_b`` reaches ~1.7e4 1/s on the reference arm), so braking is integrated with the plant's
integrator at a step of at most :attr:`Brake.max_timestep`, each plant step split into equal
substeps; before the trigger nothing changes.

Under a feedback controller (``controller=``, :class:`~dynshape.control.Controller`; the law is
:mod:`dynshape.control.controller`'s) ``tau_hold[k]`` is replaced by the command c_k, computed at
each control sample k from the measured state: ``(1 + delta) c_k + w[s]`` until the brake trigger,
the damper plus ``w`` after it (no command, no feedback). The hooks receive the law's inputs as
``TrialStart.feedback`` (:class:`~dynshape.simulation.feedback.Feedback`); ``None`` is open loop,
today's trials bit for bit.

Extension contract (engines)
----------------------------
A subclass of :class:`RolloutEngine` sets the class attribute ``name``, calls
``super().__init__(arm, timestep=...)`` and implements the private hook ``_rollout`` (validated
inputs in, a :class:`Rollout` out; see its docstring). It may also override ``_rollout_sampled`` to
draw the noise alongside the integration (the default draws it whole, then calls ``_rollout``). The
public :meth:`RolloutEngine.rollout` and :meth:`RolloutEngine.rollout_sampled` validate the inputs
once, into one :class:`TrialStart`, and check the result (shapes, divergence) once; an engine never
re-implements them. An engine that simulates each trial's own plant (``TrialStart.plant``, a
model-error ensemble, docs/design.md §8) sets ``per_trial_plants = True``; the others are refused one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.control import Controller
from dynshape.control.controller import as_controller
from dynshape.dynamics.friction import check_friction_step
from dynshape.errors import InvalidInputError, SimulationError
from dynshape.model import Arm, ModelUncertainty, PlantParameters
from dynshape.model.model_error import as_model_error
from dynshape.motion import SampledMotion
from dynshape.noise import NoiseModel, as_noise
from dynshape.simulation._outputs import check_diverged, checked_buffers, copied_into
from dynshape.simulation._plant_draw import draw_plants
from dynshape.simulation.brake import Brake
from dynshape.simulation.feedback import Feedback
from dynshape.validation import as_array, as_count, as_positive, check_memory

__all__ = ["ProgressCallback", "Rollout", "RolloutEngine", "TrialStart"]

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
        S = (K - 1) * steps per control period (while braking: its value at the step's start);
        ``None`` when the caller did not ask for it (``record_torque=False``).
    scene_state
        State of what a scene adds beyond the arm (e.g. a free ball: its qpos then qvel) at every
        control sample, (B, K, e); ``None`` when the engine simulates the arm alone.
    limit_crossed
        (B,) bool: whether trial b had a joint outside its limits ``[lower, upper]`` (strictly) after
        any plant step (continuous joints never count). The compiled engine has no limits and
        integrates through them; MuJoCo's soft limit constraint acts only once a joint is past its
        limit, so there too a trial that reaches a limit is past it for at least one step. The
        criterion is the same in both engines: the state after every plant step (RK4 stages not
        counted; substeps while braking not counted), compared with the arm's limits, no tolerance.
        ``None`` only from an engine that does not report it.
    """

    q: Array
    qd: Array
    position: Array
    torque: Array | None
    scene_state: Array | None = None
    limit_crossed: NDArray[np.bool_] | None = None

    @classmethod
    def empty(cls, trials: int, samples: int, steps: int, n: int, m: int, *, torque: bool = True) -> Rollout:
        """Uninitialised buffers of B trials for ``out=`` of :meth:`RolloutEngine.rollout`, reused call after
        call (no first touch of fresh pages); torque ``None`` without ``torque``."""
        return cls(q=np.empty((trials, samples, n)), qd=np.empty((trials, samples, n)),
                   position=np.empty((trials, samples, m)),
                   torque=np.empty((trials, steps, n)) if torque else None,
                   limit_crossed=np.zeros(trials, dtype=np.bool_))


@dataclass(frozen=True)
class TrialStart:
    """How each of B trials starts and when it brakes: what an engine's hooks receive, validated.

    Attributes
    ----------
    q0, qd0
        Initial joint positions [rad] and velocities [rad/s], (B, n).
    brake
        The braking damper, or ``None`` (no trial brakes).
    brake_start
        (B,) the control sample from which trial b brakes; K - 1 (the last sample) = never.
    plant
        Each trial's own plant (a batch of B :class:`~dynshape.model.PlantParameters`: a model-error
        ensemble, docs/design.md §8), or ``None``: every trial simulates the engine's arm.
    gain
        (B, n) each trial's relative gain error delta on the command (before braking), or
        ``None`` (none).
    feedback
        The feedback controller's inputs (:class:`~dynshape.simulation.feedback.Feedback`: the law of
        :mod:`dynshape.control.controller`), or ``None``: open loop.
    """

    q0: Array
    qd0: Array
    brake: Brake | None
    brake_start: NDArray[np.int64]
    plant: PlantParameters | None = None
    gain: Array | None = None
    feedback: Feedback | None = None

    @property
    def trials(self) -> int:
        """Number of trials B."""
        return int(self.q0.shape[0])

    def rows(self, lo: int, hi: int) -> TrialStart:
        """Trials ``lo ... hi - 1`` of this start."""
        return TrialStart(q0=self.q0[lo:hi], qd0=self.qd0[lo:hi], brake=self.brake,
                          brake_start=self.brake_start[lo:hi],
                          plant=None if self.plant is None else self.plant.rows(lo, hi),
                          gain=None if self.gain is None else self.gain[lo:hi],
                          feedback=None if self.feedback is None else self.feedback.rows(lo, hi))

    def with_gain(self, gain: Array | None) -> TrialStart:
        """This start with the gain errors ``gain`` (B, n) (or ``None``)."""
        return replace(self, gain=gain)


class RolloutEngine(ABC):
    """Rolls out trials of a nominal torque plus noise, open loop or closed (see the module's contract).

    Parameters
    ----------
    arm
        The robot.
    timestep
        Plant integration step [s]; it must divide the control period.
    """

    name: ClassVar[str] = "abstract"
    #: Whether the hooks simulate each trial's own plant (``TrialStart.plant``).
    per_trial_plants: ClassVar[bool] = False
    #: Whether the hooks write into the buffers given as ``out`` (``torque`` None: not recorded) and check
    #: the states' finiteness themselves; the others return their own arrays, which the base copies.
    writes_out: ClassVar[bool] = False

    def __init__(self, arm: Arm, *, timestep: float) -> None:
        if not isinstance(arm, Arm):
            raise InvalidInputError(f"`arm` must be a dynshape.Arm, got {type(arm).__name__}")
        self._arm = arm
        self._timestep = as_positive("timestep", timestep)
        check_friction_step(arm, self._timestep)  # explicit RK4 on the joint friction (design.md §8)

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

    def plant_steps(self, nominal: SampledMotion) -> int:
        """The number of plant steps S that ``nominal`` spans (after checking it against the arm)."""
        if not isinstance(nominal, SampledMotion):
            raise InvalidInputError(f"`nominal` must be a SampledMotion, got {type(nominal).__name__}")
        if nominal.q.shape[1] != self._arm.n:
            raise InvalidInputError(
                f"the nominal torque has {nominal.q.shape[1]} joints, the arm has {self._arm.n}"
            )
        if nominal.n_steps < 1:
            raise InvalidInputError("a rollout needs a nominal torque of 2 samples or more (one period)")
        return nominal.n_steps * self.steps_per_period(nominal.control_period)

    def held_torque(self, nominal: SampledMotion) -> Array:
        """The held nominal torque on the plant-step grid, (S, n) [N m]: ``tau_hold[k]`` over each plant
        step of control period k (what a torque-dependent noise model is drawn on)."""
        p = self.steps_per_period(nominal.control_period)
        return np.repeat(np.asarray(nominal.tau_hold[:-1], dtype=np.float64), p, axis=0)

    def rollout(
        self,
        nominal: SampledMotion,
        noise: ArrayLike,
        *,
        q0: ArrayLike | None = None,
        qd0: ArrayLike | None = None,
        brake: Brake | None = None,
        brake_times: ArrayLike | None = None,
        gain: ArrayLike | None = None,
        on_progress: ProgressCallback | None = None,
        plants: PlantParameters | None = None,
        controller: Controller | None = None,
        measurement: ArrayLike | None = None,
        record_torque: bool = True,
        out: Rollout | None = None,
    ) -> Rollout:
        """Roll out B trials of ``nominal.tau_hold`` plus ``noise``, open loop or under ``controller``.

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
        gain
            Relative gain error delta per trial (B, n) or one for all (n,): the nominal command is
            ``(1 + delta) tau_hold`` until the brake trigger (:class:`~dynshape.noise.GainError`);
            default none.
        on_progress
            Called with the number of trials finished since the last call.
        plants
            Each trial's own plant, a batch of B :class:`~dynshape.model.PlantParameters` (e.g.
            :meth:`~dynshape.model.ModelUncertainty.draw_trials`); default ``None``: the engine's arm.
        controller
            The controller (:class:`~dynshape.control.Controller`; its law: that module's docstring):
            ``None`` or open loop (default) the plan's torque alone, else its feedback on top of it
            (the gain error then scales the command, the brake replaces it, feedback included).
        measurement
            Explicit standard-normal measurement draws (B, K - 1, 2n) (row k: control sample k, q's n
            then q''s n; times the controller's ``measurement_std``), or ``None``: exact measurements.
        record_torque
            Record the applied torque (default); ``False``: ``torque`` is ``None`` (the hit evaluator
            reads the states and the task point only), which the compiled engine then never stores.
        out
            Buffers to write into (:meth:`Rollout.empty` of this batch, ``torque`` ``None`` exactly
            without ``record_torque``), reused call after call: the result holds them. Default fresh.
        """
        steps = self.plant_steps(nominal)
        w = as_array("noise", noise, shape=(None, steps, self._arm.n))
        if w.shape[0] == 0:
            raise InvalidInputError("`noise` must hold at least one trial (shape (B, S, n), B >= 1)")
        start = self._trial_start(nominal, w.shape[0], q0, qd0, brake, brake_times, plants, controller)
        if measurement is not None:
            if start.feedback is None:
                raise InvalidInputError("`measurement` needs a feedback controller ('pd' or "
                                        "'computed-torque')")
            start = replace(start, feedback=start.feedback.with_measurement(measurement, w.shape[0]))
        if gain is not None:
            g = np.asarray(gain, dtype=np.float64)
            g = as_array("gain", g, shape=(self._arm.n,) if g.ndim == 1 else (w.shape[0], self._arm.n))
            start = start.with_gain(np.ascontiguousarray(np.broadcast_to(g, (w.shape[0], self._arm.n))))
        buffers = self._buffers(out, nominal, w.shape[0], steps, record_torque)
        return self._finish(lambda kw: self._rollout(nominal, w, start, on_progress, **kw), nominal, start,
                            steps, buffers, record_torque)

    def rollout_sampled(
        self,
        nominal: SampledMotion,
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
        model_error: ModelUncertainty | None = None,
        controller: Controller | None = None,
        record_torque: bool = True,
        out: Rollout | None = None,
    ) -> Rollout:
        """:meth:`rollout` of trials ``first_trial ... first_trial + trials - 1`` of ``noise`` under ``seed``.

        Equal to ``rollout(nominal, w, gain=g, ...)`` with ``w, g = noise.sample_trials_parts(seed, S,
        timestep, trials=trials, first_trial=first_trial, torque=held_torque(nominal))``; trial i draws
        from ``trial_generator(seed, i)``. With a ``model_error``, trial i also simulates its own plant,
        ``model_error.draw(arm, seed, i)`` (its own stream: the noise is the same with or without it).
        """
        model = as_noise(noise, self._arm.n)
        if model is None:
            raise InvalidInputError("`noise` must be a NoiseModel; for noise-free trials use rollout()")
        count = as_count("trials", trials, minimum=1)
        first = as_count("first_trial", first_trial, minimum=0)
        as_count("seed", seed, minimum=0)
        steps = self.plant_steps(nominal)
        n = self._arm.n
        check_memory(f"{count} trials x {steps} steps", 8.0 * count * (steps + 1) * (4 * n + 3),
                     hint="ask for fewer trials")
        plants = None
        if as_model_error(model_error) is not None:
            plants = draw_plants(model_error, self._arm, int(seed), trials=count, first_trial=first)
        start = self._trial_start(nominal, count, q0, qd0, brake, brake_times, plants, controller)
        if start.feedback is not None:
            start = replace(start, feedback=start.feedback.drawn(int(seed), first))
        buffers = self._buffers(out, nominal, count, steps, record_torque)
        def run(kw: dict[str, object]) -> Rollout:
            return self._rollout_sampled(nominal, model, int(seed), first, start, on_progress, **kw)

        return self._finish(run, nominal, start, steps, buffers, record_torque)

    # -- validation, once ------------------------------------------------------------------------
    def _trial_start(
        self, nominal: SampledMotion, batch: int, q0: ArrayLike | None, qd0: ArrayLike | None,
        brake: Brake | None, brake_times: ArrayLike | None, plants: PlantParameters | None = None,
        controller: Controller | None = None,
    ) -> TrialStart:
        q_init = self._initial("q0", nominal.q[0] if q0 is None else q0, batch)
        qd_init = self._initial("qd0", nominal.qd[0] if qd0 is None else qd0, batch)
        if not self._arm.within_limits(q_init, tol=1e-6):
            raise InvalidInputError("`q0` must lie within the joint limits")
        if plants is not None:
            if not self.per_trial_plants:
                raise InvalidInputError(f"engine '{self.name}' cannot simulate a plant per trial "
                                        "(a model error)")
            if not isinstance(plants, PlantParameters) or plants.trials is None:
                raise InvalidInputError(f"`plants` must be a batch of PlantParameters (one per trial), "
                                        f"got {type(plants).__name__}")
            if plants.trials != batch or plants.n != self._arm.n:
                raise InvalidInputError(f"`plants` holds {plants.trials} plants of {plants.n} joints; "
                                        f"the rollout has {batch} trials of {self._arm.n} joints")
            if np.any(plants.mass <= 0) or np.any(plants.friction < 0) or np.any(plants.armature < 0):
                raise InvalidInputError("`plants` needs masses > 0, frictions >= 0 and armatures >= 0")
            self._check_plant_steps(plants)
        feedback = Feedback.of(as_controller(controller, self._arm), self._arm, nominal)
        return TrialStart(q0=q_init, qd0=qd_init, brake=brake,
                          brake_start=self._brake_start(nominal, brake, brake_times, batch), plant=plants,
                          feedback=feedback)

    def _check_plant_steps(self, plants: PlantParameters) -> None:
        """:func:`check_friction_step` on the stiffest of the trials' plants, bounded from above: the
        largest Coulomb level and the smallest armature of each joint, the friction and damping scaled up
        by the smallest ratio of a trial's mass or inertia to the arm's (a lighter plant decays faster)."""
        arm = self._arm
        if not (np.any(arm.joint_damping) or np.any(plants.friction)):
            return
        own = PlantParameters.of(arm)
        light = np.min(plants.mass / own.mass)
        traces = np.trace(own.inertia, axis1=-2, axis2=-1)
        if np.any(traces > 0):
            ratio = np.trace(plants.inertia, axis1=-2, axis2=-1)[:, traces > 0] / traces[traces > 0]
            light = min(light, float(np.min(ratio)))
        light = min(light, 1.0)
        worst = arm.with_joint_dynamics(damping=arm.joint_damping / light,
                                        friction=plants.friction.max(axis=0) / light,
                                        armature=plants.armature.min(axis=0))
        check_friction_step(worst, self._timestep)

    def _initial(self, name: str, value: ArrayLike, batch: int) -> Array:
        n = self._arm.n
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidInputError(f"`{name}` must be {n} numbers (one per joint) or a ({batch}, {n}) "
                                    f"array, got {type(value).__name__} {str(value)[:60]!r}") from None
        arr = as_array(name, arr, shape=(n,) if arr.ndim == 1 else (batch, n))
        return np.broadcast_to(arr, (batch, n)).copy()

    def _brake_start(
        self, nominal: SampledMotion, brake: Brake | None, brake_times: ArrayLike | None, batch: int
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

    def _buffers(self, out: Rollout | None, nominal: SampledMotion, batch: int, steps: int,
                 record_torque: bool) -> Rollout | None:
        """The validated ``out`` (or fresh buffers for an engine that writes into them; else ``None``)."""
        k, n, m = nominal.t.shape[0], self._arm.n, self._arm.m
        if out is None:
            return Rollout.empty(batch, k, steps, n, m, torque=record_torque) if self.writes_out else None
        if not isinstance(out, Rollout):
            raise InvalidInputError(f"`out` must be a Rollout (Rollout.empty(...)), got {type(out).__name__}")
        return checked_buffers(out, batch, k, steps, n, m, record_torque)

    def _finish(self, run: Callable[[dict[str, object]], Rollout], nominal: SampledMotion, start: TrialStart,
                steps: int, out: Rollout | None, record_torque: bool) -> Rollout:
        """Run the hook (``run(keywords)``) into ``out`` or its own arrays, checked; without the torque
        when it was not asked for."""
        if self.writes_out:
            return self._checked(run({"out": out}), nominal, start, steps, finite=False)
        res = self._checked(run({}), nominal, start, steps)
        if out is None:
            return res if record_torque else replace(res, torque=None)
        return copied_into(out, res)

    def _checked(self, out: Rollout, nominal: SampledMotion, start: TrialStart, steps: int, *,
                 finite: bool = True) -> Rollout:
        """The hooks' result after the shape and divergence checks (``finite``: whether the states'
        finiteness is checked here; an engine that writes into ``out`` checks it itself)."""
        batch, k, n, m = start.trials, nominal.t.shape[0], self._arm.n, self._arm.m
        for name, shape in (("q", (batch, k, n)), ("qd", (batch, k, n)), ("position", (batch, k, m)),
                            ("torque", (batch, steps, n))):
            arr = getattr(out, name)
            if arr is None and name == "torque":
                continue
            if arr.shape != shape:
                raise SimulationError(f"engine '{self.name}' returned `{name}` {arr.shape}, expected {shape}")
        if out.limit_crossed is not None and (out.limit_crossed.shape != (batch,)
                                              or out.limit_crossed.dtype != np.bool_):
            raise SimulationError(f"engine '{self.name}' returned `limit_crossed` {out.limit_crossed.shape} "
                                  f"{out.limit_crossed.dtype}, expected ({batch},) bool")
        if finite:
            check_diverged(self.name, ~np.all(np.isfinite(out.q), axis=(1, 2))
                           | ~np.all(np.isfinite(out.qd), axis=(1, 2)))
        return out

    # -- the hooks an engine implements ------------------------------------------------------------
    @abstractmethod
    def _rollout(
        self, nominal: SampledMotion, noise: Array, start: TrialStart, on_progress: ProgressCallback | None
    ) -> Rollout:
        """Simulate validated inputs: ``noise`` (B, S, n) [N m] on the plant-step grid, ``start`` of B trials
        (with its gain errors ``start.gain``, applied to the nominal command before the brake trigger).

        Call ``on_progress(count)`` as trials finish, if given.
        """

    def _rollout_sampled(
        self, nominal: SampledMotion, noise: NoiseModel, seed: int, first: int, start: TrialStart,
        on_progress: ProgressCallback | None, **out: Rollout,
    ) -> Rollout:
        """Simulate trials ``first ...`` of ``noise`` under ``seed``; by default drawn whole, then rolled
        (``out``: the buffers, for an engine that ``writes_out``)."""
        steps = nominal.n_steps * self.steps_per_period(nominal.control_period)
        torque = self.held_torque(nominal) if noise.uses_torque else None
        w, gain = noise.sample_trials_parts(seed, steps, self.timestep, trials=start.trials,
                                            first_trial=first, torque=torque)
        return self._rollout(nominal, w, start.with_gain(gain), on_progress, **out)
