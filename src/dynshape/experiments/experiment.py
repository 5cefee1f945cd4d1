"""The hitting experiment of paper section IV-C, simulated: noisy open-loop swings at a ball.

One trajectory's experiment (:func:`run_experiment`):

1. The controller holds the plan's ``tau_hold`` until the nominal hitting time, then sends
   nothing (the arm *coasts*) for a window after it, while the motors' torque noise goes on.
2. The swept bat is checked against the ball by the fast evaluator
   (:func:`dynshape.analysis.hitting.evaluate_hits`): hit or miss, contact time, ball direction, and the
   lateral offset of the ball on the bat face when the face reaches the ball's plane.
3. Braking (saturated ``tau = -C_b qd``) starts per trial at the trigger:
   ``after-hit`` (default) once the bat touched the ball or passed its plane — so it cannot cut a
   late swing short; ``nominal`` at the nominal hitting time, the paper's literal timing, so a late
   arm brakes before it reaches the ball. With ``nominal`` the hits are evaluated on the braked
   motion; with ``after-hit`` braking starts after the outcome is decided.

Every trajectory of a study sees the same noise draws (same seed, same per-trial generators).
How many trials, their seed and the rollout engine travel together as one
:class:`MonteCarloSettings` value.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dynshape import paper
from dynshape.analysis.bat import BatBall
from dynshape.analysis.hitting import HitOutcome, evaluate_hits_at
from dynshape.control import Controller, as_controller
from dynshape.errors import InvalidInputError
from dynshape.model import Arm, ModelUncertainty
from dynshape.model.model_error import as_model_error
from dynshape.motion import COAST_WINDOW, SampledMotion
from dynshape.noise import NoiseModel
from dynshape.planning import HittingPlan, PlannerSettings
from dynshape.simulation.base import RolloutEngine
from dynshape.simulation.brake import Brake
from dynshape.simulation.engines import DEFAULT_ENGINE, check_engine_name
from dynshape.simulation.ensemble import Ensemble
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE
from dynshape.validation import as_count

__all__ = [
    "BRAKE_TRIGGERS",
    "DEFAULT_MONTE_CARLO",
    "ExperimentResult",
    "MonteCarloSettings",
    "coasting_outcome",
    "ensemble_outcome",
    "outcome_stats",
    "run_experiment",
]

Array = NDArray[np.float64]

#: Accepted braking triggers.
BRAKE_TRIGGERS = ("after-hit", "nominal")


#: Most noisy trials per trajectory a Monte Carlo run accepts (the paper uses 50, section II-B 2000).
MAX_TRIALS = 1_000_000
#: Most Monte Carlo threads one may ask for (issue 26: no bound let 10^9 threads be asked for).
MAX_THREADS = 256

@dataclass(frozen=True)
class MonteCarloSettings:
    """How a set of noisy trials is run: how many, their seed, and the rollout engine.

    Attributes
    ----------
    trials
        Number of trials, >= 1.
    seed
        Seed of the per-trial noise generators, >= 0 (trial ``i`` sees the same draws whatever
        the plan, so every trajectory run with one value sees the same noise).
    engine
        Rollout engine name (one of :data:`~dynshape.simulation.engines.ENGINES`; default
        :data:`~dynshape.simulation.engines.DEFAULT_ENGINE`) or a built
        :class:`~dynshape.simulation.base.RolloutEngine` (e.g. MuJoCo with a scene).
    threads
        Worker threads of a named engine (default None: the engine's own, see
        :func:`~dynshape.simulation.monte_carlo.monte_carlo`); the trials are the same on any count.
        A built engine has its own.
    model_error
        A :class:`~dynshape.model.ModelUncertainty`: every trial simulates its own plant, drawn from
        it under ``seed`` (docs/design.md §8); default ``None``: every trial simulates the arm.
    controller
        The :class:`~dynshape.control.Controller` every trial runs (default ``None``: open loop, the
        plan's torque alone).
    """

    trials: int = int(paper.RESULTS["trials"])  # the paper's 50
    seed: int = 0
    engine: str | RolloutEngine = DEFAULT_ENGINE
    threads: int | None = None
    model_error: ModelUncertainty | None = None
    controller: Controller | None = None

    def __post_init__(self) -> None:
        as_count("trials", self.trials, minimum=1, maximum=MAX_TRIALS)
        as_model_error(self.model_error)
        as_controller(self.controller)
        as_count("seed", self.seed, minimum=0)
        if isinstance(self.engine, str):
            check_engine_name(self.engine)
        elif not isinstance(self.engine, RolloutEngine):
            raise InvalidInputError(
                f"`engine` must be an engine name or a RolloutEngine, got {type(self.engine).__name__}"
            )
        if self.threads is not None:
            as_count("threads", self.threads, minimum=1, maximum=MAX_THREADS)
            if not isinstance(self.engine, str):
                raise InvalidInputError("`threads` applies to a named engine; set it on the engine instance")

    @property
    def engine_name(self) -> str:
        """The engine's name (a built engine's ``name``, e.g. ``"mujoco"``)."""
        return self.engine if isinstance(self.engine, str) else self.engine.name

    def with_engine(self, engine: str | RolloutEngine) -> MonteCarloSettings:
        """The same trials and seed on another engine (a built engine keeps its own threads)."""
        return replace(self, engine=engine, threads=self.threads if isinstance(engine, str) else None)


#: 50 trials, seed 0, on the default engine.
DEFAULT_MONTE_CARLO = MonteCarloSettings()


@dataclass(frozen=True)
class ExperimentResult:
    """One trajectory's noisy trials at the ball.

    Attributes: ``name``; ``plan`` (the nominal plan); ``ensemble`` (the recorded trials, braking
    included); ``outcome`` (:class:`~dynshape.analysis.hitting.HitOutcome` per trial); ``brake_trigger``.
    """

    name: str
    plan: HittingPlan
    ensemble: Ensemble
    outcome: HitOutcome
    brake_trigger: str

    def stats(self) -> dict[str, object]:
        """Hits, rate, ball-direction and lateral-offset statistics (see :func:`outcome_stats`)."""
        return outcome_stats(self.outcome)


def ensemble_outcome(arm: Arm, geometry: BatBall, ens: Ensemble) -> HitOutcome:
    """The fast evaluator's verdict on every trial of ``ens`` (the bat frames computed trial by trial
    in the evaluator's kernel where they have a compiled form,
    :func:`~dynshape.analysis.hitting.evaluate_hits_at`)."""
    return evaluate_hits_at(arm, geometry, ens.t, ens.q, ens.position)


def coasting_outcome(
    arm: Arm,
    plan: HittingPlan,
    geometry: BatBall,
    noise: NoiseModel | None,
    *,
    mc: MonteCarloSettings = DEFAULT_MONTE_CARLO,
    window: float = COAST_WINDOW,
) -> tuple[Ensemble, HitOutcome]:
    """Trials (``mc``) that coast after the nominal hit, unbraked, and their outcomes.

    With the ``after-hit`` trigger this decides every trial: braking only starts afterwards.
    """
    nominal = plan.coasting(window=window)
    ens = _monte_carlo(arm, nominal, noise, mc)
    return ens, ensemble_outcome(arm, geometry, ens)


def _monte_carlo(arm: Arm, nominal: SampledMotion, noise: NoiseModel | None, mc: MonteCarloSettings,
                 **braking: object) -> Ensemble:
    return monte_carlo(arm, nominal, noise, trials=mc.trials, seed=mc.seed, engine=mc.engine,
                       threads=mc.threads, progress=False, model_error=mc.model_error,
                       controller=mc.controller, **braking)  # type: ignore[arg-type]


def run_experiment(
    arm: Arm,
    plan: HittingPlan,
    geometry: BatBall,
    noise: NoiseModel | None,
    *,
    mc: MonteCarloSettings = DEFAULT_MONTE_CARLO,
    brake: Brake | None = None,
    brake_trigger: str = "after-hit",
    window: float = COAST_WINDOW,
    coasting: tuple[Ensemble, HitOutcome] | None = None,
) -> ExperimentResult:
    """Swing ``plan`` ``mc.trials`` times under ``noise`` at the ball of ``geometry``.

    Parameters
    ----------
    arm, plan, geometry, noise
        The robot, the nominal plan, the bat and ball, the torque noise (``None``: noise-free).
    mc
        Number of trials, the seed of their per-trial noise generators, and the rollout engine.
    brake
        The braking damper (default: ``PlannerSettings.for_arm(arm).brake_damping`` — the paper's
        C_b on the reference arm — saturated at the torque limits).
    brake_trigger
        ``'after-hit'`` (default) or ``'nominal'`` (see the module docstring).
    window
        Time recorded after the nominal hit [s].
    coasting
        The result of :func:`coasting_outcome` for these very arguments (same ``arm``, ``plan``,
        ``geometry``, ``noise``, ``mc`` and ``window``), when the caller already has it: the
        ``after-hit`` trigger then reuses it instead of rolling the coasting trials out again
        (``nominal`` does not need it). Only its trial count is checked.
    """
    if brake_trigger not in BRAKE_TRIGGERS:
        raise InvalidInputError(
            f"unknown brake trigger '{brake_trigger}'; choose one of {', '.join(BRAKE_TRIGGERS)}"
        )
    if brake is None:
        brake = Brake.for_arm(arm, PlannerSettings.for_arm(arm).brake_damping)
    brk = brake
    nominal = plan.coasting(window=window)
    if brake_trigger == "nominal":
        ens = _monte_carlo(arm, nominal, noise, mc, brake=brk, brake_times=plan.t_hit)
        outcome = ensemble_outcome(arm, geometry, ens)
    else:
        if coasting is None:
            coasting = coasting_outcome(arm, plan, geometry, noise, mc=mc, window=window)
        elif coasting[1].trials != mc.trials:
            raise InvalidInputError(
                f"`coasting` has {coasting[1].trials} trials, `mc` asks for {mc.trials}"
            )
        outcome = coasting[1]
        trigger = outcome.trigger_time
        trigger = np.where(np.isfinite(trigger), trigger, nominal.t[-1])
        ens = _monte_carlo(arm, nominal, noise, mc, brake=brk, brake_times=trigger)
    return ExperimentResult(name=plan.name, plan=plan, ensemble=ens, outcome=outcome,
                            brake_trigger=brake_trigger)


def outcome_stats(outcome: HitOutcome, tolerance: float = DEFAULT_DIRECTION_TOLERANCE) -> dict[str, object]:
    """JSON-ready statistics: hits, trials, hit_rate, contact_rate, success, success_rate, fouls,
    ball_direction_deg{mean, std, max_abs, within_10}, lateral_offset_mm{mean, std}.

    A hit is a sound first contact, not from behind (:mod:`dynshape.analysis.hitting`); ``contact_rate``
    is the issue's "contact", the share of trials that hit (equal to ``hit_rate``); ``success`` counts
    the hits whose ball leaves within ``tolerance`` [rad] of the desired direction (default ±10°,
    :meth:`~dynshape.analysis.hitting.HitOutcome.success`), ``success_rate`` their share of the trials;
    ``fouls`` counts the trials that touched the ball without a hit (started on it, or touched it first
    from behind; docs/design.md §8).

    ``within_10`` is the share of *hits* whose ball leaves within ±10° of the desired direction
    (in 3-D the angle is unsigned: ``mean`` is the mean deviation). A 3-D paddle's offsets have two
    axes (face, side): ``mean`` is then the distance of the mean offset from the face centre, ``std``
    the root of the total variance, and ``mean_axes`` / ``std_axes`` give both per axis.
    """
    ang = np.rad2deg(outcome.ball_angle[outcome.hit])
    lat = outcome.lateral_offset * 1e3
    lat = lat[np.all(np.isfinite(lat), axis=1)] if lat.ndim == 2 else lat[np.isfinite(lat)]

    def _f(x: float) -> float | None:
        return None if not np.isfinite(x) else float(x)

    success = int(np.count_nonzero(outcome.success(tolerance)))
    return {
        "hits": outcome.hits,
        "trials": outcome.trials,
        "hit_rate": outcome.hit_rate,
        "contact_rate": outcome.hit_rate,
        "success": success,
        "success_rate": success / outcome.trials if outcome.trials else float("nan"),
        "fouls": outcome.fouls,
        "ball_direction_deg": {
            "mean": _f(ang.mean()) if ang.size else None,
            "std": _f(ang.std(ddof=1)) if ang.size > 1 else None,
            "max_abs": _f(np.abs(ang).max()) if ang.size else None,
            "within_10": float(np.mean(np.abs(ang) <= 10.0)) if ang.size else None,
        },
        "lateral_offset_mm": _offset_stats(lat, _f),
    }


def _offset_stats(lat: Array, _f: Callable[[float], float | None]) -> dict[str, object]:
    """Planar offsets (P,): mean and std. 3-D offsets (P, 2) on the paddle's (face, side) axes: the
    distance of the mean offset from the face centre and the root of the total variance, plus both
    per axis (``mean_axes``, ``std_axes``)."""
    if lat.ndim == 1:
        return {"mean": _f(lat.mean()) if lat.size else None,
                "std": _f(lat.std(ddof=1)) if lat.size > 1 else None}
    count = lat.shape[0]
    mean = lat.mean(axis=0) if count else np.full(2, np.nan)
    std = lat.std(axis=0, ddof=1) if count > 1 else np.full(2, np.nan)
    return {
        "mean": _f(float(np.hypot(*mean))) if count else None,
        "std": _f(float(np.hypot(*std))) if count > 1 else None,
        "mean_axes": [_f(float(x)) for x in mean] if count else None,
        "std_axes": [_f(float(x)) for x in std] if count > 1 else None,
    }
