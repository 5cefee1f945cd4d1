"""Monte Carlo of noisy open-loop trials: nominal torque in, ensemble out.

:func:`monte_carlo` draws each trial's noise (:mod:`dynshape.noise`, one seeded generator
per trial), hands the nominal torque and the noise to a rollout engine
(:mod:`dynshape.simulation.engines`), and wraps the states it returns into an
:class:`~dynshape.simulation.ensemble.Ensemble`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from dynshape.control import Controller
from dynshape.control.controller import as_controller
from dynshape.errors import InvalidInputError
from dynshape.model import Arm, ModelUncertainty
from dynshape.model.model_error import as_model_error
from dynshape.motion import SampledMotion
from dynshape.noise import NoiseModel, as_noise
from dynshape.progress import Progress
from dynshape.simulation._plant_draw import draw_plants
from dynshape.simulation.base import RolloutEngine
from dynshape.simulation.brake import Brake
from dynshape.simulation.engines import DEFAULT_ENGINE, make_engine
from dynshape.simulation.ensemble import Ensemble
from dynshape.simulation.feedback import Feedback
from dynshape.validation import as_count

__all__ = ["monte_carlo"]


def monte_carlo(
    arm: Arm,
    nominal: SampledMotion,
    noise: NoiseModel | None,
    *,
    trials: int = 50,
    seed: int = 0,
    first_trial: int = 0,
    engine: str | RolloutEngine = DEFAULT_ENGINE,
    threads: int | None = None,
    q0: ArrayLike | None = None,
    qd0: ArrayLike | None = None,
    brake: Brake | None = None,
    brake_times: ArrayLike | None = None,
    progress: bool | None = None,
    model_error: ModelUncertainty | None = None,
    controller: Controller | None = None,
) -> Ensemble:
    """Roll out ``trials`` noisy trials of ``nominal`` (open loop, or under ``controller``) and return their
    ensemble.

    Parameters
    ----------
    arm
        The robot.
    nominal
        Nominal torque from :func:`~dynshape.motion.sample_motion` (K samples).
    noise
        The torque noise, or ``None`` for noise-free trials.
    trials
        Number of trials B >= 1.
    seed
        Seed; trial i draws from ``trial_generator(seed, i)`` (:mod:`dynshape.noise`).
    first_trial
        Index of the first trial: ``trials=1, first_trial=i`` regenerates trial i alone.
    engine
        An engine name from :data:`~dynshape.simulation.engines.ENGINES` (default
        :data:`~dynshape.simulation.engines.DEFAULT_ENGINE`, the compiled simulator) or an engine
        instance.
    threads
        Worker threads for a named engine (default: the engine's own; ``"numba"`` runs on one
        thread, ``"mujoco"`` on every available core).
    q0, qd0, brake, brake_times
        As in :meth:`RolloutEngine.rollout`.
    progress
        Show a progress line on stderr: ``None`` (default) when stderr is a terminal.
    model_error
        A model error (docs/design.md §8): trial i simulates its own plant,
        ``model_error.draw(arm, seed, i)``, drawn from a stream of its own, so that the noise of every
        trial is the one it has without it. Default ``None``: every trial simulates ``arm``.
    controller
        The controller the arm runs (:class:`~dynshape.control.Controller`, its law that module's
        docstring): ``None`` (default) or open loop, the plan's torque alone; a feedback controller's
        measurement noise is drawn per trial from ``measurement_seed(seed, i)``, its own stream (the
        torque noise is the one the trial has open loop).

    Returns
    -------
    Ensemble
        States and task-point positions (B, K, ...) with the seed and per-trial indices.
    """
    count = as_count("trials", trials, minimum=1)
    first = as_count("first_trial", first_trial, minimum=0)
    model = as_noise(noise, arm.n)
    as_model_error(model_error)
    ctl = as_controller(controller, arm)
    if isinstance(engine, RolloutEngine):
        if threads is not None:
            raise InvalidInputError("`threads` applies to a named engine; set it on the instance")
        if engine.arm.joint_names != arm.joint_names or engine.arm.urdf_text != arm.urdf_text:
            raise InvalidInputError("`engine` simulates another arm than `arm`")
        eng = engine
    else:
        eng = make_engine(engine, arm, **({} if threads is None else {"threads": threads}))
    common = {"q0": q0, "qd0": qd0, "brake": brake, "brake_times": brake_times}
    with Progress(count, label=f"{eng.name} rollouts", enabled=progress) as bar:
        if model is None:
            as_count("seed", seed, minimum=0)
            silent = np.zeros((count, eng.plant_steps(nominal), arm.n))
            plants = None if model_error is None else draw_plants(model_error, arm, seed, trials=count,
                                                                  first_trial=first)
            measurement = None
            if ctl.has_measurement_noise:  # the measurement streams still draw
                fb = Feedback.of(ctl, arm, nominal)
                measurement = None if fb is None else fb.drawn(seed, first).draws(count)
            out = eng.rollout(nominal, silent, on_progress=bar.update, plants=plants, controller=ctl,
                              measurement=measurement, **common)
        else:
            out = eng.rollout_sampled(nominal, model, seed=seed, trials=count, first_trial=first,
                                      on_progress=bar.update, model_error=model_error, controller=ctl,
                                      **common)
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
        limit_crossed=out.limit_crossed,
        model_error=model_error,
        controller=None if ctl.is_open_loop else ctl,
    )
