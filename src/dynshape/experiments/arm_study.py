"""The study of any arm: what ``dynshape study`` runs before it writes a report.

:func:`run_arm_study` takes an :class:`~dynshape.model.Arm` from the user's URDF and a task (a
target and a hitting velocity, or a whole :class:`~dynshape.task.HitTask`), and computes one row per
trajectory (:data:`ROWS`), each on its own (docs/design.md §8 "Rows"):

- the paper's plan (``shaped``, :func:`~dynshape.planning.plan_hit`), with every phase-1 family;
- ``baseline`` (docs/design.md §7: the IK solution at the target nearest the middle of the joint ranges,
  same start and duration as ``shaped``, ending with q' = J^+ v) and ``hit-config-only`` (a quintic
  to the shaped hitting state); both are built from the paper's plan;
- ``robust`` (:func:`~dynshape.experiments.robust_jobs.task_robust_plan`: the task planner on the
  whole task, seeded by ``shaped`` where there is one) unless it is switched off.

A row whose planner cannot plan the task, whose plan depends on an infeasible one, or whose plan
breaks a torque, joint-velocity or joint limit (:mod:`~dynshape.experiments.rows`) is infeasible:
it holds its one-line reason (:attr:`ArmStudyResult.infeasible`) and no hit rate; the study goes on
with the others. For the rows it judges it computes

- a noise-free replay of ``shaped`` in the MuJoCo plant (the distance of its task point from the
  target at the hit), where ``shaped`` is feasible;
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
from dynshape.experiments.contact import ContactCheck, mujoco_contact
from dynshape.experiments.experiment import (
    MAX_TRIALS,
    MonteCarloSettings,
    coasting_outcome,
)
from dynshape.experiments.gain_section import GAIN_SCALES, GainSection, gain_section
from dynshape.experiments.robust_jobs import task_robust_plan
from dynshape.experiments.rows import breach_reason, depends_on_paper, row_stats
from dynshape.experiments.study_values import plan_summary
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise, NoiseModel, as_noise
from dynshape.planning import HittingPlan, comparison_plan, plan_hit
from dynshape.planning.comparison import baseline_configuration
from dynshape.planning.settings import PlannerSettings
from dynshape.progress import StageClock
from dynshape.simulation.ensemble import Ensemble
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.task import HitTask
from dynshape.validation import as_count, as_positive, as_vector

__all__ = ["ROWS", "ArmStudyConfig", "ArmStudyResult", "EngineCheck", "arm_stage_count", "run_arm_study"]

#: The study's rows, in report order.
ROWS = ("shaped", "baseline", "hit-config-only", "robust")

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
    noise_model
        A noise model to use instead (any the prediction takes, docs/guide/noise.md: per-motor
        white noise, signal-dependent noise, a gain error, their sum), or ``None``: the white noise
        of ``noise_variance`` and ``noise_period``. ``dynshape study`` gives a URDF arm per-motor
        noise, sigma_i = (4/60) tau_max,i, unless told otherwise.
    check_trials
        Trials (the first ones of the Monte Carlo) replayed in MuJoCo for the engine comparison and
        the contact check (default 200: MuJoCo is the slow engine).
    robust
        Plan ``robust`` (the robust planner; default ``True``).
    gain_section
        Judge every row under joint PD at each gain scale (:mod:`~dynshape.experiments.gain_section`).
    robust_budget
        Predictions the robust planner may spend.
    planner
        The planner's settings (default :meth:`PlannerSettings.for_arm`).
    bat_width, ball_diameter
        The bat (paddle) width and the ball diameter [m] (default the paper's).
    task
        The whole task (:class:`~dynshape.task.HitTask`: start, hit time or window, minimum run-up,
        moving ball, direction tolerance), or ``None``: the target and velocity alone, at the bat's
        sizes above. Its target, velocity and bat must be the ones above
        (:meth:`for_task` fills them in). The task goes to the robust row; the paper's planner and
        its comparisons take its target and velocity; success is judged at its tolerance.
    """

    target: tuple[float, ...]
    velocity: tuple[float, ...]
    mc: MonteCarloSettings = field(default_factory=lambda: MonteCarloSettings(trials=1000))
    noise_variance: tuple[float, ...] = (paper.NOISE_VARIANCE[0],)
    noise_period: float = paper.NOISE_PERIOD
    noise_model: NoiseModel | None = None
    check_trials: int = 200
    robust: bool = True
    gain_section: bool = True
    robust_budget: int = 40
    planner: PlannerSettings | None = None
    bat_width: float = paper.BAT_WIDTH
    ball_diameter: float = paper.BALL_DIAMETER
    task: HitTask | None = None

    @classmethod
    def for_task(cls, task: HitTask, **given: object) -> ArmStudyConfig:
        """The study of ``task`` (its target, velocity and bat sizes; the rest from ``given``)."""
        if not isinstance(task, HitTask):
            raise InvalidInputError(f"`task` must be a HitTask, got {type(task).__name__}")
        return cls(target=tuple(task.target.tolist()), velocity=tuple(task.velocity.tolist()),
                   bat_width=task.bat.bat_width, ball_diameter=task.bat.ball_diameter, task=task,
                   **given)  # type: ignore[arg-type]

    def hit_task(self) -> HitTask:
        """The task studied: :attr:`task`, or the target and velocity at the bat's sizes."""
        if self.task is not None:
            return self.task
        return HitTask(target=np.asarray(self.target, float), velocity=np.asarray(self.velocity, float),
                       bat=self.size)

    def __post_init__(self) -> None:
        if not isinstance(self.mc, MonteCarloSettings):
            raise InvalidInputError(f"`mc` must be a MonteCarloSettings, got {type(self.mc).__name__}")
        as_vector("target", self.target)
        as_vector("velocity", self.velocity)
        var = as_vector("noise_variance", self.noise_variance)
        if np.any(var < 0):
            raise InvalidInputError(f"`noise_variance` must be >= 0, got {var.tolist()}")
        as_positive("noise_period", self.noise_period)
        if self.noise_model is not None and not isinstance(self.noise_model, NoiseModel):
            raise InvalidInputError(f"`noise_model` must be a NoiseModel or None, got "
                                    f"{type(self.noise_model).__name__}")
        as_count("check_trials", self.check_trials, minimum=1, maximum=MAX_TRIALS)
        as_count("robust_budget", self.robust_budget, minimum=8)
        BatSize(bat_width=self.bat_width, ball_diameter=self.ball_diameter)  # checks the sizes
        if self.planner is not None and not isinstance(self.planner, PlannerSettings):
            raise InvalidInputError(f"`planner` must be a PlannerSettings, got {type(self.planner).__name__}")
        if self.task is not None:
            if not isinstance(self.task, HitTask):
                raise InvalidInputError(f"`task` must be a HitTask or None, got {type(self.task).__name__}")
            t = self.task
            same = (np.array_equal(t.target, np.asarray(self.target, float))
                    and np.array_equal(t.velocity, np.asarray(self.velocity, float))
                    and t.bat.bat_width == self.bat_width and t.bat.ball_diameter == self.ball_diameter)
            if not same:
                raise InvalidInputError("`task` must have the study's target, velocity, bat width and ball "
                                        "diameter (build the study with ArmStudyConfig.for_task(task, ...))")

    @property
    def size(self) -> BatSize:
        """The bat's and the ball's sizes (the paddle's thickness the paper's)."""
        return BatSize(bat_width=self.bat_width, ball_diameter=self.ball_diameter)

    def noise(self, n: int) -> NoiseModel:
        """The configured noise for an ``n``-joint arm: :attr:`noise_model`, else the white noise of
        :attr:`noise_variance` (one variance applies to every joint)."""
        if self.noise_model is not None:
            return as_noise(self.noise_model, n)  # type: ignore[return-value]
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

    ``plans`` are the rows judged (made, and within the limits), in :data:`ROWS` order;
    ``outcomes[name]`` are the fast evaluator's verdicts on their coasting trials; ``errors[name]``
    the predicted error covariance along the coasting swing; ``predictions[name]`` the predicted hit;
    ``replay_error`` the distance [m] of the noise-free MuJoCo replay's task point from the target at
    the hit (``None`` where ``shaped`` is infeasible). ``infeasible[name]`` is the one-line reason of
    every row not judged (the planner's error, an infeasible plan it is built from, or the limit it
    breaks with the measured excess); ``over_limits[name]`` the plans made that break a limit
    (written to the report, never simulated).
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
    replay_error: float | None
    engine: str
    infeasible: dict[str, str] = field(default_factory=dict)
    over_limits: dict[str, HittingPlan] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    gains: GainSection | None = None

    @property
    def robust_reason(self) -> str | None:
        """Why ``robust`` is not judged (``"not asked for"`` without ``config.robust``), or ``None``."""
        return self.infeasible.get("robust")

    @property
    def skipped(self) -> dict[str, str]:
        """The comparisons not judged and why (older name; :attr:`infeasible` holds every row)."""
        return {k: v for k, v in self.infeasible.items() if k in ("baseline", "hit-config-only")}

    def rows(self) -> dict[str, dict[str, object]]:
        """Each row of :data:`ROWS`: ``{"feasible": bool, "reason": str | None}`` (``summary()["rows"]``)."""
        return {name: {"feasible": name in self.plans, "reason": self.infeasible.get(name)}
                for name in ROWS if name in self.plans or name in self.infeasible}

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
        """The JSON summary: ``rows.<name>.{feasible, reason}`` for every row, ``results.<name>.{hits,
        trials, hit_rate, ball_direction_deg, ...}`` for the judged ones as in ``dynshape reproduce``,
        the task (``HitTask.summary()``), and the plans, checks and predictions."""
        shaped = self.plans.get("shaped")
        noise = self.config.noise(self.arm.n)
        task = self.config.hit_task()
        d = None if shaped is None else shaped.details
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
        for name, plan in self.over_limits.items():
            plans[name] = plan_summary(plan) | {
                "hitting_configuration_deg": np.rad2deg(plan.q[plan.hit_index]).tolist(),
                "braking_s": float(plan.t[-1] - plan.t_hit),
                "verified": plan.verify(self.arm).ok, "over_limits": self.infeasible[name],
            }
        out: dict[str, object] = {
            "arm": {"urdf": str(self.arm.urdf_path), "tip": self.arm.tip_frame, "n": self.arm.n,
                    "m": self.arm.m, "redundancy": self.arm.n - self.arm.m,
                    "task_axes": "".join("xyz"[a] for a in self.arm.task_axes),
                    "gravity_mps2": self.arm.gravity.tolist(), "joint_names": list(self.arm.joint_names)},
            "seed": self.config.mc.seed, "trials": self.config.mc.trials, "engine": self.engine,
            "noise": noise_summary(noise),
            "target_m": list(self.config.target), "hit_velocity_mps": list(self.config.velocity),
            "task": task.summary(),
            "model_error": None if (spread := self.config.mc.model_error) is None else spread.describe(),
            **({} if (ctl := self.config.mc.controller) is None else {"controller": ctl.describe()}),
            "families": [] if d is None else [
                {"q_deg": np.rad2deg(f.q).tolist(), "deviation_deg": float(np.rad2deg(f.deviation)),
                 "within_limits": bool(f.within_limits),
                 "path_alignment_deg": float(np.rad2deg(a)) if np.isfinite(a) else None,
                 "chosen": i == d.chosen}
                for i, (f, a) in enumerate(zip(d.phase1.families, d.family_alignment))
            ],
            "rows": self.rows(),
            "plans": plans,
            "results": {name: row_stats(o, task.direction_tolerance) for name, o in self.outcomes.items()},
            "replay_error_m": self.replay_error,
            "engine_check": {name: c.summary() for name, c in self.engines.items()},
            "contact_check": {name: c.summary() for name, c in self.contact.items()},
            "prediction": {name: p.summary() for name, p in self.predictions.items()},
            "infeasible": dict(self.infeasible),
            "robust_reason": self.robust_reason,
            "skipped": self.skipped,
            "seconds": self.seconds,
        } | ({} if self.gains is None else {"gains": self.gains.summary()})
        return out


