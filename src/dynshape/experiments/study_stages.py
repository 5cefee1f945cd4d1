"""The stages of the study, one function each, in the order :func:`~dynshape.experiments.study.run_study`
runs them: the plans, phase 1's randomized search, section II-B, section IV per trajectory, the other
readings of the paper's noise, the noise sweep, the braking-trigger ablation, the contact check, the
predictions and the attribution.

Each stage is a function of the study's task and of what the earlier stages made; none announces
itself or keeps time (``run_study`` does). The Monte Carlo draws are seeded per run
(``cfg.mc.seed``), so a stage's numbers do not depend on which stages ran before it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import HitPrediction, predict_hit, singular_directions
from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.analysis.covariance import linearise_steps
from dynshape.analysis.hitting import HitOutcome
from dynshape.experiments.contact import ContactCheck, mujoco_contact
from dynshape.experiments.experiment import (
    BRAKE_TRIGGERS,
    ExperimentResult,
    coasting_outcome,
    outcome_stats,
    run_experiment,
)
from dynshape.experiments.robust_jobs import robust_plan
from dynshape.experiments.section2 import Section2Result, reproduce_section2
from dynshape.experiments.study_values import (
    ATTRIBUTION_1MS,
    ATTRIBUTION_ROWS,
    CONFIGURED,
    EXPERIMENT_NAMES,
    ROBUST,
    TRAJECTORY_NAMES,
    StudyConfig,
    attribution_noises,
    choice_summary,
    noise_readings,
    same_noise,
)
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import (
    HittingPlan,
    Phase1Result,
    comparison_plan,
    hitting_configurations,
    plan_from_trajectory,
    plan_hit,
)
from dynshape.planning.robust import VARIABLES
from dynshape.planning.settings import PlannerSettings
from dynshape.simulation.brake import Brake
from dynshape.simulation.ensemble import Ensemble
from dynshape.trajectory import QuinticTrajectory

__all__ = [
    "Readings",
    "Sweep",
    "attribution",
    "brake_ablation",
    "contact_check",
    "noise_sweep",
    "other_readings",
    "phase1_search",
    "plan_trajectories",
    "predict_cells",
    "section2_runs",
    "section4",
    "task_bat",
]

Array = NDArray[np.float64]
Plans = dict[str, HittingPlan]
Bats = dict[str, BatBall]
Coasting = dict[str, tuple[Ensemble, HitOutcome]]
Stats = dict[str, dict[str, dict[str, object]]]


def task_bat(arm: Arm, plan: HittingPlan, shaped: HittingPlan) -> BatBall:
    """The bat facing the task's hitting direction at ``plan``'s own hitting pose; the ball at the
    task's target (the task is ``shaped``'s)."""
    return plan_bat(arm, plan.q[plan.hit_index], shaped.hit_velocity, shaped.target)


def plan_trajectories(arm: Arm, cfg: StudyConfig) -> tuple[Plans, Bats]:
    """The shaped plan and the comparisons (``baseline``, ``hit-config-only``, ``fig3``), and the bat
    of each trajectory of the experiment (each faces the hitting direction at its own hitting pose)."""
    shaped = plan_hit(arm, cfg.target, cfg.velocity, settings=cfg.planner)
    plans = {"shaped": shaped}
    plans |= {n: comparison_plan(arm, n, shaped, settings=cfg.planner)
              for n in ("baseline", "hit-config-only", "fig3")}
    return plans, {n: task_bat(arm, plans[n], shaped) for n in EXPERIMENT_NAMES}


def phase1_search(arm: Arm, shaped: HittingPlan, cfg: StudyConfig) -> tuple[Phase1Result, tuple[Array, ...]]:
    """Phase 1's randomized search at the shaped plan's target and direction (seed ``cfg.mc.seed``) and
    the u_max (m,) at each of its families' configurations (Fig. 5(a))."""
    settings = cfg.planner
    random = hitting_configurations(
        arm, shaped.target, shaped.hit_velocity, method="random", eps=settings.eps,
        step_ratio=settings.step_ratio, max_iterations=settings.max_iterations, runs=settings.runs,
        seed=cfg.mc.seed,
    )
    return random, tuple(singular_directions(arm, fam.q).u_max for fam in random.families)


