"""The study's robust plans: the robust planner for the shaped plan's task under one noise,
and the jobs that plan many of them at once over the cores.

Each plan is a pure function of its job (arm, shaped plan, noise, budget, settings, freed variables,
name), so a plan is the same wherever it is made; :func:`plan_ahead` makes every plan the study's
readings, sweep and attribution will ask for in one :func:`~dynshape.experiments.parallel.parallel_map`,
and :func:`robust_plan` takes a plan from that cache where it is there.
"""

from __future__ import annotations

from dataclasses import replace

from dynshape.analysis.bat import BatSize
from dynshape.errors import InfeasibleError
from dynshape.experiments.parallel import parallel_map
from dynshape.experiments.study_values import (
    ATTRIBUTION_ROWS,
    ROBUST,
    StudyConfig,
    attribution_noises,
    noise_readings,
    same_noise,
)
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan, optimise_hit, plan_from_trajectory
from dynshape.planning.robust import VARIABLES
from dynshape.planning.settings import PlannerSettings
from dynshape.task import HitTask

__all__ = ["NEEDS_PAPER_PLAN", "NEEDS_TASK_PLANNER", "RobustJob", "job_key", "plan_ahead", "plan_job",
           "robust_plan", "task_robust_plan"]

#: The robust row's reason where the paper's plan, today's robust planner's seed, is infeasible.
NEEDS_PAPER_PLAN = "needs the paper plan (until the task planner lands)"
#: The robust row's reason where the task holds constraints today's robust planner cannot keep.
NEEDS_TASK_PLANNER = "needs the task planner (until it lands)"

#: One robust plan to make: (arm, shaped plan, noise, budget, planner settings, freed variables, name,
#: task). The study's own ``robust`` (all variables free, named ``'robust'``) is planned by
#: :func:`task_robust_plan` for the task; the attribution's rows by :func:`robust_plan`.
RobustJob = tuple[Arm, HittingPlan, GaussianWhiteNoise, int, PlannerSettings, tuple[str, ...], str, HitTask]


def job_key(noise: GaussianWhiteNoise, budget: int, free: tuple[str, ...], name: str) -> tuple:
    """What makes a robust plan: the noise's variances and period, the budget, the freed variables and
    the plan's name (the arm, the shaped plan and the settings are the study's own)."""
    return (tuple(noise.variance.tolist()), noise.period, budget, tuple(free), name)


def plan_job(job: RobustJob) -> HittingPlan:
    """Make the plan of ``job`` (a worker process's entry point)."""
    arm, shaped, noise, budget, settings, free, name, task = job
    if free == VARIABLES and name == ROBUST:
        return task_robust_plan(arm, task, noise, shaped=shaped, budget=budget, settings=settings)
    return robust_plan(arm, shaped, noise, budget, settings, free=free, name=name)


def plan_ahead(arm: Arm, shaped: HittingPlan, noise: GaussianWhiteNoise, cfg: StudyConfig,
               task: HitTask | None = None) -> dict[tuple, HittingPlan]:
    """The robust plans the readings, the sweep and the attribution will ask for, planned at once
    over the cores (:func:`~dynshape.experiments.parallel.parallel_map`; each plan is the same
    wherever it is made), keyed by :func:`job_key`."""
    budget, settings = cfg.robust_other_budget, cfg.planner
    task = HitTask(target=shaped.target, velocity=shaped.hit_velocity) if task is None else task
    wanted: list[tuple[GaussianWhiteNoise, tuple[str, ...], str]] = [
        (noise_of, VARIABLES, ROBUST) for noise_of in noise_readings(arm.n).values()
    ]
    if cfg.robust_sweep:
        for scale in (*cfg.sweep_scales, *cfg.sweep_extend):
            scaled = GaussianWhiteNoise(noise.variance * scale, period=noise.period)
            if not same_noise(scaled, noise):
                wanted.append((scaled, VARIABLES, ROBUST))
    if cfg.attribution:
        for noise_of in attribution_noises(arm.n, noise).values():
            wanted += [(noise_of, free, f"attribution-{row}") for row, free in ATTRIBUTION_ROWS.items()
                       if free and free != VARIABLES]
    keys, jobs = [], []
    for noise_of, free, name in wanted:
        key = job_key(noise_of, budget, free, name)
        if key not in keys:
            keys.append(key)
            jobs.append((arm, shaped, noise_of, budget, settings, free, name, task))
    return dict(zip(keys, parallel_map(plan_job, jobs, workers=cfg.workers)))


