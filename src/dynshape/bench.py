"""Benchmarks of the Monte Carlo path and the planner, measured in one run on one machine.

:func:`run_benchmarks` times, on the reference arm's Fig. 3 swing (RK4 at 1 ms, noise included,
one thread unless stated; ``_2threads`` keys on two):

- the compiled simulator (:class:`~dynshape.simulation.numba_engine.NumbaEngine`, noise drawn inside its
  kernel, bit-identical to the noise model's per-trial streams), on 1 and 2 threads (``mc_fast``,
  ``mc_fast_2threads``: what the hit evaluator reads into reused buffers, :data:`RECORD`, said under
  ``record``; ``mc_fast_full_record`` with the torque, ``mc_fast_fresh`` with it into fresh arrays;
  interleaved, the load average around them), and under the
  noise models of issue 23 against the additive noise (``mc_fast_signal_dependent``,
  ``mc_fast_gain_error``, ``ratio_signal_dependent_vs_additive``, ``ratio_gain_error_vs_additive``);
- ``mujoco.rollout`` through :class:`~dynshape.simulation.mujoco_engine.MujocoEngine` (RK4 and Euler, 1 and
  2 threads; noise drawn by the noise model, as :func:`~dynshape.simulation.monte_carlo.monte_carlo` does);
- the compiled simulator under a model-error ensemble, every trial its own plant (docs/design.md §8):
  ``mc_fast_model_error`` (+-10 % masses and inertias, 5 mm centres of mass, 5 % armature) and
  ``mc_fast_model_error_friction`` (and 0.3 N m Coulomb friction, U(0, 0.3) on a frictionless arm: the
  friction law's own cost comes with it), with ``ratio_model_error`` and ``ratio_model_error_friction``
  their medians over ``mc_fast``'s;
- a Python loop of RK4 over ``pinocchio.aba`` on a subset of trials, extrapolated;
- the same for a 6-joint arm (UR5 of ``example-robot-data``) when that package is installed;
- the planning time of the reference hit (warm), by the paper's planner and by the robust (task)
  planner with nothing held (``plan_seconds_robust``) and with the paper plan's start and duration
  held (``plan_seconds_task``), of a UR5 hit (``plan_seconds_ur5``) and of a UR5 task from a ready
  pose (``plan_seconds_task_ur5``); the hit prediction
  (``predict_seconds``: the reference shaped hit, a UR5 error covariance, the UR5 shaped hit);
- the wall time of ``dynshape reproduce`` warm (``reproduce_seconds``) and with numba's compile cache
  empty (``cold_start_seconds``: what the first run after installing pays).

``thread_scaling`` is the 2-thread over the 1-thread median throughput of the compiled engine and of
MuJoCo RK4, with the machine's load average before and after the run: on a shared machine the second
core is often busy, and the scaling then says so rather than the engines' own.

Throughputs are trial-steps per second (trials x plant steps / wall time), each as min, median and
max over ``repeats``. ``benchmarks/bench.py`` and ``dynshape bench`` call :func:`main`.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dynshape import paper
from dynshape.bench_report import ROBUST_PERIOD as _ROBUST_PERIOD
from dynshape.bench_report import VARIANCE as _VARIANCE
from dynshape.bench_report import format_results
from dynshape.bench_timing import (
    plan_seconds,
    plan_seconds_task,
    plan_seconds_task_ur5,
    plan_seconds_ur5,
    predict_seconds,
    reproduce_seconds,
    ur5_arm,
)

__all__ = ["ARITHMETIC_LIMIT", "BenchConfig", "Throughput", "bench_stage_count", "main", "run_benchmarks"]

#: Rough arithmetic limit of one core for the reference arm [trial-steps/s] (issue 6: one RK4 step is
#: ~420 flops + 11 sin/cos).
ARITHMETIC_LIMIT = 1e8
#: What the headline ``mc_fast`` (and ``_2threads``, ``mc_fast_model_error*``) records: what the hit
#: evaluator reads, at the same work as before minus the torque record and the first touch of fresh pages.
RECORD = ("q, qd and the task point at every control sample (what the hit evaluator reads: the crossing "
          "and the bat frame), into buffers reused across calls (out=); no torque (record_torque=False). "
          "mujoco.rollout records its whole state and sensors (task point, torque) into fresh arrays; "
          "mc_fast_full_record adds the torque, mc_fast_fresh the torque into fresh arrays (the old mc_fast)")
#: The ensembles of the ``mc_fast_model_error*`` keys (:meth:`~dynshape.model.ModelUncertainty.parse`).
MODEL_ERROR = "mass=0.1,inertia=0.1,com=0.005,armature=0.05"
MODEL_ERROR_FRICTION = MODEL_ERROR + ",friction=0.3"


@dataclass(frozen=True)
class BenchConfig:
    """Sizes of one benchmark run (trials per repeat, per simulator)."""

    fast_trials: int = 2000
    mujoco_trials: int = 300
    pinocchio_trials: int = 4
    repeats: int = 5
    reproduce: bool = True
    #: Predictions per task-planner plan (``None``: the planner's default, 3000 planar, 300 in 3-D).
    task_budget: int | None = None

    @classmethod
    def quick(cls) -> BenchConfig:
        """Tiny sizes for a smoke test (a few seconds; figures are not meaningful)."""
        return cls(fast_trials=64, mujoco_trials=16, pinocchio_trials=1, repeats=2, reproduce=False,
                   task_budget=16)


@dataclass(frozen=True)
class Throughput:
    """Trial-steps per second over repeats."""

    min: float
    median: float
    max: float
    trials: int
    steps: int

    def as_dict(self) -> dict[str, float | int]:
        return {"min": self.min, "median": self.median, "max": self.max, "trials": self.trials,
                "steps": self.steps}


def _measure(run: Callable[[], None], trial_steps: float, repeats: int) -> tuple[float, float, float]:
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        rates.append(trial_steps / (time.perf_counter() - start))
    return float(np.min(rates)), float(np.median(rates)), float(np.max(rates))


def _throughput(run: Callable[[], None], trials: int, steps: int, repeats: int) -> Throughput:
    run()  # warm-up (compilation, caches)
    lo, mid, hi = _measure(run, trials * steps, repeats)
    return Throughput(lo, mid, hi, trials, steps)


def _pinocchio_loop(arm, nominal, noise: np.ndarray, dt: float) -> None:
    """RK4 with the held torque, one pinocchio.aba call per stage, trial by trial."""
    import pinocchio as pin

    model, data = arm.model, arm.model.createData()
    hold = nominal.tau_hold
    for w in noise:
        q, v = nominal.q[0].copy(), nominal.qd[0].copy()
        for s in range(w.shape[0]):
            tau = hold[s] + w[s]
            k1v = pin.aba(model, data, q, v, tau)
            k2v = pin.aba(model, data, q + 0.5 * dt * v, v + 0.5 * dt * k1v, tau)
            v2 = v + 0.5 * dt * k1v
            v3 = v + 0.5 * dt * k2v
            k3v = pin.aba(model, data, q + 0.5 * dt * v2, v3, tau)
            v4 = v + dt * k3v
            k4v = pin.aba(model, data, q + dt * v3, v4, tau)
            q = q + dt / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            arm.position(q)  # record the task point, as the engines do


def _arm_case(arm, config: BenchConfig, *, mujoco_variants: bool, label: str) -> dict[str, object]:
    from dynshape.motion import sample_motion
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.planning.comparison import fig3_trajectory
    from dynshape.simulation.mujoco_engine import MujocoEngine
    from dynshape.simulation.numba_engine import NumbaEngine
    from dynshape.trajectory import QuinticTrajectory

    if arm.n == 3:
        nominal = sample_motion(arm, fig3_trajectory())
    else:  # a 0.3 s swing well inside the joint limits
        q0 = np.linspace(0.2, -0.4, arm.n)
        nominal = sample_motion(arm, QuinticTrajectory.from_boundary(q0, q0 + 0.6, 0.3))
    noise = GaussianWhiteNoise.isotropic(_VARIANCE, arm.n, period=paper.NOISE_PERIOD)  # the paper's
    steps, dt, seed = nominal.n_steps, 1e-3, 0
    out: dict[str, object] = {"arm": label, "joints": arm.n, "steps": steps}
    out["fast_path"] = NumbaEngine(arm).path
    out["record"] = RECORD
    out["load_average_fast"] = _load_average()
    out.update(_fast_variants(arm, nominal, noise, config))
    out["load_average_fast_after"] = _load_average()
    out.update(_noise_models(arm, nominal, config))
    from dynshape.model import ModelUncertainty

    fast = NumbaEngine(arm)
    lean = _lean(fast, nominal, config.fast_trials)
    ensembles = (("mc_fast_model_error", MODEL_ERROR), ("mc_fast_model_error_friction", MODEL_ERROR_FRICTION))
    for key, spec in ensembles:
        spread = ModelUncertainty.parse(spec)

        def run_ensemble(spread=spread) -> None:
            fast.rollout_sampled(nominal, noise, seed=seed, trials=config.fast_trials, model_error=spread,
                                 **lean)

        out[key] = _throughput(run_ensemble, config.fast_trials, steps, config.repeats).as_dict()
    variants = [("rk4", 1), ("rk4", 2), ("euler", 1), ("euler", 2)] if mujoco_variants else [("rk4", 1)]
    for integrator, threads in variants:
        eng = MujocoEngine(arm, integrator=integrator, threads=threads)
        trials = config.mujoco_trials

        def run(eng=eng, trials=trials) -> None:
            eng.rollout(nominal, noise.sample_trials(seed, steps, dt, trials=trials))

        key = f"mc_mujoco_{integrator}" + ("" if threads == 1 else f"_{threads}threads")
        out[key] = _throughput(run, trials, steps, config.repeats).as_dict()
    trials = config.pinocchio_trials

    def loop() -> None:
        _pinocchio_loop(arm.clone(), nominal, noise.sample_trials(seed, steps, dt, trials=trials), dt)

    out["mc_pinocchio"] = _throughput(loop, trials, steps, max(1, min(3, config.repeats))).as_dict()
    med = {k: v["median"] for k, v in out.items() if isinstance(v, dict)}
    out["ratio_vs_mujoco_rk4"] = med["mc_fast"] / med["mc_mujoco_rk4"]
    out["ratio_vs_mujoco_rk4_full_record"] = med["mc_fast_full_record"] / med["mc_mujoco_rk4"]
    out["ratio_vs_mujoco_rk4_fresh"] = med["mc_fast_fresh"] / med["mc_mujoco_rk4"]
    out["ratio_model_error"] = med["mc_fast_model_error"] / med["mc_fast"]
    out["ratio_model_error_friction"] = med["mc_fast_model_error_friction"] / med["mc_fast"]
    out["ratio_vs_pinocchio"] = med["mc_fast"] / med["mc_pinocchio"]
    out["fraction_of_arithmetic_limit"] = med["mc_fast"] / ARITHMETIC_LIMIT if arm.n == 3 else None
    out["thread_scaling"] = {
        "fast": med["mc_fast_2threads"] / med["mc_fast"],
        "mujoco_rk4": med["mc_mujoco_rk4_2threads"] / med["mc_mujoco_rk4"] if mujoco_variants else None,
    }
    return out


def _lean(engine, nominal, trials: int) -> dict[str, object]:
    """The headline's keywords: buffers made once and reused, no torque record (:data:`RECORD`)."""
    from dynshape.simulation import Rollout

    buffers = Rollout.empty(trials, nominal.t.shape[0], engine.plant_steps(nominal), engine.arm.n,
                            engine.arm.m, torque=False)
    return {"out": buffers, "record_torque": False}


