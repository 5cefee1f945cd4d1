"""The studies' robust plans: the robust row of a task (:func:`task_robust_plan`, the task planner;
the one place ``dynshape study`` and ``dynshape map`` plan it), and reproduce's quintic robust plans
of the shaped plan's task under one noise (:func:`robust_plan`), with the jobs that plan many of
them at once over the cores.

Each plan is a pure function of its job (arm, shaped plan, noise, budget, settings, freed variables,
name), so a plan is the same wherever it is made; :func:`ahead_jobs` lists every plan the study's
readings, sweep and attribution will ask for (reproduce's study gives them to its pool as soon as it
has the shaped plan), :func:`plan_ahead` makes them in one
:func:`~dynshape.experiments.parallel.parallel_map`, and :func:`robust_plan` takes a plan from that
cache where it is there.
"""

from __future__ import annotations

import json
from dataclasses import replace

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
from dynshape.motion import DEFAULT_CONTROL_PERIOD
from dynshape.noise import GaussianWhiteNoise, NoiseModel
from dynshape.planning import HittingPlan, optimise_hit, plan_from_trajectory, plan_task
from dynshape.planning.robust import VARIABLES
from dynshape.planning.settings import PlannerSettings
from dynshape.task import HitTask

__all__ = ["RobustJob", "ahead_jobs", "held_constraints", "job_key", "plan_ahead", "plan_job", "robust_plan",
           "task_robust_plan"]

#: One robust plan to make: (arm, shaped plan, noise, budget, planner settings, freed variables, name).
RobustJob = tuple[Arm, HittingPlan, GaussianWhiteNoise, int, PlannerSettings, tuple[str, ...], str]


def job_key(noise: NoiseModel, budget: int, free: tuple[str, ...], name: str) -> tuple:
    """What makes a robust plan: the noise (its description: a white noise's variances and period, or
    any other model's parameters), the budget, the freed variables and the plan's name (the arm, the
    shaped plan and the settings are the study's own)."""
    if isinstance(noise, GaussianWhiteNoise):
        return (tuple(noise.variance.tolist()), noise.period, budget, tuple(free), name)
    return (json.dumps(noise.describe(), sort_keys=True), budget, tuple(free), name)


def plan_job(job: RobustJob) -> HittingPlan:
    """Make the plan of ``job`` (a worker process's entry point)."""
    arm, shaped, noise, budget, settings, free, name = job
    return robust_plan(arm, shaped, noise, budget, settings, free=free, name=name)


def ahead_jobs(arm: Arm, shaped: HittingPlan, noise: GaussianWhiteNoise, cfg: StudyConfig
               ) -> tuple[list[tuple], list[RobustJob]]:
    """The robust plans the readings, the sweep and the attribution will ask for: their keys
    (:func:`job_key`) and their jobs (:func:`plan_job`), each once."""
    budget, settings = cfg.robust_other_budget, cfg.planner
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
    keys: list[tuple] = []
    jobs: list[RobustJob] = []
    for noise_of, free, name in wanted:
        key = job_key(noise_of, budget, free, name)
        if key not in keys:
            keys.append(key)
            jobs.append((arm, shaped, noise_of, budget, settings, free, name))
    return keys, jobs


def plan_ahead(arm: Arm, shaped: HittingPlan, noise: GaussianWhiteNoise, cfg: StudyConfig
               ) -> dict[tuple, HittingPlan]:
    """The robust plans the readings, the sweep and the attribution will ask for (:func:`ahead_jobs`),
    planned at once over the cores (:func:`~dynshape.experiments.parallel.parallel_map`; each plan
    is the same wherever it is made), keyed by :func:`job_key`."""
    keys, jobs = ahead_jobs(arm, shaped, noise, cfg)
    return dict(zip(keys, parallel_map(plan_job, jobs, workers=cfg.workers)))


def task_robust_plan(arm: Arm, task: HitTask, noise: NoiseModel, *, shaped: HittingPlan | None,
                     budget: int, settings: PlannerSettings, cache: dict[tuple, HittingPlan] | None = None
                     ) -> HittingPlan:
    """The robust row of ``task`` under ``noise``: the one place where the study of any arm
    (:func:`~dynshape.experiments.arm_study.run_arm_study`), the map
    (:func:`~dynshape.experiments.maps.hittability_map`) and, for a task with constraints, the
    study (:func:`~dynshape.experiments.study.run_study`) plan it (docs/design.md §8 "Rows").

    It is the task planner (:func:`~dynshape.planning.plan_task`, seed 0, ``budget`` predictions),
    seeded by the paper's plan ``shaped`` where the paper's planner could plan the task (``None``
    where it could not: a seed, not a gate). ``cache`` holds plans :func:`plan_ahead` made (with
    this function, for the same task).

    Raises
    ------
    InfeasibleError, InvalidInputError
        The task planner's, with the row's one-line reason.
    """
    if cache is not None and (hit := cache.get(job_key(noise, budget, VARIABLES, ROBUST))) is not None:
        return hit  # planned ahead (plan_ahead), by this function, for this task
    dt = DEFAULT_CONTROL_PERIOD if shaped is None else shaped.control_period
    return plan_task(arm, task, noise, budget=budget, seed=0, control_period=dt, settings=settings,
                     paper=shaped)


def held_constraints(task: HitTask) -> list[str]:
    """The constraints of ``task`` on the swing that the quintic robust planner does not keep: a
    start, a hit time or window, a minimum run-up, a moving ball."""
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
                name: str = ROBUST, cache: dict[tuple, HittingPlan] | None = None) -> HittingPlan:
    """The quintic robust plan (:func:`~dynshape.planning.optimise_hit`) of ``shaped``'s task,
    without planning ``shaped`` again; ``free`` as in :func:`~dynshape.planning.optimise_hit`;
    taken from ``cache`` where it was planned ahead."""
    if cache is not None and (hit := cache.get(job_key(noise, budget, free, name))) is not None:
        return hit
    traj, choice = optimise_hit(arm, shaped, noise, budget=budget, free=free)
    plan = plan_from_trajectory(arm, traj, name=name, target=shaped.target, hit_velocity=shaped.hit_velocity,
                                control_period=shaped.control_period, settings=settings)
    return replace(plan, robust=choice)