def _nanmean_deg(a: Array) -> float | None:
    ok = np.isfinite(a)
    return float(np.rad2deg(a[ok].mean())) if ok.any() else None


def arm_stage_count(arm: Arm, config: ArmStudyConfig) -> int:
    """How many stages :func:`run_arm_study` announces through ``on_stage``."""
    return 5 + int(bool(config.robust)) + int(bool(config.gain_section))


def run_arm_study(
    arm: Arm, config: ArmStudyConfig, *, on_stage: Callable[[str], None] | None = None
) -> ArmStudyResult:
    """Run the study of ``config`` on ``arm`` (see the module docstring).

    ``on_stage(label)`` is called as each stage starts, with labels ``"[i/N] what"``. A row that
    cannot be planned or breaks a limit is reported infeasible with its reason; the study goes on.

    Raises
    ------
    InvalidInputError, InfeasibleError
        From the task's own check (:meth:`HitTask.check <dynshape.task.HitTask.check>`: values
        sized for another arm, a target out of reach, ...): what no row could plan.
    """
    if not isinstance(config, ArmStudyConfig):
        raise InvalidInputError(f"`config` must be an ArmStudyConfig, got {type(config).__name__}")
    task = config.hit_task().check(arm)
    clock = StageClock(arm_stage_count(arm, config), on_stage)
    stage, lap, seconds = clock.stage, clock.lap, clock.seconds

    noise = config.noise(arm.n)
    settings = PlannerSettings.for_arm(arm) if config.planner is None else config.planner.check(arm)
    mc = config.mc
    stage("planning the shaped hit and the comparisons")
    made: dict[str, HittingPlan] = {}
    infeasible: dict[str, str] = {}
    try:
        made["shaped"] = plan_hit(arm, task.target, task.velocity, settings=settings)
    except (InvalidInputError, InfeasibleError) as exc:  # this planner's, not the task's
        infeasible["shaped"] = str(exc)
    shaped = made.get("shaped")
    comparisons: dict[str, Callable[[HittingPlan], HittingPlan]] = {
        "baseline": lambda sh: comparison_plan(
            arm, "baseline", sh, settings=settings,
            q_final=baseline_configuration(arm, sh.target, seeds=sh.q[sh.hit_index])),
        "hit-config-only": lambda sh: comparison_plan(arm, "hit-config-only", sh, settings=settings),
    }
    for name, make in comparisons.items():  # a comparison that cannot be made is reported, not fatal
        if shaped is None:
            infeasible[name] = depends_on_paper(name)
            continue
        try:
            made[name] = make(shaped)
        except (InvalidInputError, InfeasibleError) as exc:
            infeasible[name] = str(exc)
    lap("planning")
    if config.robust:
        stage(f"planning 'robust' for the configured noise (budget {config.robust_budget})")
        try:
            made["robust"] = task_robust_plan(arm, task, noise, shaped=shaped, budget=config.robust_budget,
                                              settings=settings)
        except (InvalidInputError, InfeasibleError) as exc:
            infeasible["robust"] = str(exc)
        lap("robust_planning")
    else:
        infeasible["robust"] = "not asked for"
    plans: dict[str, HittingPlan] = {}
    over_limits: dict[str, HittingPlan] = {}
    for name in ROWS:  # a plan over a limit is reported with the excess, never with a hit rate
        if name not in made:
            continue
        breach = breach_reason(arm, made[name])
        if breach is None:
            plans[name] = made[name]
        else:
            over_limits[name], infeasible[name] = made[name], f"over the limits: {breach}"
    geometries = {name: plan_bat(arm, p.q[p.hit_index], task.velocity, task.target, task.bat)
                  for name, p in plans.items()}

    stage("a noise-free replay of 'shaped' in MuJoCo")
    replay_error = None
    if shaped is not None:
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
    check_mc = MonteCarloSettings(trials=check, seed=mc.seed, engine="mujoco", threads=mc.threads,
                                  model_error=mc.model_error, controller=mc.controller)
    engines: dict[str, EngineCheck] = {}
    contact: dict[str, ContactCheck] = {}
    for name, plan in plans.items():
        if mc.engine_name != "mujoco":
            engines[name] = _engine_check(arm, plan, ensembles[name], noise, check_mc)
        contact[name] = mujoco_contact(arm, plan, geometries[name], _first(outcomes[name], check), noise,
                                       check_mc)
    lap("checks")

    stage("the predicted error covariance along every swing")
    spread, control = mc.model_error, mc.controller
    errors = {name: predict_errors(arm, plan.coasting(), noise, model_error=spread, controller=control)
              for name, plan in plans.items()}
    predictions = {name: predict_hit(arm, plan, geometries[name], noise, model_error=spread,
                                     controller=control)
                   for name, plan in plans.items()}
    lap("prediction")
    gains = None
    if config.gain_section:
        stage(f"closed loop: every row under joint PD at {len(GAIN_SCALES)} gain scales")
        gains = gain_section(arm, {"configured": plans}, {"configured": geometries}, {"configured": noise},
                             trials=mc.trials, seed=mc.seed, engine=mc.engine_name,
                             direction_tolerance=task.direction_tolerance)
        lap("gains")
    return ArmStudyResult(
        config=config, arm=arm, plans=plans, geometries=geometries, outcomes=outcomes, ensembles=ensembles,
        errors=errors, predictions=predictions, engines=engines, contact=contact, replay_error=replay_error,
        engine=mc.engine_name, infeasible={n: infeasible[n] for n in ROWS if n in infeasible},
        over_limits=over_limits, seconds=seconds, gains=gains,
    )