def _fast_variants(arm, nominal, noise, config: BenchConfig) -> dict[str, object]:
    """The compiled engine's throughput, interleaved (one run of each per repeat, each first in turn,
    so that a change in the machine's load hits them alike): ``mc_fast`` and ``mc_fast_2threads``
    (:data:`RECORD`), ``mc_fast_full_record`` (the torque too, into reused buffers) and
    ``mc_fast_fresh`` (the torque too, into fresh arrays: what ``mc_fast`` measured before issue 27)."""
    from dynshape.simulation import Rollout
    from dynshape.simulation.numba_engine import NumbaEngine

    trials, steps = config.fast_trials, nominal.n_steps
    # a general chain's headline runs its own compiled step (opt-in: compiled_chain=True);
    # mc_fast_lane_kernels is the default engine's (the lane kernels)
    one, two = NumbaEngine(arm, compiled_chain=True), NumbaEngine(arm, threads=2, compiled_chain=True)
    full = Rollout.empty(trials, nominal.t.shape[0], one.plant_steps(nominal), arm.n, arm.m)
    runs = {"mc_fast": (one, _lean(one, nominal, trials)),
            "mc_fast_2threads": (two, _lean(two, nominal, trials)),
            "mc_fast_full_record": (one, {"out": full}), "mc_fast_fresh": (one, {})}
    if one.path == "general":
        lanes = NumbaEngine(arm)
        runs["mc_fast_lane_kernels"] = (lanes, _lean(lanes, nominal, trials))
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for eng, kw in runs.values():  # warm-up (compilation, the buffers' first touch, the pool's threads)
        eng.rollout_sampled(nominal, noise, seed=0, trials=trials, **kw)
    names = list(runs)
    for r in range(config.repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            eng, kw = runs[name]
            start = time.perf_counter()
            eng.rollout_sampled(nominal, noise, seed=0, trials=trials, **kw)
            rates[name].append(trials * steps / (time.perf_counter() - start))
    return {name: Throughput(float(np.min(r)), float(np.median(r)), float(np.max(r)), trials, steps).as_dict()
            for name, r in rates.items()}


def _noise_models(arm, nominal, config: BenchConfig) -> dict[str, object]:
    """The compiled engine's throughput (1 thread) under the noise models of issue 23 against the
    additive noise's, measured interleaved (one run of each per repeat, each model first in turn, so
    that a change in the machine's load hits them alike): ``mc_fast_signal_dependent`` (k = 0.1 on
    every joint, floor the paper's 16 N^2 m^2, drawn every 0.1 ms: a table of sigmas per control
    sample),
    ``mc_fast_gain_error`` (5 % gain spread with the paper's noise), and the median ratios to the
    additive noise's, ``ratio_signal_dependent_vs_additive`` and ``ratio_gain_error_vs_additive``."""
    from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum, SignalDependentNoise
    from dynshape.simulation.numba_engine import NumbaEngine

    n, trials, steps = arm.n, config.fast_trials, nominal.n_steps
    white = GaussianWhiteNoise.isotropic(_VARIANCE, n, period=paper.NOISE_PERIOD)
    models = {"additive": white,
              "signal_dependent": SignalDependentNoise(np.full(n, _VARIANCE), np.full(n, 0.1),
                                                       period=paper.NOISE_PERIOD),
              "gain_error": NoiseSum(white, GainError.isotropic(0.05, n))}
    eng = NumbaEngine(arm)
    rates: dict[str, list[float]] = {name: [] for name in models}
    for noise in models.values():  # warm-up
        eng.rollout_sampled(nominal, noise, seed=0, trials=trials)
    names = list(models)
    for r in range(config.repeats):
        for name in names[r % 3:] + names[:r % 3]:  # each model first in turn
            noise = models[name]
            start = time.perf_counter()
            eng.rollout_sampled(nominal, noise, seed=0, trials=trials)
            rates[name].append(trials * steps / (time.perf_counter() - start))
    tp = {name: Throughput(float(np.min(r)), float(np.median(r)), float(np.max(r)), trials, steps)
          for name, r in rates.items()}
    return {"mc_fast_signal_dependent": tp["signal_dependent"].as_dict(),
            "mc_fast_gain_error": tp["gain_error"].as_dict(),
            "ratio_signal_dependent_vs_additive": tp["signal_dependent"].median / tp["additive"].median,
            "ratio_gain_error_vs_additive": tp["gain_error"].median / tp["additive"].median}


def _load_average() -> float | None:
    """The 1-minute load average (runnable processes; other users' included), None where unknown."""
    try:
        return round(float(os.getloadavg()[0]), 2)
    except (AttributeError, OSError):
        return None


def bench_stage_count(config: BenchConfig) -> int:
    """The number of stages :func:`run_benchmarks` announces."""
    return 5 + (2 if config.reproduce else 0)


def run_benchmarks(config: BenchConfig | None = None, *,
                   on_stage: Callable[[str], None] | None = None) -> dict[str, object]:
    """Run every benchmark; returns one JSON-ready dict (see the module docstring for the keys).

    ``on_stage(text)`` is told each stage as it starts (``"[i/N] what"``,
    :class:`~dynshape.progress.StageClock`).
    """
    from dynshape.model import reference_arm
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.progress import StageClock

    cfg = BenchConfig() if config is None else config
    clock = StageClock(bench_stage_count(cfg), on_stage)
    load_before = _load_average()
    clock.stage("the simulators on the reference arm")
    ref = _arm_case(reference_arm(), cfg, mujoco_variants=True, label="reference")
    result: dict[str, object] = {k: ref[k] for k in ref if k.startswith(("mc_", "ratio", "fraction"))}
    result["reference_arm"] = ref
    clock.stage("the simulators on a 6-joint arm (UR5)")
    ur5 = ur5_arm()
    result["six_joint_arm"] = None if ur5 is None else _arm_case(ur5, cfg, mujoco_variants=False, label="ur5")
    clock.stage("planning")
    result["plan_seconds"] = plan_seconds(cfg.repeats)
    result["plan_seconds_ur5"] = plan_seconds_ur5(ur5, cfg.repeats)
    clock.stage("the task planner")
    heavy = GaussianWhiteNoise.isotropic(_VARIANCE, 3, period=_ROBUST_PERIOD)
    result["plan_seconds_robust"] = plan_seconds(0, objective="robust", noise=heavy, budget=cfg.task_budget)
    result["plan_seconds_task"] = plan_seconds_task(heavy, cfg.task_budget)
    result["plan_seconds_task_ur5"] = plan_seconds_task_ur5(ur5, cfg.task_budget)
    clock.stage("the hit prediction")
    result["predict_seconds"] = predict_seconds(ur5, cfg.repeats)
    if cfg.reproduce:
        clock.stage("dynshape reproduce, warm")
    result["reproduce_seconds"] = reproduce_seconds() if cfg.reproduce else None
    if cfg.reproduce:
        clock.stage("dynshape reproduce, empty compile cache")
    result["cold_start_seconds"] = reproduce_seconds(cold=True) if cfg.reproduce else None
    result["thread_scaling"] = {
        **ref["thread_scaling"], "cores": os.cpu_count(), "load_average_before": load_before,
        "load_average_after": _load_average(),
        "note": "2-thread over 1-thread median throughput; near 1 when the second core is busy (a load "
                "average above the core count says it was)",
    }
    result["config"] = {"fast_trials": cfg.fast_trials, "mujoco_trials": cfg.mujoco_trials,
                        "pinocchio_trials": cfg.pinocchio_trials, "repeats": cfg.repeats,
                        "timestep_s": 1e-3, "integrator": "rk4",
                        "noise": f"isotropic {_VARIANCE:g} N^2 m^2 at {1e3 * paper.NOISE_PERIOD:g} ms"}
    return result


def main(*, quick: bool = False, as_json: bool = False, quiet: bool = False) -> int:
    """Run the benchmarks and print a table, or one JSON object with ``as_json``; the stages are shown
    on stderr as they start (:func:`~dynshape.progress.stage_display`), except with ``quiet``."""
    from dynshape.progress import stage_display

    config = BenchConfig.quick() if quick else BenchConfig()
    total = bench_stage_count(config)
    bar, on_stage = stage_display("bench", total, quiet=quiet)
    with bar:
        res = run_benchmarks(config, on_stage=on_stage)
        bar.advance_to(total)
    print(json.dumps(res, indent=2) if as_json else format_results(res))
    return 0
