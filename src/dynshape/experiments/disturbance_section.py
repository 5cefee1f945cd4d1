"""Reproduce's "real disturbances": which plan wins when the noise is not the paper's.

The paper judges every plan under one noise: additive, isotropic, white (sigma^2 = 16 N^2 m^2 every
0.1 ms) on a perfectly known arm. Under it a faster swing always wins, so a planner told that noise
swings fast. This section (docs/design.md §8 "Real disturbances") plans the paper's task from the
paper plan's start with the duration free in [0.1 s, 0.7 s] twice:

- ``task-additive``: for the hard additive reading (sigma^2 = 16 held 1 ms);
- ``task-signal-dependent``: for motor noise that grows with the command, sigma_i = k |tau_i| with
  k = :data:`HARD_K` and no floor, one draw per 1 ms (the paper plan's mean variance is then about
  ten times the hard reading's);

and judges them, beside the paper's plan (``shaped``) and ``hit-config-only``, under every reading
of :func:`disturbance_readings`: additive (the default and the hard reading), signal-dependent (k
matched so that the paper plan's mean variance equals the default reading's, and the hard k),
per-motor (sigma_i = 4/60 tau_max,i) and a model-error ensemble (masses, inertias and friction off by
up to 10 %, on the default noise). Each cell is simulated (the study's Monte Carlo, the same draws for
every plan of a reading) and predicted (:func:`~dynshape.analysis.predict_hit`); the two task plans'
P(success)-versus-duration curves show where each noise puts its best duration.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.errors import InfeasibleError
from dynshape.experiments.experiment import MonteCarloSettings
from dynshape.experiments.judged import Judged
from dynshape.experiments.parallel import Pending, parallel_map
from dynshape.model import Arm
from dynshape.model.model_error import ModelUncertainty
from dynshape.noise import GaussianWhiteNoise, NoiseModel, SignalDependentNoise
from dynshape.planning import HittingPlan, plan_task
from dynshape.planning.settings import PlannerSettings
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE, HitTask

__all__ = ["DISTURBANCE_PLANS", "HARD_K", "DisturbanceCell", "DisturbanceSection", "Reading",
           "disturbance_jobs", "disturbance_readings", "disturbances", "matched_k", "plan_disturbance_job",
           "submit_cells"]

Array = NDArray[np.float64]
#: The task plans of the section: label -> the reading each is planned for.
DISTURBANCE_PLANS = {"task-additive": "additive, 1 ms", "task-signal-dependent": "signal-dependent, k = 1.23"}
#: The hard signal-dependent coefficient: sigma_i = HARD_K |tau_i| (no floor), one draw per 1 ms.
HARD_K = 1.23
#: The duration window of the section's task plans [s].
WINDOW = (0.1, 0.7)
#: The model-error ensemble judged (relative spreads; friction in N m).
ENSEMBLE_SPEC = "mass=0.1,inertia=0.1,friction=0.3"
_DEFAULT_VARIANCE = 16.0
_DEFAULT_PERIOD = 1e-4
_HARD_PERIOD = 1e-3


@dataclass(frozen=True)
class Reading:
    """One way of disturbing the arm: a torque-noise model and optionally a model-error ensemble."""

    label: str
    noise: NoiseModel
    model_error: ModelUncertainty | None = None

    @property
    def extra(self) -> dict[str, object]:
        """The keyword the Monte Carlo and the prediction take for the ensemble (none without one)."""
        return {} if self.model_error is None else {"model_error": self.model_error}

    def describe(self) -> dict[str, object]:
        """JSON-ready."""
        out: dict[str, object] = {"label": self.label, "noise": self.noise.describe()}
        if self.model_error is not None:
            out["model_error"] = self.model_error.describe()
        return out


@dataclass(frozen=True)
class DisturbanceCell:
    """One plan under one reading: simulated ``contact``/``success`` rates of ``trials`` trials and the
    prediction's ``p_contact``/``p_success``/``valid`` (``reason``: why the plan could not be made)."""

    plan: str
    reading: str
    reason: str = ""
    duration: float = float("nan")
    simulated: dict[str, float] = field(default_factory=dict)
    predicted: dict[str, object] = field(default_factory=dict)

    def summary(self) -> dict[str, object]:
        """JSON-ready."""
        return {"plan": self.plan, "reading": self.reading, "feasible": not self.reason,
                "reason": self.reason or None,
                "duration_s": float(self.duration) if np.isfinite(self.duration) else None,
                "simulated": self.simulated, "predicted": self.predicted}


