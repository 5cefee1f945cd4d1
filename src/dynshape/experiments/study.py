"""The paper's whole study, computed: what ``dynshape reproduce`` runs before it writes a report.

:func:`run_study` plans the shaped hit, builds the comparison trajectories, and runs

- section II-B (Fig. 3 and 4) with the paper's 50 trials and a precise 2000;
- the section IV experiment for ``shaped``, ``baseline`` and ``hit-config-only`` on the same noise
  draws (hits, lateral offset at the ball, ball direction), with the chosen braking trigger;
- the other readings of the paper's noise (σ² = (16, 16, 0); Δ_n = 1 ms), a sweep of hit rate
  against noise intensity, the braking-trigger ablation, and a check of the fast hit evaluator
  against MuJoCo's own contact on the same trials;
- phase 1's randomized search (for Fig. 5(a)), beside the scan the plan used;
- the prediction without a Monte Carlo (DESIGN §7) beside every simulated cell: the hit
  (:func:`~dynshape.analysis.predict_hit`) of every trajectory under every noise reading and sweep
  scale, on the same geometry and noise object as its Monte Carlo, and the error covariance
  (:func:`~dynshape.analysis.predict_errors`) of the section II-B motion.

Each trajectory's coasting trials under the configured noise (what the ``after-hit`` trigger, the
sweep at scale 1 and the contact check all judge) are rolled out once and reused.

It returns a :class:`StudyResult`; :mod:`dynshape.report.markdown` renders it. Nothing here plots or writes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from dynshape import paper
from dynshape.analysis import ErrorPrediction, HitPrediction, predict_errors, predict_hit, singular_directions
from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.analysis.covariance import linearise_steps
from dynshape.analysis.hitting import HitOutcome
from dynshape.errors import InvalidInputError
from dynshape.experiments.experiment import (
    BRAKE_TRIGGERS,
    DEFAULT_MONTE_CARLO,
    ExperimentResult,
    MonteCarloSettings,
    coasting_outcome,
    outcome_stats,
    run_experiment,
)
from dynshape.experiments.parallel import parallel_map
from dynshape.experiments.section2 import Section2Result, reproduce_section2
from dynshape.model import Arm, reference_arm
from dynshape.noise import DEFAULT_NOISE_PERIOD, GaussianWhiteNoise, NoiseModel
from dynshape.planning import (
    HittingPlan,
    Phase1Result,
    comparison_plan,
    hitting_configurations,
    optimise_hit,
    plan_from_trajectory,
    plan_hit,
)
from dynshape.planning.robust import VARIABLES
from dynshape.planning.settings import DEFAULT_SETTINGS, PlannerSettings
from dynshape.progress import StageClock
from dynshape.simulation.brake import Brake
from dynshape.simulation.ensemble import Ensemble
from dynshape.trajectory import QuinticTrajectory
from dynshape.validation import as_count, as_positive, as_vector

__all__ = [
    "ATTRIBUTION_ROWS",
    "CONFIGURED",
    "EXPERIMENT_NAMES",
    "ROBUST",
    "TRAJECTORY_NAMES",
    "ContactCheck",
    "MonteCarloSettings",
    "StudyConfig",
    "StudyResult",
    "mujoco_contact",
    "run_study",
    "stage_count",
]

Array = NDArray[np.float64]

#: The paper's trajectories of the experiment, in report order.
EXPERIMENT_NAMES = ("shaped", "baseline", "hit-config-only")

#: The hit-probability plan (:func:`~dynshape.planning.plan_hit` with ``objective='hit-probability'``),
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
    """What to run. Defaults are the paper's settings under DESIGN §4's reading.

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
        Predictions the hit-probability planner may spend on ``robust`` at the configured noise,
        and at each other reading, sweep scale and attribution row.
    workers
        Worker processes for the robust plans of the readings, sweep and attribution (default:
        every core; the plans are the same on any number).
    robust_sweep
        Plan ``robust`` anew at each sweep scale (else the sweep leaves it out).
    attribution
        Compute the attribution table (the gain of each decision variable freed alone).
    target, velocity
        Hitting point [m] and velocity [m/s].
    """

    mc: MonteCarloSettings = DEFAULT_MONTE_CARLO
    noise_variance: tuple[float, ...] = paper.NOISE_VARIANCE
    noise_period: float = DEFAULT_NOISE_PERIOD
    brake_trigger: str = "after-hit"
    planner: PlannerSettings = DEFAULT_SETTINGS
    section2_trials: tuple[int, ...] = (50, 2000)
    sweep_scales: tuple[float, ...] = (1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0, 2.0, 4.0, 8.0, 16.0)
    sweep_extend: tuple[float, ...] = (32.0, 64.0, 128.0, 256.0)
    robust_budget: int = 60
    robust_other_budget: int = 40
    workers: int | None = None
    robust_sweep: bool = True
    attribution: bool = True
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
        if self.workers is not None:
            as_count("workers", self.workers, minimum=1)

    def noise(self, n: int) -> GaussianWhiteNoise:
        """The configured noise for an ``n``-joint arm (a scalar variance applies to every joint)."""
        return GaussianWhiteNoise.for_joints(self.noise_variance, n, period=self.noise_period)


@dataclass(frozen=True)
class ContactCheck:
    """The fast evaluator against MuJoCo's contact on the same trials of one trajectory.

    ``fast_hit``, ``mujoco_hit`` (B,) bool; ``fast_angle``, ``mujoco_angle`` (B,) ball directions
    [rad] from the desired one (NaN for a miss).
    """

    name: str
    fast_hit: NDArray[np.bool_]
    mujoco_hit: NDArray[np.bool_]
    fast_angle: Array
    mujoco_angle: Array

    @property
    def agreement(self) -> float:
        """Share of trials with the same verdict."""
        return float(np.mean(self.fast_hit == self.mujoco_hit))

    def summary(self) -> dict[str, object]:
        both = self.fast_hit & self.mujoco_hit
        diff = np.rad2deg(np.abs(self.fast_angle[both] - self.mujoco_angle[both]))
        return {
            "trials": int(self.fast_hit.size),
            "agreement": self.agreement,
            "fast_hits": int(self.fast_hit.sum()),
            "mujoco_hits": int(self.mujoco_hit.sum()),
            "fast_only": int((self.fast_hit & ~self.mujoco_hit).sum()),
            "mujoco_only": int((~self.fast_hit & self.mujoco_hit).sum()),
            "direction_difference_deg": {
                "median": float(np.median(diff)) if diff.size else None,
                "max": float(diff.max()) if diff.size else None,
            },
        }


@dataclass(frozen=True)
class StudyResult:
    """Everything :func:`run_study` computed (see the module docstring).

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

    def robust_summary(self) -> dict[str, object]:
        """What the hit-probability planner chose for each noise (``summary()["robust"]``)."""
        cfg = self.config
        out: dict[str, object] = {
            "budget": cfg.robust_budget,
            "other_budget": cfg.robust_other_budget,
            "readings": {label: _choice_summary(plan) for label, plan in self.robust_plans.items()},
        }
        if self.sweep_robust_plans:
            out["sweep"] = [_choice_summary(plan) for plan in self.sweep_robust_plans]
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
        """The JSON summary (DESIGN §5 keys and more)."""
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
            "plans": {
                name: {
                    "swing_duration_s": plan.swing_duration,
                    "alignment_deg": {k: float(np.rad2deg(v)) for k, v in plan.alignment_stats.items()},
                    "peak_torque_ratio": plan.peak_torque_ratio.tolist(),
                    "achieved_velocity_mps": plan.achieved_velocity.tolist(),
                }
                for name, plan in self.plans.items()
            },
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
            "seconds": self.seconds,
        } | ({"prediction": self.prediction_summary()} if self.predictions else {}) | (
            {"robust": self.robust_summary()} if self.robust_plans else {}) | (
            {"attribution": self.attribution} if self.attribution else {})