def task_robust_plan(arm: Arm, task: HitTask, noise: GaussianWhiteNoise, *, shaped: HittingPlan | None,
                     budget: int, settings: PlannerSettings, cache: dict[tuple, HittingPlan] | None = None
                     ) -> HittingPlan:
    """The robust row of ``task`` under ``noise``: the one place where the study
    (:func:`~dynshape.experiments.study.run_study`), the study of any arm
    (:func:`~dynshape.experiments.arm_study.run_arm_study`) and the map
    (:func:`~dynshape.experiments.maps.hittability_map`) plan it (docs/design.md §8 "Rows").

    Today it is the robust planner of :func:`~dynshape.planning.optimise_hit`, seeded by the paper's
    plan ``shaped`` (``None`` where the paper's planner could not plan the task), with the task's
    bat; it keeps none of a task's constraints (start, hit time or window, minimum run-up, moving
    ball). When ``dynshape.planning.plan_task`` lands, this body becomes
    ``plan_task(arm, task, noise, budget=budget, seed=0, control_period=DEFAULT_CONTROL_PERIOD,
    settings=settings)`` (named ``'robust'``) and both refusals below go.

    ``cache`` holds the plans :func:`plan_ahead` made (with this function, for the same task).

    Raises
    ------
    InfeasibleError
        With the row's one-line reason: :data:`NEEDS_PAPER_PLAN` without ``shaped``,
        :data:`NEEDS_TASK_PLANNER` (naming the constraints) for a task that constrains the swing,
        or the planner's own.
    """
    if cache is not None and (hit := cache.get(job_key(noise, budget, VARIABLES, ROBUST))) is not None:
        return hit  # planned ahead (plan_ahead), by this function, for this task
    # -- the switch to dynshape.planning.plan_task (issue 22): from here ...
    held = _held(task)
    if held:
        raise InfeasibleError(f"the task's {', '.join(held)} {NEEDS_TASK_PLANNER}")
    if shaped is None:
        raise InfeasibleError(NEEDS_PAPER_PLAN)
    return robust_plan(arm, shaped, noise, budget, settings, bat=None if task.bat == BatSize() else task.bat)
    # ... to here, by: return replace(plan_task(arm, task, noise, budget=budget, seed=0,
    #     control_period=DEFAULT_CONTROL_PERIOD, settings=settings), name=ROBUST)


def _held(task: HitTask) -> list[str]:
    """The constraints of ``task`` on the swing that today's robust planner does not keep."""
    held = []
    if task.fixes_start:
        held.append("start")
    if task.duration_bounds is not None:
        held.append("hit time" if task.hit_time is not None else "hit-time window")
    if task.min_run_up is not None:
        held.append("minimum run-up")
    if task.moving_ball:
        held.append("moving ball")
    return held


def robust_plan(arm: Arm, shaped: HittingPlan, noise: GaussianWhiteNoise, budget: int,
                settings: PlannerSettings, *, free: tuple[str, ...] = VARIABLES,
                name: str = ROBUST, cache: dict[tuple, HittingPlan] | None = None,
                bat: BatSize | None = None) -> HittingPlan:
    """``plan_hit(..., objective='robust', noise=noise, budget=budget, bat=bat)`` for ``shaped``'s
    task, without planning ``shaped`` again; ``free`` as in :func:`~dynshape.planning.optimise_hit`;
    taken from ``cache`` where it was planned ahead (the cache holds plans at the paper's bat)."""
    if cache is not None and (hit := cache.get(job_key(noise, budget, free, name))) is not None:
        return hit
    traj, choice = optimise_hit(arm, shaped, noise, bat=bat, budget=budget, free=free)
    plan = plan_from_trajectory(arm, traj, name=name, target=shaped.target, hit_velocity=shaped.hit_velocity,
                                control_period=shaped.control_period, settings=settings)
    return replace(plan, robust=choice)