@dataclass(frozen=True)
class DisturbanceSection:
    """Every plan under every reading (``cells``), the readings, the task plans (label -> plan) and
    their P(success)-versus-duration curves (label -> (D, 2): T [s], best predicted success)."""

    cells: tuple[DisturbanceCell, ...]
    readings: tuple[Reading, ...]
    plans: dict[str, HittingPlan]
    curves: dict[str, Array]
    trials: int
    budget: int | None

    def cell(self, plan: str, reading: str) -> DisturbanceCell:
        """The cell of ``plan`` under ``reading``."""
        return next(c for c in self.cells if c.plan == plan and c.reading == reading)

    def summary(self) -> dict[str, object]:
        """JSON-ready: readings, cells, curves, trials and budget."""
        return {"trials": self.trials, "budget": self.budget, "window_s": list(WINDOW),
                "readings": [r.describe() for r in self.readings],
                "cells": [c.summary() for c in self.cells],
                "duration_curve": {k: v.tolist() for k, v in self.curves.items()}}


def matched_k(plan: HittingPlan, variance: float = _DEFAULT_VARIANCE) -> float:
    """The signal-dependent k whose mean variance over ``plan``'s swing, k^2 mean(tau^2) over its
    joints and its control samples up to the hit, equals ``variance`` [N^2 m^2]."""
    tau = plan.nominal.tau_hold[: plan.hit_index]
    return float(np.sqrt(variance / np.mean(tau**2)))


def disturbance_readings(arm: Arm, shaped: HittingPlan) -> tuple[Reading, ...]:
    """The section's readings for ``arm`` and the paper's plan ``shaped`` (module docs)."""
    n = arm.n
    default = GaussianWhiteNoise.isotropic(_DEFAULT_VARIANCE, n, period=_DEFAULT_PERIOD)
    return (
        Reading("additive", default),
        Reading("additive, 1 ms", GaussianWhiteNoise.isotropic(_DEFAULT_VARIANCE, n, period=_HARD_PERIOD)),
        Reading("signal-dependent, matched",
                SignalDependentNoise(np.zeros(n), np.full(n, matched_k(shaped)), period=_DEFAULT_PERIOD)),
        Reading("signal-dependent, k = 1.23",
                SignalDependentNoise(np.zeros(n), np.full(n, HARD_K), period=_HARD_PERIOD)),
        Reading("per-motor", GaussianWhiteNoise.per_motor(arm, period=_DEFAULT_PERIOD)),
        Reading("model error ±10 %", default, ModelUncertainty.parse(ENSEMBLE_SPEC)),
    )


_Job = tuple[Arm, HittingPlan, str, NoiseModel, int, int, PlannerSettings]


def plan_disturbance_job(job: _Job) -> HittingPlan | str:
    """One task plan (a worker's entry point), or the one-line reason it cannot be made."""
    arm, shaped, name, noise, budget, seed, settings = job
    task = HitTask.for_arm(arm, shaped.target, shaped.hit_velocity, start=shaped.q[0], hit_time_window=WINDOW)
    try:
        plan = plan_task(arm, task, noise, budget=budget, seed=seed, control_period=shaped.control_period,
                         settings=settings, paper=shaped)
    except InfeasibleError as err:
        return str(err)
    return replace(plan, name=name)


def disturbance_jobs(arm: Arm, shaped: HittingPlan, *, seed: int, budget: int | None,
                     settings: PlannerSettings) -> list[_Job]:
    """The section's task plans to make (:func:`plan_disturbance_job`), in :data:`DISTURBANCE_PLANS`'
    order: a function of the paper's plan alone, so a run can start them as soon as it has it."""
    by_label = {r.label: r for r in disturbance_readings(arm, shaped)}
    return [(arm, shaped, name, by_label[label].noise, budget, seed, settings)  # type: ignore[misc]
            for name, label in DISTURBANCE_PLANS.items()]


def _cell_mc(trials: int, seed: int, engine: str, reading: Reading) -> MonteCarloSettings:
    return MonteCarloSettings(trials=trials, seed=seed, engine=engine, model_error=reading.model_error)


