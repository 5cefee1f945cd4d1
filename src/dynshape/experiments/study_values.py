"""The study's values: what to run (:class:`StudyConfig`), what it computed (:class:`StudyResult`;
its contact checks are :class:`~dynshape.experiments.contact.ContactCheck`) and the ``summary.json``
they make; the names of its trajectories and noises.

:func:`~dynshape.experiments.study.run_study` fills a :class:`StudyResult`; nothing here computes
beyond the summaries.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dynshape import paper
from dynshape.analysis import ErrorPrediction, HitPrediction
from dynshape.analysis.bat import BatBall
from dynshape.errors import InvalidInputError
from dynshape.experiments.contact import ContactCheck
from dynshape.experiments.disturbance_section import DisturbanceSection
from dynshape.experiments.experiment import (
    BRAKE_TRIGGERS,
    DEFAULT_MONTE_CARLO,
    ExperimentResult,
    MonteCarloSettings,
)
from dynshape.experiments.gain_section import GainSection
from dynshape.experiments.section2 import Section2Result
from dynshape.experiments.task_section import TaskSection
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise, NoiseModel
from dynshape.planning import HittingPlan, Phase1Result
from dynshape.planning.robust import VARIABLES
from dynshape.planning.settings import DEFAULT_SETTINGS, PlannerSettings
from dynshape.task import HitTask
from dynshape.validation import as_count, as_positive, as_vector

__all__ = [
    "ATTRIBUTION_1MS",
    "ATTRIBUTION_ROWS",
    "CONFIGURED",
    "EXPERIMENT_NAMES",
    "ROBUST",
    "TRAJECTORY_NAMES",
    "StudyConfig",
    "StudyResult",
    "attribution_noises",
    "choice_summary",
    "noise_readings",
    "plan_summary",
    "same_noise",
]

Array = NDArray[np.float64]

#: The paper's trajectories of the experiment, in report order.
EXPERIMENT_NAMES = ("shaped", "baseline", "hit-config-only")

#: The robust plan (:func:`~dynshape.planning.plan_hit` with ``objective='robust'``),
#: planned for the noise it is evaluated under.
ROBUST = "robust"

#: Every trajectory of the experiment, in report order: the paper's three, then ``robust``.
TRAJECTORY_NAMES = (*EXPERIMENT_NAMES, ROBUST)

#: The rows of the attribution table: label -> the decision variables freed (``()``: none, the paper's
#: hitting state, start and duration, as a quintic).
ATTRIBUTION_ROWS: dict[str, tuple[str, ...]] = {
    "none": (),
    "configuration": ("configuration",),
    "path + timing": ("path", "timing"),
    "null-space speed": ("null_speed",),
    "all": VARIABLES,
}

#: The key of the attribution's second noise: sigma^2 = 16 per joint held for 1 ms.
ATTRIBUTION_1MS = "sigma2_16_at_1ms"

#: The key of the configured noise reading in :attr:`StudyResult.predictions`.
CONFIGURED = "configured"


@dataclass(frozen=True)
class StudyConfig:
    """What to run. Defaults are the paper's settings under docs/design.md §4's reading.

    Attributes
    ----------
    mc
        The Monte Carlo runs: noisy trials per trajectory (50), the noise seed (0) and the rollout
        engine: ``'numba'`` (default; the compiled simulator, equal to the MuJoCo plant to ~1e-14
        rad on the same noise) or ``'mujoco'``. The contact check always uses MuJoCo with the bat
        and ball, on the same trials and seed. Section II-B uses the seed and engine.
    noise_variance, noise_period
        Per-sample torque-noise variance per joint [N^2 m^2] and sample period Δ_n [s].
    brake_trigger
        When braking starts, ``'after-hit'`` or ``'nominal'`` (the damper itself, C_b, is
        ``planner.brake_damping``).
    planner
        The planner's settings (the paper's by default); the experiment's brake uses its C_b.
    section2_trials
        Trial counts for section II-B (the paper's and a precise one).
    sweep_scales
        Multiples of the noise intensity for the sweep.
    sweep_extend
        Larger multiples appended to the sweep in order, until ``robust`` (or, without
        ``robust_sweep``, every trajectory) falls below a 50 % simulated hit rate: the first such
        scale is the last one run.
    robust_budget, robust_other_budget
        Predictions the robust planner may spend on ``robust`` at the configured noise,
        and at each other reading, sweep scale and attribution row.
    workers
        Worker processes for the robust plans of the readings, sweep and attribution (default:
        every core; the plans are the same on any number).
    robust_sweep
        Plan ``robust`` anew at each sweep scale (else the sweep leaves it out).
    attribution
        Compute the attribution table (the gain of each decision variable freed alone).
    task_section, task_budget, task_trials, task_mujoco_trials
        Run "the paper's task, held" (:mod:`~dynshape.experiments.task_section`): the task planner
        under the paper's own constraints, ``task_budget`` predictions per plan (``None``: the task
        planner's own default, :func:`~dynshape.planning.task_planner.default_budget`), ``task_trials``
        Monte Carlo trials per row, ``task_mujoco_trials`` of each task plan through MuJoCo's contact.
    disturbance_section
        Run "real disturbances" (:mod:`~dynshape.experiments.disturbance_section`): two task plans
        (``task_budget`` predictions each) and every plan under each disturbance (``task_trials`` trials).
    gain_section
        Run "closed loop" (:mod:`~dynshape.experiments.gain_section`): every plan under joint PD at each
        gain scale, ``task_trials`` trials per cell.
    target, velocity
        Hitting point [m] and velocity [m/s].
    """

    mc: MonteCarloSettings = DEFAULT_MONTE_CARLO
    noise_variance: tuple[float, ...] = paper.NOISE_VARIANCE
    noise_period: float = paper.NOISE_PERIOD
    brake_trigger: str = "after-hit"
    planner: PlannerSettings = DEFAULT_SETTINGS
    section2_trials: tuple[int, ...] = (paper.SECTION2_TRIALS, 2000)
    sweep_scales: tuple[float, ...] = (1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0, 2.0, 4.0, 8.0, 16.0)
    sweep_extend: tuple[float, ...] = (32.0, 64.0, 128.0, 256.0)
    robust_budget: int = 60
    robust_other_budget: int = 40
    workers: int | None = None
    robust_sweep: bool = True
    attribution: bool = True
    task_section: bool = True
    task_budget: int | None = None
    task_trials: int = 2000
    task_mujoco_trials: int = 200
    disturbance_section: bool = True
    gain_section: bool = True
    target: tuple[float, ...] = paper.TARGET
    velocity: tuple[float, ...] = paper.HIT_VELOCITY

    def __post_init__(self) -> None:
        if not isinstance(self.mc, MonteCarloSettings):
            raise InvalidInputError(f"`mc` must be a MonteCarloSettings, got {type(self.mc).__name__}")
        if not isinstance(self.planner, PlannerSettings):
            raise InvalidInputError(f"`planner` must be a PlannerSettings, got {type(self.planner).__name__}")
        var = as_vector("noise_variance", self.noise_variance)
        if np.any(var < 0):
            raise InvalidInputError(f"`noise_variance` must be >= 0, got {var.tolist()}")
        as_positive("noise_period", self.noise_period)
        if self.brake_trigger not in BRAKE_TRIGGERS:
            raise InvalidInputError(
                f"unknown brake trigger '{self.brake_trigger}'; choose one of {', '.join(BRAKE_TRIGGERS)}"
            )
        for t in self.section2_trials:
            as_count("section2_trials", t, minimum=2)
        as_count("robust_budget", self.robust_budget, minimum=8)
        as_count("robust_other_budget", self.robust_other_budget, minimum=8)
        if self.task_budget is not None:
            as_count("task_budget", self.task_budget, minimum=8)
        as_count("task_trials", self.task_trials, minimum=2)
        as_count("task_mujoco_trials", self.task_mujoco_trials, minimum=1)
        if self.workers is not None:
            as_count("workers", self.workers, minimum=1)

    def noise(self, n: int) -> GaussianWhiteNoise:
        """The configured noise for an ``n``-joint arm (a scalar variance applies to every joint)."""
        return GaussianWhiteNoise.for_joints(self.noise_variance, n, period=self.noise_period)


@dataclass(frozen=True)
class StudyResult:
    """Everything :func:`~dynshape.experiments.study.run_study` computed (see the module docstring).

    ``phase1_random`` is phase 1's randomized search at the shaped plan's target and direction
    (seed ``config.mc.seed``), and ``phase1_u_max`` the u_max (m,) at each of its families'
    configurations, for Fig. 5(a).

    ``predictions[reading][trajectory]`` is the predicted hit of that trajectory's coasting trials
    under that noise reading: :data:`CONFIGURED` for the configured noise, then the labels of
    ``readings``. ``sweep_predicted_hit_rate[trajectory]`` is the predicted hit rate at every sweep
    scale, beside ``sweep_hit_rate``. ``section2_prediction`` is the predicted error covariance of
    the section II-B motion under its noise (Fig. 4's ellipses).

    ``robust`` is planned for the noise it is judged under: ``plans["robust"]`` (=
    ``robust_plans[CONFIGURED]``) for the configured noise, ``robust_plans[label]`` for each other
    reading and ``sweep_robust_plans[i]`` for sweep scale ``sweep_scales[i]`` (the configured plan at
    scale 1). ``sweep_scales`` are the scales run: the configured ones, then those of
    ``config.sweep_extend`` up to where ``robust`` falls below 50 %. ``attribution[noise][row]`` is
    the gain of each decision variable freed alone (:data:`ATTRIBUTION_ROWS`), at
    :data:`CONFIGURED` and :data:`ATTRIBUTION_1MS`.

    ``task`` is the task studied (:class:`~dynshape.task.HitTask`); ``limits[name]`` the limits a
    plan breaks, with the measured excess (:func:`~dynshape.experiments.rows.breach_reason`): the
    paper's rows keep their numbers, marked (docs/design.md §8 "Rows"). ``held_task`` is "the
    paper's task, held" (:class:`~dynshape.experiments.task_section.TaskSection`), or ``None``;
    ``disturbances`` "real disturbances" (:class:`~dynshape.experiments.disturbance_section.
    DisturbanceSection`), or ``None``; ``gains`` "closed loop" (:class:`~dynshape.experiments.gain_section.
    GainSection`), or ``None``.
    """

    config: StudyConfig
    arm: Arm
    plans: dict[str, HittingPlan]
    geometries: dict[str, BatBall]
    section2: tuple[Section2Result, ...]
    experiments: dict[str, ExperimentResult]
    readings: dict[str, dict[str, dict[str, object]]]
    sweep_intensity: Array
    sweep_hit_rate: dict[str, Array]
    ablation: dict[str, dict[str, dict[str, object]]]
    contact: dict[str, ContactCheck]
    phase1_random: Phase1Result
    phase1_u_max: tuple[Array, ...]
    engine: str
    predictions: dict[str, dict[str, HitPrediction]] = field(default_factory=dict)
    sweep_predicted_hit_rate: dict[str, Array] = field(default_factory=dict)
    section2_prediction: ErrorPrediction | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    sweep_scales: tuple[float, ...] = ()
    robust_plans: dict[str, HittingPlan] = field(default_factory=dict)
    sweep_robust_plans: tuple[HittingPlan, ...] = ()
    attribution: dict[str, dict[str, dict[str, object]]] = field(default_factory=dict)
    task: HitTask | None = None
    limits: dict[str, str] = field(default_factory=dict)
    held_task: TaskSection | None = None
    disturbances: DisturbanceSection | None = None
    gains: GainSection | None = None

    def robust_summary(self) -> dict[str, object]:
        """What the robust planner chose for each noise (``summary()["robust"]``)."""
        cfg = self.config
        out: dict[str, object] = {
            "budget": cfg.robust_budget,
            "other_budget": cfg.robust_other_budget,
            "readings": {label: choice_summary(plan) for label, plan in self.robust_plans.items()},
        }
        if self.sweep_robust_plans:
            out["sweep"] = [choice_summary(plan) for plan in self.sweep_robust_plans]
        return out

    def simulated_stats(self, reading: str) -> dict[str, dict[str, object]]:
        """The Monte Carlo statistics the predictions of ``reading`` stand beside: the coasting trials
        (what the ``after-hit`` trigger decides on, whatever trigger the experiment ran with)."""
        return self.ablation["after-hit"] if reading == CONFIGURED else self.readings[reading]

    def prediction_summary(self) -> dict[str, object]:
        """``{reading: {trajectory: HitPrediction.summary() + simulated_hit_rate,
        simulated_lateral_std_mm}}`` and ``{"sweep": {trajectory: [predicted hit rate per scale]}}``."""
        out: dict[str, object] = {}
        for reading, row in self.predictions.items():
            sim = self.simulated_stats(reading)
            out[reading] = {
                name: pred.summary() | {
                    "simulated_hit_rate": sim[name]["hit_rate"],
                    "simulated_lateral_std_mm": sim[name]["lateral_offset_mm"]["std"],  # type: ignore[index]
                }
                for name, pred in row.items()
            }
        out["sweep"] = {k: v.tolist() for k, v in self.sweep_predicted_hit_rate.items()}
        return out

    def summary(self) -> dict[str, object]:
        """The JSON summary (docs/design.md §5 keys and more)."""
        shaped = self.plans["shaped"]
        cfg = self.config
        return {
            "seed": cfg.mc.seed,
            "trials": cfg.mc.trials,
            "engine": self.engine,
            "contact_engine": "mujoco",
            "brake_trigger": cfg.brake_trigger,
            "brake": cfg.brake_trigger,  # the old name of "brake_trigger", kept for old readers
            "noise": {
                "variance_n2m2": list(cfg.noise(self.arm.n).variance.tolist()),
                "period_s": cfg.noise_period,
                "intensity_n2m2s": list(cfg.noise(self.arm.n).intensity.tolist()),
            },
            "target_m": list(cfg.target),
            "hit_velocity_mps": list(cfg.velocity),
            "hitting_configuration_deg": np.rad2deg(shaped.q[shaped.hit_index]).tolist(),
            "plans": {name: plan_summary(plan) for name, plan in self.plans.items()},
            "results": {name: ex.stats() for name, ex in self.experiments.items()},
            "section2": {
                f"trials_{s.ensemble.trials}": s.summary() for s in self.section2
            } | _section2_keys(self.section2[0]),
            "readings": self.readings,
            "sweep": {
                "intensity_n2m2s": self.sweep_intensity.tolist(),
                "hit_rate": {k: v.tolist() for k, v in self.sweep_hit_rate.items()},
            },
            "brake_ablation": self.ablation,
            "contact_check": {name: c.summary() for name, c in self.contact.items()},
            "limits": dict(self.limits),
            "seconds": self.seconds,
        } | ({"task": self.task.summary()} if self.task is not None else {}) | (
            {"prediction": self.prediction_summary()} if self.predictions else {}) | (
            {"robust": self.robust_summary()} if self.robust_plans else {}) | (
            {"attribution": self.attribution} if self.attribution else {}) | (
            {"held_task": self.held_task.summary()} if self.held_task is not None else {}) | (
            {"disturbances": self.disturbances.summary()} if self.disturbances is not None else {}) | (
            {"gains": self.gains.summary()} if self.gains is not None else {})


def plan_summary(plan: HittingPlan) -> dict[str, object]:
    """A plan's swing duration [s], its alignment of u_max with the path [deg], its peak torque ratio
    per joint and the hitting velocity it achieves [m/s] (``summary()["plans"][name]``)."""
    return {
        "swing_duration_s": plan.swing_duration,
        "alignment_deg": {k: float(np.rad2deg(v)) for k, v in plan.alignment_stats.items()},
        "peak_torque_ratio": plan.peak_torque_ratio.tolist(),
        "achieved_velocity_mps": plan.achieved_velocity.tolist(),
    }


def choice_summary(plan: HittingPlan) -> dict[str, object]:
    """A robust plan's decision variables and the planner's own predicted P_hit."""
    c = plan.robust
    assert c is not None
    return {
        "parameter_rad": c.parameter, "branch": c.branch, "path_scale": c.path_scale,
        "duration_s": c.duration, "null_speed_radps": c.null_speed,
        "hitting_configuration_deg": np.rad2deg(c.q_hit).tolist(),
        "planner_predicted_hit_probability": c.predicted_hit_probability,
        "evaluations": int(c.history.shape[0]),
    }


def _section2_keys(result: Section2Result) -> dict[str, object]:
    return {p.label: {"axis_vs_umax_deg": p.angle_deg, "std_along_m": p.std_along,
                      "std_across_m": p.std_across} for p in result.points}


def same_noise(a: NoiseModel, b: NoiseModel) -> bool:
    """Whether ``a`` and ``b`` draw the same noise: both Gaussian white, equal variances and period."""
    return (isinstance(a, GaussianWhiteNoise) and isinstance(b, GaussianWhiteNoise)
            and a.variance.shape == b.variance.shape and bool(np.all(a.variance == b.variance))
            and a.period == b.period)


def noise_readings(n: int) -> dict[str, GaussianWhiteNoise]:
    """The paper's "(16, 16)" read two other ways (docs/design.md §4), besides the configured one, for an
    ``n``-joint arm: label -> noise. As printed, sigma^2 = (16, 16, 0) at Δ_n = 0.1 ms (three joints
    only), and sigma^2 = 16 on every joint held 1 ms."""
    out: dict[str, GaussianWhiteNoise] = {}
    if n == 3:
        out["sigma2_16_16_0_at_0.1ms"] = GaussianWhiteNoise.for_joints(
            (*paper.PRINTED_NOISE_VARIANCE, 0.0), n, period=paper.NOISE_PERIOD)
    out[ATTRIBUTION_1MS] = GaussianWhiteNoise.for_joints(paper.PRINTED_NOISE_VARIANCE[0], n,
                                                         period=paper.OTHER_NOISE_PERIOD)
    return out


def attribution_noises(n: int, noise: GaussianWhiteNoise) -> dict[str, GaussianWhiteNoise]:
    """The attribution's two noises for an ``n``-joint arm: the configured ``noise``
    (:data:`CONFIGURED`) and sigma^2 = 16 on every joint held 1 ms (:data:`ATTRIBUTION_1MS`)."""
    return {CONFIGURED: noise, ATTRIBUTION_1MS: noise_readings(n)[ATTRIBUTION_1MS]}