def _choice_summary(plan: HittingPlan) -> dict[str, object]:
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


def mujoco_contact(arm: Arm, plan: HittingPlan, geometry: BatBall, fast: HitOutcome, noise: NoiseModel,
                   mc: MonteCarloSettings) -> ContactCheck:
    """Roll the coasting trials of ``mc`` (their count, seed) through the MuJoCo plant with the bat and
    ball; compare its verdicts with the fast evaluator's ``fast`` on the same trials.

    A trial hits in MuJoCo when the ball moves faster than 1 mm/s at the end; its direction is the
    ball's velocity in the task coordinates (signed in the task plane for planar tasks, unsigned
    from the desired direction for 3-D tasks, as the fast evaluator reports it).
    """
    from dynshape.experiments.scene import add_bat_and_ball, ball_velocity
    from dynshape.simulation.mujoco_engine import MujocoEngine

    engine = MujocoEngine(arm, scene=lambda spec: add_bat_and_ball(spec, arm, geometry))
    ens, _ = coasting_outcome(arm, plan, geometry, noise, mc=mc.with_engine(engine))
    assert ens.scene_state is not None
    ball_v = ball_velocity(arm, ens.scene_state[:, -1])
    speed = np.linalg.norm(ball_v, axis=1)
    hit = speed > 1e-3
    u = geometry.direction
    if u.size == 2:
        angle = np.arctan2(u[0] * ball_v[:, 1] - u[1] * ball_v[:, 0], ball_v @ u)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            angle = np.arccos(np.clip(ball_v @ u / speed, -1.0, 1.0))
    return ContactCheck(name=plan.name, fast_hit=fast.hit, mujoco_hit=hit,
                        fast_angle=fast.ball_angle, mujoco_angle=np.where(hit, angle, np.nan))


