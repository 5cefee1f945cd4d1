"""Reproduce's "the paper's task, held": the task planner under the paper's own task constraints.

The paper's planner chooses where the swing starts (its phase-2 path, 0.42 m behind the hit) and how
long it lasts (0.39 s). Its plan is the reference; the task planner
(:func:`~dynshape.planning.plan_task`) then plans the same target and hitting velocity three ways:

- ``task-held``: from the paper plan's start, in the paper plan's duration;
- ``task-duration-free``: from that start, the duration free in [0.1 s, the paper's];
- ``task-unconstrained``: start and duration free (a run-up of at least 0.10 m).

Each is planned for, and judged under, two readings of the paper's noise: the configured one (the
default, sigma^2 = 16 every 0.1 ms) and the hard one (sigma^2 = 16 held 1 ms). Beside them stand the
paper's plan (``shaped``), ``hit-config-only`` and today's quintic robust plan (``robust``), so
every row is judged on the same noise draws: simulated (contact; success = contact and the ball
within the task's tolerance, ±10°) by the study's Monte Carlo, predicted by
:func:`~dynshape.analysis.predict_hit`, and each task plan checked against MuJoCo's contact.

Planning is the expensive part (the task planner spends ``budget`` predictions per plan): the six
plans are made at once over the cores (:func:`~dynshape.experiments.parallel.parallel_map`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from dynshape import ahead
from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.errors import InfeasibleError
from dynshape.experiments.contact import mujoco_contact
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.experiments.judged import Judged
from dynshape.experiments.parallel import Pending, parallel_map
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan, plan_task
from dynshape.planning.settings import PlannerSettings
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE, HitTask

__all__ = ["TASK_CASES", "TaskRow", "TaskSection", "held_jobs", "held_task", "plan_held_job",
           "submit_rows"]

Array = NDArray[np.float64]
#: The task planner's three cases, in the report's order.
TASK_CASES = ("task-held", "task-duration-free", "task-unconstrained")
#: The shortest duration the duration-free case may take [s].
SHORTEST = 0.1


@dataclass(frozen=True)
class TaskRow:
    """One trajectory under one reading: simulated and predicted.

    ``reason`` says why a task plan could not be made (then nothing else is set). ``simulated``:
    ``trials``, ``contact``, ``success`` (rates), ``within`` (share of contacts within the
    tolerance); ``predicted``: ``p_contact``, ``p_direction``, ``p_success``, ``valid``;
    ``mujoco_agreement``: the share of MuJoCo trials whose contact verdict matches the fast
    evaluator's (task plans only), with ``mujoco_trials``.
    """

    name: str
    reading: str
    reason: str = ""
    duration: float = float("nan")
    run_up: float = float("nan")
    simulated: dict[str, float] = field(default_factory=dict)
    predicted: dict[str, object] = field(default_factory=dict)
    mujoco_agreement: float | None = None
    mujoco_trials: int = 0

    def summary(self) -> dict[str, object]:
        """JSON-ready."""
        return {"name": self.name, "reading": self.reading, "feasible": not self.reason,
                "reason": self.reason or None, "duration_s": _f(self.duration), "run_up_m": _f(self.run_up),
                "simulated": self.simulated, "predicted": self.predicted,
                "mujoco_agreement": self.mujoco_agreement, "mujoco_trials": self.mujoco_trials}


@dataclass(frozen=True)
class TaskSection:
    """The section's rows (every trajectory under every reading), the task plans
    (``plans[(case, reading)]``) and each reading's P(success)-versus-duration curve of the
    duration-free search (``curves[reading]``, (D, 2): T [s], best predicted success there)."""

    rows: tuple[TaskRow, ...]
    plans: dict[tuple[str, str], HittingPlan]
    curves: dict[str, Array]
    readings: tuple[str, ...]
    trials: int
    budget: int | None

    def summary(self) -> dict[str, object]:
        """JSON-ready: every row, the curves, the trials and the budget."""
        return {"trials": self.trials, "budget": self.budget,
                "rows": [row.summary() for row in self.rows],
                "duration_curve": {r: self.curves[r].tolist() for r in self.curves}}


def _f(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _case_task(arm: Arm, shaped: HittingPlan, case: str) -> HitTask:
    T = round(shaped.swing_duration, 6)
    held = {"task-held": {"start": shaped.q[0], "hit_time": T},
            "task-duration-free": {"start": shaped.q[0], "hit_time_window": (SHORTEST, T)},
            "task-unconstrained": {}}[case]
    return HitTask.for_arm(arm, shaped.target, shaped.hit_velocity, **held)  # type: ignore[arg-type]


_Job = tuple[Arm, HittingPlan, str, GaussianWhiteNoise, int, int, PlannerSettings]


def plan_held_job(job: _Job) -> HittingPlan | str:
    """One task plan (a worker's entry point), or the one-line reason it cannot be made."""
    arm, shaped, case, noise, budget, seed, settings = job
    try:
        plan = plan_task(arm, _case_task(arm, shaped, case), noise, budget=budget, seed=seed,
                         control_period=shaped.control_period, settings=settings, paper=shaped)
    except InfeasibleError as err:
        return str(err)
    return replace(plan, name=case)


def held_jobs(arm: Arm, shaped: HittingPlan, readings: dict[str, GaussianWhiteNoise], *, seed: int,
              budget: int | None, settings: PlannerSettings) -> list[_Job]:
    """The section's task plans to make (:func:`plan_held_job`), reading by reading, case by case: a
    function of the paper's plan and the readings alone, so a run can start them as soon as it has
    them."""
    return [(arm, shaped, case, noise, budget, seed, settings)  # type: ignore[misc]
            for noise in readings.values() for case in TASK_CASES]


def submit_rows(arm: Arm, shaped: HittingPlan, others: dict[str, dict[str, HittingPlan]],
                readings: dict[str, GaussianWhiteNoise], *, trials: int, seed: int, engine: str,
                judged: Judged) -> None:
    """Start the verdicts of the comparison rows (the paper's plan and ``others[reading]``) on
    ``judged``'s pool; pass the same ``judged`` to :func:`held_task`."""
    mc = MonteCarloSettings(trials=trials, seed=seed, engine=engine)
    for reading, noise in readings.items():
        for plan in (shaped, *others.get(reading, {}).values()):
            judged.submit(arm, plan, _bat(arm, plan), noise, mc)


def held_task(arm: Arm, shaped: HittingPlan, others: dict[str, dict[str, HittingPlan]],
              readings: dict[str, GaussianWhiteNoise], *, trials: int, seed: int, budget: int | None,
              settings: PlannerSettings, engine: str = "numba",
              mujoco_trials: int = 200, workers: int | None = None,
              made: Pending[HittingPlan | str] | None = None, judged: Judged | None = None) -> TaskSection:
    """The section (module docs) for the paper's plan ``shaped``, the comparison plans
    ``others[reading]`` (name -> plan, e.g. ``hit-config-only`` and the quintic ``robust`` planned
    for that reading) and the noise ``readings`` (label -> noise): ``trials`` Monte Carlo trials
    (seeded by ``seed``) per row, ``budget`` predictions per task plan, ``mujoco_trials`` of each
    task plan through MuJoCo's contact.

    ``made``: the task plans already given to a pool (:func:`held_jobs`); the comparison rows are
    judged before they are waited for. ``judged``: the verdicts this run has made already (shared
    with the other sections)."""
    judged = Judged() if judged is None else judged
    mc = MonteCarloSettings(trials=trials, seed=seed, engine=engine)
    given: dict[str, list[TaskRow]] = {}
    for reading, noise in readings.items():  # what needs no task plan first: they may still be planned
        given[reading] = [_row(arm, plan, name, reading, noise, mc, _bat(arm, plan), mujoco=0, judged=judged)
                          for name, plan in (("shaped", shaped), *others.get(reading, {}).items())]
    if made is None:
        ahead.wait_for(ahead.TASK)  # its kernel built ahead: else each forked worker compiles it
        got = parallel_map(plan_held_job, held_jobs(arm, shaped, readings, seed=seed, budget=budget,
                                                    settings=settings), workers=workers)
    else:
        got = made.result()
    plans: dict[tuple[str, str], HittingPlan] = {}
    rows: list[TaskRow] = []
    i = 0
    for reading, noise in readings.items():
        rows += given[reading]
        for case in TASK_CASES:
            plan = got[i]
            i += 1
            if isinstance(plan, str):
                rows.append(TaskRow(name=case, reading=reading, reason=plan))
                continue
            plans[(case, reading)] = plan
            rows.append(_row(arm, plan, case, reading, noise, mc, _bat(arm, plan), mujoco=mujoco_trials,
                             judged=judged))
    curves = {reading: plans[("task-duration-free", reading)].robust.duration_curve  # type: ignore[union-attr]
              for reading in readings if ("task-duration-free", reading) in plans}
    return TaskSection(rows=tuple(rows), plans=plans, curves=curves, readings=tuple(readings), trials=trials,
                       budget=budget)


def _bat(arm: Arm, plan: HittingPlan) -> BatBall:
    return plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)