def submit_cells(arm: Arm, plans: dict[str, HittingPlan], readings: tuple[Reading, ...], *, trials: int,
                 seed: int, engine: str, judged: Judged) -> None:
    """Start the cells of ``plans`` (name -> plan) under every reading on ``judged``'s pool; pass the same
    ``readings`` and ``judged`` to :func:`disturbances`."""
    for reading in readings:
        for plan in plans.values():
            judged.submit(arm, plan, _bat(arm, plan), reading.noise, _cell_mc(trials, seed, engine, reading))


def disturbances(arm: Arm, shaped: HittingPlan, hit_config_only: HittingPlan, *, trials: int, seed: int,
                 budget: int | None, settings: PlannerSettings, engine: str = "numba",
                 workers: int | None = None, made: Pending[HittingPlan | str] | None = None,
                 judged: Judged | None = None, readings: tuple[Reading, ...] | None = None
                 ) -> DisturbanceSection:
    """The section (module docs): the two task plans (``budget`` predictions each, over the cores),
    then every plan under every reading, ``trials`` Monte Carlo trials seeded by ``seed``.

    ``made``: the task plans already given to a pool (:func:`disturbance_jobs`); the cells of the
    paper's plan and ``hit-config-only`` are judged before they are waited for. ``judged``: the
    verdicts this run has made or started already (shared with the other sections), ``readings``
    :func:`disturbance_readings`' (the objects the verdicts were started with, :func:`submit_cells`)."""
    readings = disturbance_readings(arm, shaped) if readings is None else readings
    judged = Judged() if judged is None else judged
    given = {"shaped": shaped, "hit-config-only": hit_config_only}
    cells: dict[tuple[str, str], DisturbanceCell] = {}
    for reading in readings:  # what needs no task plan first: the task plans may still be planned
        for name, plan in given.items():
            cells[(reading.label, name)] = _judge(arm, plan, name, reading, trials=trials, seed=seed,
                                                  engine=engine, judged=judged)
    if made is None:
        got = parallel_map(plan_disturbance_job, disturbance_jobs(arm, shaped, seed=seed, budget=budget,
                                                                  settings=settings), workers=workers)
    else:
        got = made.result()
    made_by_name = dict(zip(DISTURBANCE_PLANS, got))
    plans = dict(given)
    reasons = {name: got for name, got in made_by_name.items() if isinstance(got, str)}
    plans.update({name: got for name, got in made_by_name.items() if not isinstance(got, str)})
    for reading in readings:
        for name in DISTURBANCE_PLANS:
            if name in reasons:
                cells[(reading.label, name)] = DisturbanceCell(plan=name, reading=reading.label,
                                                               reason=reasons[name])
            else:
                cells[(reading.label, name)] = _judge(arm, plans[name], name, reading, trials=trials,
                                                      seed=seed, engine=engine, judged=judged)
    order = [(reading.label, name) for reading in readings for name in (*given, *DISTURBANCE_PLANS)]
    curves = {name: plans[name].robust.duration_curve for name in DISTURBANCE_PLANS  # type: ignore[union-attr]
              if name in plans}
    task_plans = {name: plans[name] for name in DISTURBANCE_PLANS if name in plans}
    return DisturbanceSection(cells=tuple(cells[k] for k in order), readings=readings, plans=task_plans,
                              curves=curves, trials=trials, budget=budget)


def _bat(arm: Arm, plan: HittingPlan) -> BatBall:
    return plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)


def _judge(arm: Arm, plan: HittingPlan, name: str, reading: Reading, *, trials: int, seed: int,
           engine: str, judged: Judged) -> DisturbanceCell:
    # the study's Monte Carlo of the plan's coasting swing (with the reading's model-error ensemble)
    # and the prediction: the same rollout as any section's of this cell, made once (judged)
    out, pred = judged.get(arm, plan, _bat(arm, plan), reading.noise, _cell_mc(trials, seed, engine, reading))
    success = out.success(DEFAULT_DIRECTION_TOLERANCE)
    simulated = {"trials": out.trials, "contact": out.hit_rate, "success": float(success.mean())}
    predicted = {"p_contact": float(pred.contact_probability), "p_success": float(pred.success_probability),
                 "valid": bool(pred.valid), "flags": list(pred.flags)}
    return DisturbanceCell(plan=name, reading=reading.label, duration=plan.swing_duration,
                           simulated=simulated, predicted=predicted)