def stage_count(config: StudyConfig | None = None) -> int:
    """How many stages :func:`run_study` announces through ``on_stage`` for ``config``."""
    cfg = StudyConfig() if config is None else config
    return 7 + len(TRAJECTORY_NAMES) + int(cfg.attribution)


def run_study(
    config: StudyConfig | None = None,
    *,
    arm: Arm | None = None,
    on_stage: Callable[[str], None] | None = None,
) -> StudyResult:
    """Run the study of ``config`` (default: the paper's) on ``arm`` (default: the reference arm).

    Every trajectory's coasting trials under the configured noise are rolled out once and shared by
    the experiment (``after-hit`` trigger), the ablation, the sweep at scale 1 and the contact check.
    ``robust`` is planned anew for each other noise reading and sweep scale, and judged there.

    ``on_stage(label)`` is called as each stage starts, with labels ``"[i/N] what"`` (for a
    progress display; N is :func:`stage_count`).
    """
    cfg = StudyConfig() if config is None else config
    arm = reference_arm() if arm is None else arm
    clock = StageClock(stage_count(cfg), on_stage)
    stage, lap, seconds = clock.stage, clock.lap, clock.seconds

    mc, settings = cfg.mc, cfg.planner
    noise = cfg.noise(arm.n)
    stage("planning the shaped hit and the comparisons")
    shaped = plan_hit(arm, cfg.target, cfg.velocity, settings=settings)
    plans = {"shaped": shaped}
    plans |= {n: comparison_plan(arm, n, shaped, settings=settings)
              for n in ("baseline", "hit-config-only", "fig3")}
    # Each trajectory's bat faces the hitting direction at that trajectory's own hitting pose.
    geometries = {n: _geometry(arm, plans[n], shaped) for n in EXPERIMENT_NAMES}
    lap("planning")
    phase1_random = hitting_configurations(
        arm, shaped.target, shaped.hit_velocity, method="random", eps=settings.eps,
        step_ratio=settings.step_ratio, max_iterations=settings.max_iterations, runs=settings.runs,
        seed=mc.seed,
    )
    phase1_u_max = tuple(singular_directions(arm, fam.q).u_max for fam in phase1_random.families)
    lap("phase1_random")

    stage(f"planning '{ROBUST}' for the configured noise (budget {cfg.robust_budget})")
    plans[ROBUST] = _robust_plan(arm, shaped, noise, cfg.robust_budget, settings)
    geometries[ROBUST] = _geometry(arm, plans[ROBUST], shaped)
    robust_plans = {CONFIGURED: plans[ROBUST]}
    robust_geometries = {CONFIGURED: geometries[ROBUST]}
    lap("robust_planning")

    stage(f"section II-B: {' and '.join(map(str, cfg.section2_trials))} trials of the Fig. 3 motion")
    section2 = tuple(reproduce_section2(arm, trials=t, seed=mc.seed, engine=mc.engine,
                                        threads=mc.threads, progress=False)
                     for t in cfg.section2_trials)
    lap("section2")

    brake = Brake.for_arm(arm, settings.brake_damping)
    coasting: dict[str, tuple[Ensemble, HitOutcome]] = {}
    experiments: dict[str, ExperimentResult] = {}
    for name in TRAJECTORY_NAMES:
        stage(f"section IV: {mc.trials} noisy swings of '{name}' at the ball")
        coasting[name] = coasting_outcome(arm, plans[name], geometries[name], noise, mc=mc)
        experiments[name] = run_experiment(arm, plans[name], geometries[name], noise, mc=mc, brake=brake,
                                           brake_trigger=cfg.brake_trigger, coasting=coasting[name])
    lap("experiment")

    stage(f"the other readings of the paper's noise ('{ROBUST}' planned for each)")
    cache = _plan_ahead(arm, shaped, noise, cfg)  # every other robust plan, over the cores
    lap("robust_planning_ahead")
    readings: dict[str, dict[str, dict[str, object]]] = {}
    reading_noise: dict[str, GaussianWhiteNoise] = {CONFIGURED: noise}
    for label, var, period in _readings(arm.n, cfg):
        noise_of = reading_noise[label] = replace(cfg, noise_variance=var, noise_period=period).noise(arm.n)
        robust_plans[label] = _robust_plan(arm, shaped, noise_of, cfg.robust_other_budget, settings,
                                           cache=cache)
        robust_geometries[label] = _geometry(arm, robust_plans[label], shaped)
        readings[label] = {
            name: outcome_stats(coasting_outcome(arm, plans[name], geometries[name], noise_of, mc=mc)[1])
            for name in EXPERIMENT_NAMES
        }
        readings[label][ROBUST] = outcome_stats(
            coasting_outcome(arm, robust_plans[label], robust_geometries[label], noise_of, mc=mc)[1])
    lap("readings")

    swept = TRAJECTORY_NAMES if cfg.robust_sweep else EXPERIMENT_NAMES
    stage(f"noise sweep: {len(cfg.sweep_scales)}+ intensities x {len(swept)} trajectories")
    rate_lists: dict[str, list[float]] = {n: [] for n in swept}
    scales: list[float] = []
    sweep_noise: list[GaussianWhiteNoise] = []
    sweep_robust: list[tuple[HittingPlan, BatBall]] = []

    def sweep_point(scale: float) -> None:
        scaled = GaussianWhiteNoise(noise.variance * scale, period=noise.period)
        scales.append(float(scale))
        sweep_noise.append(scaled)
        same = _same_noise(scaled, noise)  # scale 1: the configured noise, whose trials we have
        for name in EXPERIMENT_NAMES:
            if same:
                out = coasting[name][1]
            else:
                _, out = coasting_outcome(arm, plans[name], geometries[name], scaled, mc=mc)
            rate_lists[name].append(out.hit_rate)
        if not cfg.robust_sweep:
            return
        if same:
            sweep_robust.append((plans[ROBUST], geometries[ROBUST]))
            out = coasting[ROBUST][1]
        else:
            plan = _robust_plan(arm, shaped, scaled, cfg.robust_other_budget, settings, cache=cache)
            sweep_robust.append((plan, _geometry(arm, plan, shaped)))
            _, out = coasting_outcome(arm, *sweep_robust[-1], scaled, mc=mc)
        rate_lists[ROBUST].append(out.hit_rate)

    for scale in cfg.sweep_scales:
        sweep_point(scale)
    for scale in cfg.sweep_extend:  # upward until even the best trajectory hits less than half
        judged = (ROBUST,) if cfg.robust_sweep else EXPERIMENT_NAMES
        best = max(rate_lists[n][-1] for n in judged)
        if best < 0.5:
            break
        sweep_point(scale)
    intensity = np.array([float(np.mean(noise.intensity)) * s for s in scales])
    rates = {n: np.array(v) for n, v in rate_lists.items()}
    lap("sweep")

    stage("braking-trigger ablation")
    ablation = {cfg.brake_trigger: {n: e.stats() for n, e in experiments.items()}}
    other = next(b for b in BRAKE_TRIGGERS if b != cfg.brake_trigger)
    ablation[other] = {
        n: run_experiment(arm, plans[n], geometries[n], noise, mc=mc, brake=brake, brake_trigger=other,
                          coasting=coasting[n]).stats()
        for n in TRAJECTORY_NAMES
    }
    lap("ablation")

    stage("fast hit evaluator against MuJoCo contact")
    contact = {n: mujoco_contact(arm, plans[n], geometries[n], coasting[n][1], noise, mc)
               for n in TRAJECTORY_NAMES}
    lap("contact_check")

    # The predictions, on each cell's own geometry and noise object (no stage of their own: they
    # take about a second). The linearisation of a coasting swing does not depend on the noise.
    steps = {n: linearise_steps(arm, plans[n].coasting()) for n in TRAJECTORY_NAMES}
    predictions = {
        label: {n: predict_hit(arm, plans[n], geometries[n], noise_of, steps=steps[n])
                for n in EXPERIMENT_NAMES}
        for label, noise_of in reading_noise.items()
    }
    for label, noise_of in reading_noise.items():
        predictions[label][ROBUST] = predict_hit(
            arm, robust_plans[label], robust_geometries[label], noise_of,
            steps=steps[ROBUST] if label == CONFIGURED else None)
    predicted_rates: dict[str, Array] = {n: np.empty(len(scales)) for n in swept}
    for i, scaled in enumerate(sweep_noise):
        same = _same_noise(scaled, noise)  # scale 1: the configured reading's prediction
        for n in EXPERIMENT_NAMES:
            pred = (predictions[CONFIGURED][n] if same
                    else predict_hit(arm, plans[n], geometries[n], scaled, steps=steps[n]))
            predicted_rates[n][i] = pred.hit_probability
        if cfg.robust_sweep:
            pred = (predictions[CONFIGURED][ROBUST] if same
                    else predict_hit(arm, *sweep_robust[i], scaled))
            predicted_rates[ROBUST][i] = pred.hit_probability
    s2 = section2[-1]
    section2_prediction = predict_errors(arm, s2.nominal, s2.ensemble.noise)
    lap("prediction")

    attribution: dict[str, dict[str, dict[str, object]]] = {}
    if cfg.attribution:
        stage("attribution: each decision variable freed alone")
        one_ms = GaussianWhiteNoise([16.0] * arm.n, period=1e-3)
        reuse = {CONFIGURED: plans[ROBUST]}
        reading = _reading_noise(arm.n, cfg, ATTRIBUTION_1MS)
        if ATTRIBUTION_1MS in robust_plans and reading is not None and _same_noise(one_ms, reading):
            reuse[ATTRIBUTION_1MS] = robust_plans[ATTRIBUTION_1MS]
        attribution = _attribution(arm, shaped, {CONFIGURED: noise, ATTRIBUTION_1MS: one_ms}, cfg,
                                   reuse=reuse, cache=cache)
        lap("attribution")
    return StudyResult(
        config=cfg, arm=arm, plans=plans, geometries=geometries, section2=section2,
        experiments=experiments, readings=readings, sweep_intensity=intensity, sweep_hit_rate=rates,
        ablation=ablation, contact=contact, phase1_random=phase1_random, phase1_u_max=phase1_u_max,
        engine=mc.engine_name, predictions=predictions, sweep_predicted_hit_rate=predicted_rates,
        section2_prediction=section2_prediction, seconds=seconds, sweep_scales=tuple(scales),
        robust_plans=robust_plans, sweep_robust_plans=tuple(p for p, _ in sweep_robust),
        attribution=attribution,
    )


