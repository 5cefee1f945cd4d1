"""The paper's whole study, computed: what ``dynshape reproduce`` runs before it writes a report.

:func:`run_study` plans the shaped hit, builds the comparison trajectories, and runs

- section II-B (Fig. 3 and 4) with the paper's 50 trials and a precise 2000;
- the section IV experiment for ``shaped``, ``baseline`` and ``hit-config-only`` on the same noise
  draws (hits, lateral offset at the ball, ball direction), with the chosen braking trigger;
- the other readings of the paper's noise (σ² = (16, 16, 0); Δ_n = 1 ms), a sweep of hit rate
  against noise intensity, the braking-trigger ablation, and a check of the fast hit evaluator
  against MuJoCo's own contact on the same trials;
- phase 1's randomized search (for Fig. 5(a)), beside the scan the plan used;
- "the paper's task, held" (:mod:`~dynshape.experiments.task_section`): the task planner from the
  paper plan's start in its duration, with the duration free, and unconstrained, beside the paper's
  plan, hit-config-only and the quintic robust plan, at the configured and the 1 ms reading;
- "real disturbances" (:mod:`~dynshape.experiments.disturbance_section`): the task planned for additive
  and for signal-dependent noise, and every plan judged under additive, signal-dependent and per-motor
  noise and a model-error ensemble;
- the prediction without a Monte Carlo (docs/design.md §7) beside every simulated cell: the hit
  (:func:`~dynshape.analysis.predict_hit`) of every trajectory under every noise reading and sweep
  scale, on the same geometry and noise object as its Monte Carlo, and the error covariance
  (:func:`~dynshape.analysis.predict_errors`) of the section II-B motion.

Each trajectory's coasting trials under the configured noise (what the ``after-hit`` trigger, the
sweep at scale 1 and the contact check all judge) are rolled out once and reused.

It returns a :class:`StudyResult`; :mod:`dynshape.report.markdown` renders it. Nothing here plots or writes.
The values and ``summary.json`` are :mod:`~dynshape.experiments.study_values`, the stages
:mod:`~dynshape.experiments.study_stages`, the robust plans made over the cores
:mod:`~dynshape.experiments.robust_jobs`; this module runs the stages, with every plan that needs
only the shaped plan (the robust plans ahead, the task plans of the two task sections) on a pool of
worker processes (:class:`~dynshape.experiments.parallel.JobPool`) from the start.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from dynshape.analysis import predict_errors
from dynshape.analysis.bat import BatSize
from dynshape.errors import InvalidInputError
from dynshape.experiments.disturbance_section import (
    DISTURBANCE_PLANS,
    disturbance_jobs,
    disturbance_readings,
    disturbances,
    plan_disturbance_job,
    submit_cells,
)
from dynshape.experiments.experiment import ExperimentResult
from dynshape.experiments.gain_section import GAIN_SCALES, gain_job, gain_section
from dynshape.experiments.judged import Judged
from dynshape.experiments.parallel import JobPool, Pending
from dynshape.experiments.robust_jobs import ahead_jobs, held_constraints, plan_job, robust_plan
from dynshape.experiments.rows import breach_reason
from dynshape.experiments.study_stages import (
    Bats,
    Coasting,
    Plans,
    attribution,
    brake_ablation,
    contact_check,
    noise_sweep,
    other_readings,
    phase1_search,
    plan_trajectories,
    predict_cells,
    section2_runs,
    section4,
    swept_names,
    task_bat,
)
from dynshape.experiments.study_values import (
    ATTRIBUTION_1MS,
    CONFIGURED,
    ROBUST,
    TRAJECTORY_NAMES,
    StudyConfig,
    StudyResult,
    noise_readings,
)
from dynshape.experiments.task_section import TASK_CASES, held_jobs, held_task, plan_held_job, submit_rows
from dynshape.model import Arm, reference_arm
from dynshape.progress import StageClock
from dynshape.simulation.brake import Brake
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE, HitTask

__all__ = ["StudyConfig", "StudyResult", "run_study", "stage_count"]


def stage_count(config: StudyConfig | None = None) -> int:
    """How many stages :func:`run_study` announces through ``on_stage`` for ``config``."""
    cfg = StudyConfig() if config is None else config
    return (7 + len(TRAJECTORY_NAMES) + int(cfg.attribution) + int(cfg.task_section)
            + int(cfg.disturbance_section) + int(cfg.gain_section))


def run_study(
    config: StudyConfig | None = None,
    *,
    arm: Arm | None = None,
    on_stage: Callable[[str], None] | None = None,
    task: HitTask | None = None,
) -> StudyResult:
    """Run the study of ``config`` (default: the paper's) on ``arm`` (default: the reference arm).

    Every trajectory's coasting trials under the configured noise are rolled out once and shared by
    the experiment (``after-hit`` trigger), the ablation, the sweep at scale 1 and the contact check.
    ``robust`` is planned anew for each other noise reading and sweep scale, and judged there.

    ``on_stage(label)`` is called as each stage starts, with labels ``"[i/N] what"`` (for a
    progress display; N is :func:`stage_count`).

    ``task`` (a :class:`~dynshape.task.HitTask` at the paper's bat and ball, default the config's
    target and velocity alone) sets the study's target and velocity and is recorded as
    ``summary()["task"]``. This study is the paper's experiment: its ``robust`` is the quintic
    robust plan of the paper's task (:func:`~dynshape.experiments.robust_jobs.robust_plan`), so a
    task that constrains the swing (start, hit time or window, minimum run-up, moving ball) is
    refused; the study of any arm (:func:`~dynshape.experiments.arm_study.run_arm_study`) and
    reproduce's "the paper's task, held" (:mod:`~dynshape.experiments.task_section`) plan such
    tasks with the task planner. The paper's rows keep their numbers whatever limit they break:
    such a row is marked (``summary()["limits"]``), not hidden (docs/design.md §8 "Rows").

    Raises
    ------
    InvalidInputError
        A task with another bat, or one that constrains the swing.
    InfeasibleError
        Where the paper's planner or ``robust`` cannot plan the task: this study needs every row
        (``dynshape study`` reports each row on its own).
    """
    cfg = StudyConfig() if config is None else config
    if task is not None:
        if not isinstance(task, HitTask):
            raise InvalidInputError(f"`task` must be a HitTask or None, got {type(task).__name__}")
        if task.bat != BatSize():
            raise InvalidInputError("the study's bat and ball are the paper's: give the task the default "
                                    "BatSize()")
        if held := held_constraints(task):
            raise InvalidInputError(f"the task holds a {', '.join(held)}: reproduce's study is "
                                    "the paper's task (its robust row the quintic robust plan); plan a "
                                    "constrained task with run_arm_study (dynshape study)")
        cfg = replace(cfg, target=tuple(task.target.tolist()), velocity=tuple(task.velocity.tolist()))
    arm = reference_arm() if arm is None else arm
    task = (HitTask(target=cfg.target, velocity=cfg.velocity) if task is None else task).check(arm)
    clock = StageClock(stage_count(cfg), on_stage)
    with JobPool(cfg.workers) as pool:
        return _stages(arm, cfg, task, clock, pool)


def _stages(arm: Arm, cfg: StudyConfig, task: HitTask, clock: StageClock, pool: JobPool) -> StudyResult:
    """:func:`run_study`'s stages, with the jobs that need only the shaped plan on ``pool`` from the
    start: every robust plan of the readings, the sweep and the attribution, and the task plans of
    "real disturbances" and "the paper's task, held" (the long ones), while this process runs the
    Monte Carlos; then the sections in the order their inputs are ready (the closed loop, then real
    disturbances, then the paper's task held). Each job and each Monte Carlo is seeded on its own, so
    the numbers are the same whatever runs where and when."""
    stage, lap = clock.stage, clock.lap
    mc, noise = cfg.mc, cfg.noise(arm.n)
    hard = noise_readings(arm.n)[ATTRIBUTION_1MS]

    stage("planning the shaped hit and the comparisons")
    plans, geometries = plan_trajectories(arm, cfg)
    shaped = plans["shaped"]
    lap("planning")
    phase1_random, phase1_u_max = phase1_search(arm, shaped, cfg)
    lap("phase1_random")

    stage(f"planning '{ROBUST}' for the configured noise (budget {cfg.robust_budget})")
    plans[ROBUST] = robust_plan(arm, shaped, noise, cfg.robust_budget, cfg.planner)
    geometries[ROBUST] = task_bat(arm, plans[ROBUST], shaped)
    lap("robust_planning")
    # on the pool from here (forked now, after this process has loaded the planners' kernels): every
    # robust plan the later stages ask for, then the task plans (the long jobs), then the verdicts
    # and closed-loop cells of the plans made so far (the workers take the queue's front, this process
    # takes back its back whenever it would wait)
    keys, jobs = ahead_jobs(arm, shaped, noise, cfg)
    ahead = pool.submit(plan_job, jobs)
    held_readings = {CONFIGURED: noise, ATTRIBUTION_1MS: hard}
    task_args = {"seed": cfg.mc.seed, "budget": cfg.task_budget, "settings": cfg.planner}
    judged = Judged(pool)  # the verdicts "real disturbances" and "the paper's task, held" share
    cell_args = {"trials": cfg.task_trials, "seed": cfg.mc.seed, "engine": mc.engine_name, "judged": judged}
    disturbance_plans = held_plans = None
    if cfg.disturbance_section:
        disturbance_plans = pool.submit(plan_disturbance_job, disturbance_jobs(arm, shaped, **task_args))
    if cfg.task_section:
        held_plans = pool.submit(plan_held_job, held_jobs(arm, shaped, held_readings, **task_args))
    disturbance_read = disturbance_readings(arm, shaped)
    if cfg.disturbance_section:
        submit_cells(arm, {"shaped": shaped, "hit-config-only": plans["hit-config-only"]}, disturbance_read,
                     **cell_args)
    if cfg.task_section:
        submit_rows(arm, shaped, {CONFIGURED: {"hit-config-only": plans["hit-config-only"],
                                               ROBUST: plans[ROBUST]},
                                  ATTRIBUTION_1MS: {"hit-config-only": plans["hit-config-only"]}},
                    held_readings, **cell_args)
    gain_names = ("shaped", "baseline", "hit-config-only", ROBUST)
    gain_made: dict[tuple[str, str], Pending] = {}

    def submit_gains(label: str, names: tuple[str, ...], of: Plans, bats: Bats) -> None:
        if cfg.gain_section:
            for n in names:
                gain_made[(label, n)] = pool.submit(gain_job, [(
                    arm, label, n, of[n], bats[n], held_readings[label], cfg.task_trials, cfg.mc.seed,
                    mc.engine_name, GAIN_SCALES, DEFAULT_DIRECTION_TOLERANCE)])

    submit_gains(CONFIGURED, gain_names, plans, geometries)
    submit_gains(ATTRIBUTION_1MS, gain_names[:-1], plans, geometries)

    stage(f"section II-B: {' and '.join(map(str, cfg.section2_trials))} trials of the Fig. 3 motion")
    section2 = section2_runs(arm, cfg)
    lap("section2")

    brake = Brake.for_arm(arm, cfg.planner.brake_damping)
    coasting: Coasting = {}
    experiments: dict[str, ExperimentResult] = {}
    for name in TRAJECTORY_NAMES:
        stage(f"section IV: {mc.trials} noisy swings of '{name}' at the ball")
        coasting[name], experiments[name] = section4(arm, plans[name], geometries[name], noise, cfg, brake)
    lap("experiment")

    stage(f"the other readings of the paper's noise ('{ROBUST}' planned for each)")
    cache = dict(zip(keys, ahead.result()))  # every other robust plan, planned on the pool meanwhile
    lap("robust_planning_ahead")
    readings = other_readings(arm, plans, geometries, noise, cfg, cache)
    # what the robust plan for the 1 ms reading lets start: its closed-loop cells and its held row
    submit_gains(ATTRIBUTION_1MS, (ROBUST,), {ROBUST: readings.robust_plans[ATTRIBUTION_1MS]},
                 {ROBUST: readings.robust_geometries[ATTRIBUTION_1MS]})
    if cfg.task_section:
        submit_rows(arm, shaped, {ATTRIBUTION_1MS: {ROBUST: readings.robust_plans[ATTRIBUTION_1MS]}},
                    {ATTRIBUTION_1MS: hard}, **cell_args)
    lap("readings")

    stage(f"noise sweep: {len(cfg.sweep_scales)}+ intensities x {len(swept_names(cfg))} trajectories")
    sweep = noise_sweep(arm, plans, geometries, coasting, noise, cfg, cache)
    lap("sweep")

    stage("braking-trigger ablation")
    ablation = brake_ablation(arm, plans, geometries, experiments, coasting, noise, cfg, brake)
    lap("ablation")

    stage("fast hit evaluator against MuJoCo contact")
    contact = contact_check(arm, plans, geometries, coasting, noise, cfg)
    lap("contact_check")

    # the predictions (no stage of their own: they take about a second)
    predictions, predicted_rates = predict_cells(arm, plans, geometries, readings, sweep, cfg)
    section2_prediction = predict_errors(arm, section2[-1].nominal, section2[-1].ensemble.noise)
    lap("prediction")

    attributed: dict[str, dict[str, dict[str, object]]] = {}
    if cfg.attribution:
        stage("attribution: each decision variable freed alone")
        attributed = attribution(arm, plans, readings, cfg, cache)
        lap("attribution")
    gains = None
    if cfg.gain_section:  # before the task sections: it needs no task plan
        stage(f"closed loop: every plan under joint PD at {len(GAIN_SCALES)} gain scales")
        names = gain_names
        hard_robust = readings.robust_plans[ATTRIBUTION_1MS]  # the robust plan made for the 1 ms reading
        by_reading = {CONFIGURED: {n: plans[n] for n in names},
                      ATTRIBUTION_1MS: {n: plans[n] for n in names[:-1]} | {ROBUST: hard_robust}}
        bats = {CONFIGURED: {n: geometries[n] for n in names},
                ATTRIBUTION_1MS: {n: geometries[n] for n in names[:-1]}
                | {ROBUST: readings.robust_geometries[ATTRIBUTION_1MS]}}
        gains = gain_section(arm, by_reading, bats, {CONFIGURED: noise, ATTRIBUTION_1MS: hard},
                             trials=cfg.task_trials, seed=cfg.mc.seed, engine=mc.engine_name, made=gain_made)
        lap("gains")
    disturbed = None
    if cfg.disturbance_section:
        stage(f"real disturbances: {len(DISTURBANCE_PLANS)} task plans, every plan under each disturbance")
        disturbed = disturbances(arm, shaped, plans["hit-config-only"], trials=cfg.task_trials,
                                 seed=cfg.mc.seed, budget=cfg.task_budget, settings=cfg.planner,
                                 engine=mc.engine_name, made=disturbance_plans, judged=judged,
                                 readings=disturbance_read)
        lap("disturbances")
    held = None
    if cfg.task_section:
        budget = "the planner's default" if cfg.task_budget is None else cfg.task_budget
        stage(f"the paper's task, held: {2 * len(TASK_CASES)} task plans of {budget} predictions")
        others = {label: {"hit-config-only": plans["hit-config-only"],
                          ROBUST: plans[ROBUST] if label == CONFIGURED else readings.robust_plans[label]}
                  for label in held_readings}
        held = held_task(arm, shaped, others, held_readings, trials=cfg.task_trials, seed=cfg.mc.seed,
                         budget=cfg.task_budget, settings=cfg.planner, engine=mc.engine_name,
                         mujoco_trials=cfg.task_mujoco_trials, made=held_plans, judged=judged)
        lap("held_task")
    return StudyResult(
        config=cfg, arm=arm, plans=plans, geometries=geometries, section2=section2,
        experiments=experiments, readings=readings.stats, sweep_intensity=sweep.intensity,
        sweep_hit_rate=sweep.hit_rate, ablation=ablation, contact=contact, phase1_random=phase1_random,
        phase1_u_max=phase1_u_max, engine=mc.engine_name, predictions=predictions,
        sweep_predicted_hit_rate=predicted_rates, section2_prediction=section2_prediction,
        seconds=clock.seconds, sweep_scales=sweep.scales, robust_plans=readings.robust_plans,
        sweep_robust_plans=tuple(p for p, _ in sweep.robust), attribution=attributed, task=task,
        limits={n: r for n, p in plans.items() if (r := breach_reason(arm, p)) is not None}, held_task=held,
        disturbances=disturbed, gains=gains,
    )
