"""The study of any arm: what ``dynshape study`` runs before it writes a report.

:func:`run_arm_study` takes an :class:`~dynshape.model.Arm` from the user's URDF, a target and a
hitting velocity, and computes:

- the paper's plan (``shaped``, :func:`~dynshape.planning.plan_hit`), with every phase-1 family;
- ``baseline`` (docs/design.md §7: the IK solution at the target nearest the middle of the joint ranges,
  same start and duration as ``shaped``, ending with q' = J^+ v) and ``hit-config-only`` (a quintic
  to the shaped hitting state); ``robust`` (the robust planner, planar and 3-D tasks)
  unless it is switched off;
- a noise-free replay of ``shaped`` in the MuJoCo plant (the distance of its task point from the
  target at the hit);
- the Monte Carlo of every trajectory under the configured noise (coasting after the hit: what the
  ``after-hit`` braking trigger decides on), with the compiled engine;
- the engines compared on the first ``check_trials`` of those trials (the compiled engine against
  the MuJoCo plant, final joint states; trials that crossed a joint limit are flagged);
- the MuJoCo contact check: the same trials rolled through the plant with the bat and ball;
- the predicted error covariance along each swing (u_max and the noise direction against the path)
  and the predicted hit probability.

It returns an :class:`ArmStudyResult`; :mod:`dynshape.report.arm_report` writes it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dynshape import paper
from dynshape.analysis import ErrorPrediction, HitPrediction, axis_angle, predict_errors, predict_hit
from dynshape.analysis.bat import BatBall, BatSize, plan_bat
from dynshape.analysis.hitting import HitOutcome
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.experiments.experiment import (
    MonteCarloSettings,
    coasting_outcome,
    outcome_stats,
)
from dynshape.experiments.study_stages import mujoco_contact
from dynshape.experiments.study_values import ContactCheck, plan_summary
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan, comparison_plan, plan_hit
from dynshape.planning.comparison import baseline_configuration
from dynshape.planning.settings import PlannerSettings
from dynshape.progress import StageClock
from dynshape.simulation.ensemble import Ensemble
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.validation import as_count, as_positive, as_vector

__all__ = ["ArmStudyConfig", "ArmStudyResult", "EngineCheck", "arm_stage_count", "run_arm_study"]

Array = NDArray[np.float64]

#: Task speed [m/s] above which a sample counts as moving for the direction statistics.
_MOVING = 0.05


@dataclass(frozen=True)
class ArmStudyConfig:
    """What :func:`run_arm_study` runs.

    Attributes
    ----------
    target, velocity
        Hitting point (m,) [m] and hitting velocity (m,) [m/s] in the arm's task coordinates.
    mc
        Noisy trials per trajectory, their seed and the rollout engine (default 1000 trials, seed 0,
        the compiled engine).
    noise_variance, noise_period
        Per-sample torque-noise variance [N^2 m^2], one per joint or one for all (default the
        paper's 16), and the sample period Δ_n [s] (default 0.1 ms).
    check_trials
        Trials (the first ones of the Monte Carlo) replayed in MuJoCo for the engine comparison and
        the contact check (default 200: MuJoCo is the slow engine).
    robust
        Plan ``robust`` (the robust planner; default ``True``).
    robust_budget
        Predictions the robust planner may spend.
    planner
        The planner's settings (default :meth:`PlannerSettings.for_arm`).
    bat_width, ball_diameter
        The bat (paddle) width and the ball diameter [m] (default the paper's).
    """

    target: tuple[float, ...]
    velocity: tuple[float, ...]
    mc: MonteCarloSettings = field(default_factory=lambda: MonteCarloSettings(trials=1000))
    noise_variance: tuple[float, ...] = (paper.NOISE_VARIANCE[0],)
    noise_period: float = paper.NOISE_PERIOD
    check_trials: int = 200
    robust: bool = True
    robust_budget: int = 40
    planner: PlannerSettings | None = None
    bat_width: float = paper.BAT_WIDTH
    ball_diameter: float = paper.BALL_DIAMETER

    def __post_init__(self) -> None:
        if not isinstance(self.mc, MonteCarloSettings):
            raise InvalidInputError(f"`mc` must be a MonteCarloSettings, got {type(self.mc).__name__}")
        as_vector("target", self.target)
        as_vector("velocity", self.velocity)
        var = as_vector("noise_variance", self.noise_variance)
        if np.any(var < 0):
            raise InvalidInputError(f"`noise_variance` must be >= 0, got {var.tolist()}")
        as_positive("noise_period", self.noise_period)
        as_count("check_trials", self.check_trials, minimum=1)
        as_count("robust_budget", self.robust_budget, minimum=8)
        BatSize(bat_width=self.bat_width, ball_diameter=self.ball_diameter)  # checks the sizes
        if self.planner is not None and not isinstance(self.planner, PlannerSettings):
            raise InvalidInputError(f"`planner` must be a PlannerSettings, got {type(self.planner).__name__}")

    @property
    def size(self) -> BatSize:
        """The bat's and the ball's sizes (the paddle's thickness the paper's)."""
        return BatSize(bat_width=self.bat_width, ball_diameter=self.ball_diameter)

    def noise(self, n: int) -> GaussianWhiteNoise:
        """The configured noise for an ``n``-joint arm (one variance applies to every joint)."""
        return GaussianWhiteNoise.for_joints(self.noise_variance, n, period=self.noise_period)


@dataclass(frozen=True)
class EngineCheck:
    """The compiled engine against the MuJoCo plant on the same noisy trials of one trajectory.

    ``difference`` (B,) is the largest |q_compiled - q_mujoco| over the joints at the last sample
    [rad]; ``flagged`` (B,) the trials either engine saw cross a joint limit (where the plants may
    rightly differ: MuJoCo enforces the limits).
    """

    name: str
    engine: str
    difference: Array
    flagged: NDArray[np.bool_]

    def summary(self) -> dict[str, object]:
        clean = self.difference[~self.flagged]
        return {
            "trials": int(self.difference.size), "engine": self.engine,
            "max_difference_rad": float(clean.max()) if clean.size else None,
            "flagged_limit_crossings": int(self.flagged.sum()),
            "max_difference_flagged_rad": float(self.difference[self.flagged].max()) if self.flagged.any()
            else None,
        }


@dataclass(frozen=True)
class ArmStudyResult:
    """Everything :func:`run_arm_study` computed (see the module docstring).

    ``outcomes[name]`` are the fast evaluator's verdicts on the coasting trials of each trajectory;
    ``errors[name]`` the predicted error covariance along its coasting swing; ``predictions[name]``
    the predicted hit; ``replay_error`` the distance [m] of the noise-free MuJoCo
    replay's task point from the target at the hit; ``robust_reason`` why ``robust`` is absent;
    ``skipped[name]`` why a comparison could not be made (e.g. its quintic leaves the joint limits).
    """

    config: ArmStudyConfig
    arm: Arm
    plans: dict[str, HittingPlan]
    geometries: dict[str, BatBall]
    outcomes: dict[str, HitOutcome]
    ensembles: dict[str, Ensemble]
    errors: dict[str, ErrorPrediction]
    predictions: dict[str, HitPrediction]
    engines: dict[str, EngineCheck]
    contact: dict[str, ContactCheck]
    replay_error: float
    engine: str
    robust_reason: str | None = None
    skipped: dict[str, str] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)

    def noise_path_angles(self, name: str) -> tuple[Array, Array, Array]:
        """Time (K,) [s] and the angles [rad] of u_max and of the noise direction to the path
        tangent along ``name``'s swing (NaN where the tool moves slower than 0.05 m/s or after the hit)."""
        err, plan = self.errors[name], self.plans[name]
        n = self.arm.n
        vel = np.einsum("kij,kj->ki", self.arm.jacobian_batch(err.state[:, :n]), err.state[:, n:])
        moving = (np.linalg.norm(vel, axis=1) > _MOVING) & (err.t <= plan.t_hit + 1e-12)
        nan = np.full(err.t.size, np.nan)
        return (err.t, np.where(moving, axis_angle(err.u_max, vel), nan),
                np.where(moving, axis_angle(err.noise_direction, vel), nan))

    def summary(self) -> dict[str, object]:
        """The JSON summary: ``results.<name>.{hits, trials, hit_rate, ball_direction_deg, ...}`` as in
        ``dynshape reproduce``, and the plans, checks and predictions."""
        shaped = self.plans["shaped"]
        noise = self.config.noise(self.arm.n)
        d = shaped.details
        plans: dict[str, object] = {}
        for name, plan in self.plans.items():
            _, umax, ndir = self.noise_path_angles(name)
            plans[name] = plan_summary(plan) | {
                "noise_direction_vs_path_deg": {"mean": _nanmean_deg(ndir)},
                "u_max_vs_path_deg": {"mean": _nanmean_deg(umax)},
                "hitting_configuration_deg": np.rad2deg(plan.q[plan.hit_index]).tolist(),
                "braking_s": float(plan.t[-1] - plan.t_hit),
                "verified": plan.verify(self.arm).ok,
            }
        out: dict[str, object] = {
            "arm": {"urdf": str(self.arm.urdf_path), "tip": self.arm.tip_frame, "n": self.arm.n,
                    "m": self.arm.m, "redundancy": self.arm.n - self.arm.m,
                    "task_axes": "".join("xyz"[a] for a in self.arm.task_axes),
                    "gravity_mps2": self.arm.gravity.tolist(), "joint_names": list(self.arm.joint_names)},
            "seed": self.config.mc.seed, "trials": self.config.mc.trials, "engine": self.engine,
            "noise": {"variance_n2m2": noise.variance.tolist(), "period_s": noise.period,
                      "intensity_n2m2s": noise.intensity.tolist()},
            "target_m": list(self.config.target), "hit_velocity_mps": list(self.config.velocity),
            "families": [] if d is None else [
                {"q_deg": np.rad2deg(f.q).tolist(), "deviation_deg": float(np.rad2deg(f.deviation)),
                 "within_limits": bool(f.within_limits),
                 "path_alignment_deg": float(np.rad2deg(a)) if np.isfinite(a) else None,
                 "chosen": i == d.chosen}
                for i, (f, a) in enumerate(zip(d.phase1.families, d.family_alignment))
            ],
            "plans": plans,
            "results": {name: outcome_stats(o) for name, o in self.outcomes.items()},
            "replay_error_m": self.replay_error,
            "engine_check": {name: c.summary() for name, c in self.engines.items()},
            "contact_check": {name: c.summary() for name, c in self.contact.items()},
            "prediction": {name: p.summary() for name, p in self.predictions.items()},
            "robust_reason": self.robust_reason,
            "skipped": self.skipped,
            "seconds": self.seconds,
        }
        return out


def _nanmean_deg(a: Array) -> float | None:
    ok = np.isfinite(a)
    return float(np.rad2deg(a[ok].mean())) if ok.any() else None


def arm_stage_count(arm: Arm, config: ArmStudyConfig) -> int:
    """How many stages :func:`run_arm_study` announces through ``on_stage``."""
    return 5 + int(bool(config.robust))


def run_arm_study(
    arm: Arm, config: ArmStudyConfig, *, on_stage: Callable[[str], None] | None = None
) -> ArmStudyResult:
    """Run the study of ``config`` on ``arm`` (see the module docstring).

    ``on_stage(label)`` is called as each stage starts, with labels ``"[i/N] what"``.

    Raises
    ------
    InvalidInputError, InfeasibleError
        From the planner (target out of reach, a speed beyond the torque limits, ...).
    """
    if not isinstance(config, ArmStudyConfig):
        raise InvalidInputError(f"`config` must be an ArmStudyConfig, got {type(config).__name__}")
    reason = None if config.robust else "not asked for"
    clock = StageClock(arm_stage_count(arm, config), on_stage)
    stage, lap, seconds = clock.stage, clock.lap, clock.seconds

    noise = config.noise(arm.n)
    settings = config.planner if config.planner is not None else PlannerSettings.for_arm(arm)
    mc = config.mc
    stage("planning the shaped hit and the comparisons")
    shaped = plan_hit(arm, config.target, config.velocity, settings=settings)
    plans = {"shaped": shaped}
    skipped: dict[str, str] = {}
    comparisons: dict[str, Callable[[], HittingPlan]] = {
        "baseline": lambda: comparison_plan(
            arm, "baseline", shaped, settings=settings,
            q_final=baseline_configuration(arm, shaped.target, seeds=shaped.q[shaped.hit_index])),
        "hit-config-only": lambda: comparison_plan(arm, "hit-config-only", shaped, settings=settings),
    }
    for name, make in comparisons.items():  # a comparison that cannot be made is reported, not fatal
        try:
            plans[name] = make()
        except (InvalidInputError, InfeasibleError) as exc:
            skipped[name] = str(exc)
    lap("planning")
    if config.robust:
        stage(f"planning 'robust' for the configured noise (budget {config.robust_budget})")
        plans["robust"] = plan_hit(arm, config.target, config.velocity, settings=settings,
                                   objective="robust", noise=noise, budget=config.robust_budget)
        lap("robust_planning")
    geometries = {name: plan_bat(arm, p.q[p.hit_index], shaped.hit_velocity, shaped.target, config.size)
                  for name, p in plans.items()}

    stage("a noise-free replay of 'shaped' in MuJoCo")
    replay = monte_carlo(arm, shaped.nominal, None, trials=1, engine="mujoco", progress=False)
    replay_error = float(np.linalg.norm(replay.position[0, shaped.hit_index] - shaped.target))
    lap("replay")

    stage(f"{mc.trials} noisy swings of each trajectory at the ball")
    ensembles: dict[str, Ensemble] = {}
    outcomes: dict[str, HitOutcome] = {}
    for name, plan in plans.items():
        ensembles[name], outcomes[name] = coasting_outcome(arm, plan, geometries[name], noise, mc=mc)
    lap("monte_carlo")

    check = min(config.check_trials, mc.trials)
    stage(f"the engines and MuJoCo's contact compared on {check} trials")
    check_mc = MonteCarloSettings(trials=check, seed=mc.seed, engine="mujoco", threads=mc.threads)
    engines: dict[str, EngineCheck] = {}
    contact: dict[str, ContactCheck] = {}
    for name, plan in plans.items():
        if mc.engine_name != "mujoco":
            engines[name] = _engine_check(arm, plan, ensembles[name], noise, check_mc)
        contact[name] = mujoco_contact(arm, plan, geometries[name], _first(outcomes[name], check), noise,
                                       check_mc)
    lap("checks")

    stage("the predicted error covariance along every swing")
    errors = {name: predict_errors(arm, plan.coasting(), noise) for name, plan in plans.items()}
    predictions = {name: predict_hit(arm, plan, geometries[name], noise) for name, plan in plans.items()}
    lap("prediction")
    return ArmStudyResult(
        config=config, arm=arm, plans=plans, geometries=geometries, outcomes=outcomes, ensembles=ensembles,
        errors=errors, predictions=predictions, engines=engines, contact=contact, replay_error=replay_error,
        engine=mc.engine_name, robust_reason=reason, skipped=skipped, seconds=seconds,
    )


def _first(outcome: HitOutcome, count: int) -> HitOutcome:
    """The first ``count`` trials of ``outcome``."""
    fields = {k: getattr(outcome, k)[:count] for k in outcome.__dataclass_fields__}
    return type(outcome)(**fields)


def _engine_check(arm: Arm, plan: HittingPlan, ens: Ensemble, noise: GaussianWhiteNoise,
                  check_mc: MonteCarloSettings) -> EngineCheck:
    """The first trials of ``ens`` again in the MuJoCo plant, without the bat and ball."""
    other = monte_carlo(arm, plan.coasting(), noise, trials=check_mc.trials, seed=check_mc.seed,
                        engine="mujoco", threads=check_mc.threads, progress=False)
    b = check_mc.trials
    diff = np.max(np.abs(ens.q[:b, -1] - other.q[:, -1]), axis=1)
    flagged = _limit_flags(ens, b) | _limit_flags(other, b)
    return EngineCheck(name=plan.name, engine=ens.engine, difference=diff, flagged=flagged)


def _limit_flags(ens: Ensemble, count: int) -> NDArray[np.bool_]:
    """The trials of ``ens`` (first ``count``) that crossed a joint limit, as the engine flagged them."""
    flags = getattr(ens, "limit_crossed", None)
    return np.zeros(count, bool) if flags is None else np.asarray(flags[:count], bool)