def _geometry(arm: Arm, plan: HittingPlan, shaped: HittingPlan) -> BatBall:
    """The bat facing the hitting direction at ``plan``'s own hitting pose; the ball at the target."""
    return plan_bat(arm, plan.q[plan.hit_index], shaped.hit_velocity, shaped.target)


Job = tuple[Arm, HittingPlan, GaussianWhiteNoise, int, PlannerSettings, tuple[str, ...], str]


def _job_key(noise: GaussianWhiteNoise, budget: int, free: tuple[str, ...], name: str) -> tuple:
    return (tuple(noise.variance.tolist()), noise.period, budget, tuple(free), name)


def _plan_job(job: Job) -> HittingPlan:
    arm, shaped, noise, budget, settings, free, name = job
    return _robust_plan(arm, shaped, noise, budget, settings, free=free, name=name)


def _plan_ahead(arm: Arm, shaped: HittingPlan, noise: GaussianWhiteNoise, cfg: StudyConfig
                ) -> dict[tuple, HittingPlan]:
    """The robust plans the readings, the sweep and the attribution will ask for, planned at once
    over the cores (:func:`~dynshape.experiments.parallel.parallel_map`; each plan is the same
    wherever it is made), keyed by :func:`_job_key`."""
    budget, settings = cfg.robust_other_budget, cfg.planner
    wanted: list[tuple[GaussianWhiteNoise, tuple[str, ...], str]] = [
        (replace(cfg, noise_variance=var, noise_period=period).noise(arm.n), VARIABLES, ROBUST)
        for _, var, period in _readings(arm.n, cfg)
    ]
    if cfg.robust_sweep:
        for scale in (*cfg.sweep_scales, *cfg.sweep_extend):
            scaled = GaussianWhiteNoise(noise.variance * scale, period=noise.period)
            if not _same_noise(scaled, noise):
                wanted.append((scaled, VARIABLES, ROBUST))
    if cfg.attribution:
        for noise_of in (noise, GaussianWhiteNoise([16.0] * arm.n, period=1e-3)):
            wanted += [(noise_of, free, f"attribution-{row}") for row, free in ATTRIBUTION_ROWS.items()
                       if free and free != VARIABLES]
    keys, jobs = [], []
    for noise_of, free, name in wanted:
        key = _job_key(noise_of, budget, free, name)
        if key not in keys:
            keys.append(key)
            jobs.append((arm, shaped, noise_of, budget, settings, free, name))
    return dict(zip(keys, parallel_map(_plan_job, jobs, workers=cfg.workers)))