def _row(arm: Arm, plan: HittingPlan, name: str, reading: str, noise: GaussianWhiteNoise,
         mc: MonteCarloSettings, bat: BatBall, mujoco: int, judged: Judged) -> TaskRow:
    out, pred = judged.get(arm, plan, bat, noise, mc)
    success = out.success(DEFAULT_DIRECTION_TOLERANCE)
    simulated = {"trials": out.trials, "contact": out.hit_rate, "success": float(success.mean()),
                 "within": float(success.sum() / out.hits) if out.hits else float("nan"),
                 "fouls": out.fouls}
    predicted = {"p_contact": float(pred.contact_probability),
                 "p_direction": float(pred.direction_probability),
                 "p_success": float(pred.success_probability), "valid": bool(pred.valid),
                 "flags": list(pred.flags)}
    agreement, count = None, 0
    if mujoco:
        small = MonteCarloSettings(trials=mujoco, seed=mc.seed, engine=mc.engine)
        _, fast = coasting_outcome(arm, plan, bat, noise, mc=small)
        check = mujoco_contact(arm, plan, bat, fast, noise, small)
        agreement, count = float(np.mean(check.fast_hit == check.mujoco_hit)), mujoco
    run_up = float(np.linalg.norm(np.diff(plan.p[: plan.hit_index + 1], axis=0), axis=1).sum())
    return TaskRow(name=name, reading=reading, duration=plan.swing_duration, run_up=run_up,
                   simulated=simulated, predicted=predicted, mujoco_agreement=agreement, mujoco_trials=count)