def section2_runs(arm: Arm, cfg: StudyConfig) -> tuple[Section2Result, ...]:
    """Section II-B with each of ``cfg.section2_trials`` trial counts (the study's seed and engine)."""
    mc = cfg.mc
    return tuple(reproduce_section2(arm, trials=t, seed=mc.seed, engine=mc.engine, threads=mc.threads,
                                    progress=False)
                 for t in cfg.section2_trials)


def section4(arm: Arm, plan: HittingPlan, geometry: BatBall, noise: GaussianWhiteNoise, cfg: StudyConfig,
             brake: Brake) -> tuple[tuple[Ensemble, HitOutcome], ExperimentResult]:
    """One trajectory's section IV experiment: its coasting trials and their verdicts (rolled out once,
    shared by the later stages), and the experiment with ``cfg.brake_trigger``."""
    coasting = coasting_outcome(arm, plan, geometry, noise, mc=cfg.mc)
    result = run_experiment(arm, plan, geometry, noise, mc=cfg.mc, brake=brake,
                            brake_trigger=cfg.brake_trigger, coasting=coasting)
    return coasting, result


@dataclass(frozen=True)
class Readings:
    """The noise readings and ``robust`` planned for each: :data:`CONFIGURED` first, then the labels
    of :func:`~dynshape.experiments.study_values.noise_readings`. ``stats[label][trajectory]`` are
    the coasting trials' statistics under each other reading."""

    noises: dict[str, GaussianWhiteNoise]
    stats: Stats
    robust_plans: Plans
    robust_geometries: Bats


def other_readings(arm: Arm, plans: Plans, geometries: Bats, noise: GaussianWhiteNoise, cfg: StudyConfig,
                   cache: dict[tuple, HittingPlan]) -> Readings:
    """Every trajectory's coasting trials under the other readings of the paper's noise, ``robust``
    planned anew for each (from ``cache``, see :func:`~dynshape.experiments.robust_jobs.plan_ahead`)."""
    shaped, mc = plans["shaped"], cfg.mc
    noises = {CONFIGURED: noise}
    robust_plans = {CONFIGURED: plans[ROBUST]}
    robust_geometries = {CONFIGURED: geometries[ROBUST]}
    stats: Stats = {}
    for label, noise_of in noise_readings(arm.n).items():
        noises[label] = noise_of
        robust_plans[label] = robust_plan(arm, shaped, noise_of, cfg.robust_other_budget, cfg.planner,
                                          cache=cache)
        robust_geometries[label] = task_bat(arm, robust_plans[label], shaped)
        stats[label] = {
            name: outcome_stats(coasting_outcome(arm, plans[name], geometries[name], noise_of, mc=mc)[1])
            for name in EXPERIMENT_NAMES
        }
        stats[label][ROBUST] = outcome_stats(
            coasting_outcome(arm, robust_plans[label], robust_geometries[label], noise_of, mc=mc)[1])
    return Readings(noises=noises, stats=stats, robust_plans=robust_plans,
                    robust_geometries=robust_geometries)


@dataclass(frozen=True)
class Sweep:
    """The noise sweep: the ``scales`` run, their ``noises``, ``robust``'s plan and bat at each scale
    (empty without ``cfg.robust_sweep``), the simulated ``hit_rate[trajectory]`` (one per scale) and
    the mean noise ``intensity`` [N^2 m^2 s] of each scale."""

    scales: tuple[float, ...]
    noises: tuple[GaussianWhiteNoise, ...]
    robust: tuple[tuple[HittingPlan, BatBall], ...]
    hit_rate: dict[str, Array]
    intensity: Array


def swept_names(cfg: StudyConfig) -> tuple[str, ...]:
    """The trajectories the sweep runs."""
    return TRAJECTORY_NAMES if cfg.robust_sweep else EXPERIMENT_NAMES