def _robust_plan(arm: Arm, shaped: HittingPlan, noise: GaussianWhiteNoise, budget: int,
                 settings: PlannerSettings, *, free: tuple[str, ...] = VARIABLES,
                 name: str = ROBUST, cache: dict[tuple, HittingPlan] | None = None) -> HittingPlan:
    """``plan_hit(..., objective='hit-probability', noise=noise, budget=budget)`` for ``shaped``'s
    task, without planning ``shaped`` again; ``free`` as in :func:`~dynshape.planning.optimise_hit`;
    taken from ``cache`` where it was planned ahead."""
    if cache is not None and (hit := cache.get(_job_key(noise, budget, free, name))) is not None:
        return hit
    traj, choice = optimise_hit(arm, shaped, noise, budget=budget, free=free)
    plan = plan_from_trajectory(arm, traj, name=name, target=shaped.target, hit_velocity=shaped.hit_velocity,
                                control_period=shaped.control_period, settings=settings)
    return replace(plan, robust=choice)


def _paper_state_quintic(arm: Arm, shaped: HittingPlan, settings: PlannerSettings) -> HittingPlan:
    """The attribution's "none freed": a quintic from the paper plan's start to its hitting
    configuration, ending with ``qd = J^+ v``, in its swing duration."""
    q_h = shaped.q[shaped.hit_index]
    qd_h = np.linalg.pinv(arm.jacobian(q_h)) @ shaped.hit_velocity
    traj = QuinticTrajectory.from_boundary(shaped.q[0], q_h, shaped.swing_duration, qdf=qd_h)
    return plan_from_trajectory(arm, traj, name="attribution-none", target=shaped.target,
                                hit_velocity=shaped.hit_velocity, control_period=shaped.control_period,
                                settings=settings)