def _first(outcome: HitOutcome, count: int) -> HitOutcome:
    """The first ``count`` trials of ``outcome``."""
    fields = {k: getattr(outcome, k)[:count] for k in outcome.__dataclass_fields__}
    return type(outcome)(**fields)


def noise_summary(noise: NoiseModel) -> dict[str, object]:
    """The summary's ``noise``: the white noise's variance, period and intensity where it is one (the
    keys of old), the model's own description (``model``) and its one-line label (``label``)."""
    out: dict[str, object] = {}
    if isinstance(noise, GaussianWhiteNoise):
        out = {"variance_n2m2": noise.variance.tolist(), "period_s": noise.period,
               "intensity_n2m2s": noise.intensity.tolist()}
    return out | {"model": noise.describe(), "label": noise.summary()}


def _engine_check(arm: Arm, plan: HittingPlan, ens: Ensemble, noise: NoiseModel,
                  check_mc: MonteCarloSettings) -> EngineCheck:
    """The first trials of ``ens`` again in the MuJoCo plant, without the bat and ball."""
    other = monte_carlo(arm, plan.coasting(), noise, trials=check_mc.trials, seed=check_mc.seed,
                        engine="mujoco", threads=check_mc.threads, progress=False,
                        model_error=check_mc.model_error, controller=check_mc.controller)
    b = check_mc.trials
    diff = np.max(np.abs(ens.q[:b, -1] - other.q[:, -1]), axis=1)
    flagged = _limit_flags(ens, b) | _limit_flags(other, b)
    return EngineCheck(name=plan.name, engine=ens.engine, difference=diff, flagged=flagged)


def _limit_flags(ens: Ensemble, count: int) -> NDArray[np.bool_]:
    """The trials of ``ens`` (first ``count``) that crossed a joint limit, as the engine flagged them."""
    flags = getattr(ens, "limit_crossed", None)
    return np.zeros(count, bool) if flags is None else np.asarray(flags[:count], bool)