def noise_sweep(arm: Arm, plans: Plans, geometries: Bats, coasting: Coasting, noise: GaussianWhiteNoise,
                cfg: StudyConfig, cache: dict[tuple, HittingPlan]) -> Sweep:
    """The hit rate of every trajectory at each multiple of the noise (``robust`` planned anew for each),
    then up ``cfg.sweep_extend`` until the best trajectory judged hits less than half. At scale 1 the
    configured noise's ``coasting`` trials serve."""
    shaped, mc = plans["shaped"], cfg.mc
    rate_lists: dict[str, list[float]] = {n: [] for n in swept_names(cfg)}
    scales: list[float] = []
    noises: list[GaussianWhiteNoise] = []
    robust: list[tuple[HittingPlan, BatBall]] = []

    def sweep_point(scale: float) -> None:
        scaled = GaussianWhiteNoise(noise.variance * scale, period=noise.period)
        scales.append(float(scale))
        noises.append(scaled)
        same = same_noise(scaled, noise)  # scale 1: the configured noise, whose trials we have
        for name in EXPERIMENT_NAMES:
            if same:
                out = coasting[name][1]
            else:
                _, out = coasting_outcome(arm, plans[name], geometries[name], scaled, mc=mc)
            rate_lists[name].append(out.hit_rate)
        if not cfg.robust_sweep:
            return
        if same:
            robust.append((plans[ROBUST], geometries[ROBUST]))
            out = coasting[ROBUST][1]
        else:
            plan = robust_plan(arm, shaped, scaled, cfg.robust_other_budget, cfg.planner, cache=cache)
            robust.append((plan, task_bat(arm, plan, shaped)))
            _, out = coasting_outcome(arm, *robust[-1], scaled, mc=mc)
        rate_lists[ROBUST].append(out.hit_rate)

    for scale in cfg.sweep_scales:
        sweep_point(scale)
    for scale in cfg.sweep_extend:  # upward until even the best trajectory hits less than half
        judged = (ROBUST,) if cfg.robust_sweep else EXPERIMENT_NAMES
        best = max(rate_lists[n][-1] for n in judged)
        if best < 0.5:
            break
        sweep_point(scale)
    return Sweep(scales=tuple(scales), noises=tuple(noises), robust=tuple(robust),
                 hit_rate={n: np.array(v) for n, v in rate_lists.items()},
                 intensity=np.array([float(np.mean(noise.intensity)) * s for s in scales]))


def brake_ablation(arm: Arm, plans: Plans, geometries: Bats, experiments: dict[str, ExperimentResult],
                   coasting: Coasting, noise: GaussianWhiteNoise, cfg: StudyConfig, brake: Brake) -> Stats:
    """The experiment's statistics with each braking trigger: the configured one's from ``experiments``,
    the other run on the same coasting trials."""
    ablation = {cfg.brake_trigger: {n: e.stats() for n, e in experiments.items()}}
    other = next(b for b in BRAKE_TRIGGERS if b != cfg.brake_trigger)
    ablation[other] = {
        n: run_experiment(arm, plans[n], geometries[n], noise, mc=cfg.mc, brake=brake, brake_trigger=other,
                          coasting=coasting[n]).stats()
        for n in TRAJECTORY_NAMES
    }
    return ablation


def contact_check(arm: Arm, plans: Plans, geometries: Bats, coasting: Coasting, noise: GaussianWhiteNoise,
                  cfg: StudyConfig) -> dict[str, ContactCheck]:
    """The fast evaluator against MuJoCo's contact on every trajectory's coasting trials."""
    return {n: mujoco_contact(arm, plans[n], geometries[n], coasting[n][1], noise, cfg.mc)
            for n in TRAJECTORY_NAMES}


def predict_cells(arm: Arm, plans: Plans, geometries: Bats, readings: Readings, sweep: Sweep,
                  cfg: StudyConfig) -> tuple[dict[str, dict[str, HitPrediction]], dict[str, Array]]:
    """The prediction beside every simulated cell, on the cell's own bat and noise object:
    ``predictions[reading][trajectory]`` and the predicted hit rate of each swept trajectory at each
    sweep scale. The linearisation of a coasting swing does not depend on the noise: made once."""
    steps = {n: linearise_steps(arm, plans[n].coasting()) for n in TRAJECTORY_NAMES}
    predictions = {
        label: {n: predict_hit(arm, plans[n], geometries[n], noise_of, steps=steps[n])
                for n in EXPERIMENT_NAMES}
        for label, noise_of in readings.noises.items()
    }
    for label, noise_of in readings.noises.items():
        predictions[label][ROBUST] = predict_hit(
            arm, readings.robust_plans[label], readings.robust_geometries[label], noise_of,
            steps=steps[ROBUST] if label == CONFIGURED else None)
    noise = readings.noises[CONFIGURED]
    rates: dict[str, Array] = {n: np.empty(len(sweep.scales)) for n in swept_names(cfg)}
    for i, scaled in enumerate(sweep.noises):
        same = same_noise(scaled, noise)  # scale 1: the configured reading's prediction
        for n in EXPERIMENT_NAMES:
            pred = (predictions[CONFIGURED][n] if same
                    else predict_hit(arm, plans[n], geometries[n], scaled, steps=steps[n]))
            rates[n][i] = pred.hit_probability
        if cfg.robust_sweep:
            pred = (predictions[CONFIGURED][ROBUST] if same
                    else predict_hit(arm, *sweep.robust[i], scaled))
            rates[ROBUST][i] = pred.hit_probability
    return predictions, rates