def _attribution(arm: Arm, shaped: HittingPlan, noises: dict[str, GaussianWhiteNoise], cfg: StudyConfig,
                 *, reuse: dict[str, HittingPlan], cache: dict[tuple, HittingPlan] | None = None
                 ) -> dict[str, dict[str, dict[str, object]]]:
    """For each noise, each row of :data:`ATTRIBUTION_ROWS`: its plan's predicted P_hit, its
    simulated hit rate (``cfg.mc``'s coasting trials) and both gains over the row "none".
    The rows that free some variables are planned with ``cfg.robust_other_budget``; the row "all" is
    ``reuse[noise]``, the study's own robust plan for that noise, where there is one."""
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
                plan = _robust_plan(arm, shaped, noise, cfg.robust_other_budget, cfg.planner, free=free,
                                    name=f"attribution-{row}", cache=cache)
            geo = _geometry(arm, plan, shaped)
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
                "choice": _choice_summary(plan) if plan.robust is not None else None,
            }
        base = rows["none"]
        for r in rows.values():
            for key, gain in (("predicted_hit_probability", "predicted_gain"),
                              ("simulated_hit_rate", "simulated_gain")):
                r[gain] = float(r[key]) - float(base[key])  # type: ignore[arg-type]
        out[label] = rows
    return out


def _same_noise(a: NoiseModel, b: NoiseModel) -> bool:
    """Whether ``a`` and ``b`` draw the same noise: both Gaussian white, equal variances and period."""
    return (isinstance(a, GaussianWhiteNoise) and isinstance(b, GaussianWhiteNoise)
            and a.variance.shape == b.variance.shape and bool(np.all(a.variance == b.variance))
            and a.period == b.period)


def _reading_noise(n: int, cfg: StudyConfig, label: str) -> GaussianWhiteNoise | None:
    """The noise of the other reading called ``label`` (see :func:`_readings`), or None."""
    for name, var, period in _readings(n, cfg):
        if name == label:
            return GaussianWhiteNoise(np.array(var), period=period)
    return None


def _readings(n: int, cfg: StudyConfig) -> list[tuple[str, tuple[float, ...], float]]:
    """The paper's '(16, 16)' read two other ways (DESIGN §4), besides the configured one."""
    out = []
    if n == 3:
        out.append(("sigma2_16_16_0_at_0.1ms", (16.0, 16.0, 0.0), DEFAULT_NOISE_PERIOD))
    out.append(("sigma2_16_at_1ms", (16.0,) * n, 1e-3))
    return out