def attribution(arm: Arm, plans: Plans, readings: Readings, cfg: StudyConfig,
                cache: dict[tuple, HittingPlan]) -> dict[str, dict[str, dict[str, object]]]:
    """For each of the attribution's noises (the configured one and 16 per 1 ms), each row of
    :data:`~dynshape.experiments.study_values.ATTRIBUTION_ROWS`: its plan's predicted P_hit, its
    simulated hit rate (``cfg.mc``'s coasting trials) and both gains over the row "none".

    The rows that free some variables are planned with ``cfg.robust_other_budget`` (from ``cache``);
    the row "all" is the study's own ``robust`` plan for that noise."""
    shaped, robust_plans = plans["shaped"], readings.robust_plans
    noises = attribution_noises(arm.n, readings.noises[CONFIGURED])
    reuse = {CONFIGURED: plans[ROBUST]}
    if ATTRIBUTION_1MS in robust_plans and same_noise(noises[ATTRIBUTION_1MS],
                                                      readings.noises[ATTRIBUTION_1MS]):
        reuse[ATTRIBUTION_1MS] = robust_plans[ATTRIBUTION_1MS]
    none = _paper_state_quintic(arm, shaped, cfg.planner)
    out: dict[str, dict[str, dict[str, object]]] = {}
    for label, noise in noises.items():
        rows: dict[str, dict[str, object]] = {}
        for row, free in ATTRIBUTION_ROWS.items():
            if not free:
                plan = none
            elif free == VARIABLES and label in reuse:
                plan = reuse[label]
            else:
                plan = robust_plan(arm, shaped, noise, cfg.robust_other_budget, cfg.planner, free=free,
                                   name=f"attribution-{row}", cache=cache)
            geo = task_bat(arm, plan, shaped)
            pred = predict_hit(arm, plan, geo, noise)
            outcome = coasting_outcome(arm, plan, geo, noise, mc=cfg.mc)[1]
            rows[row] = {
                "free": list(free),
                "predicted_hit_probability": pred.hit_probability,
                "prediction_valid": pred.valid,
                "hits": int(outcome.hit.sum()),
                "trials": int(outcome.hit.size),
                "simulated_hit_rate": outcome.hit_rate,
                "swing_duration_s": plan.swing_duration,
                "choice": choice_summary(plan) if plan.robust is not None else None,
            }
        base = rows["none"]
        for r in rows.values():
            for key, gain in (("predicted_hit_probability", "predicted_gain"),
                              ("simulated_hit_rate", "simulated_gain")):
                r[gain] = float(r[key]) - float(base[key])  # type: ignore[arg-type]
        out[label] = rows
    return out


def _paper_state_quintic(arm: Arm, shaped: HittingPlan, settings: PlannerSettings) -> HittingPlan:
    """The attribution's "none freed": a quintic from the paper plan's start to its hitting
    configuration, ending with ``qd = J^+ v``, in its swing duration."""
    q_h = shaped.q[shaped.hit_index]
    qd_h = np.linalg.pinv(arm.jacobian(q_h)) @ shaped.hit_velocity
    traj = QuinticTrajectory.from_boundary(shaped.q[0], q_h, shaped.swing_duration, qdf=qd_h)
    return plan_from_trajectory(arm, traj, name="attribution-none", target=shaped.target,
                                hit_velocity=shaped.hit_velocity, control_period=shaped.control_period,
                                settings=settings)
