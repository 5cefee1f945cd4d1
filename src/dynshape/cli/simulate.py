"""``dynshape simulate``: the Monte Carlo of a plan file — noisy swings at the ball, counted.

The experiment of :func:`~dynshape.experiments.experiment.coasting_outcome` (the plan's held torque
up to the nominal hit, then the arm coasts under the same noise; the bat swept against the ball from
the swing's first sample), on the plan's recorded arm, with the bat facing the plan's hitting
velocity at its own hitting configuration, judged by the plan's task (its ball, its sizes, its
direction tolerance; :func:`~dynshape.cli.task_options.judged_task`, which also takes another ball
or tolerance from ``--ball-velocity`` / ``--direction-tolerance-deg``). A success is contact with the
ball leaving within the tolerance of the hitting direction (docs/design.md §8).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from dynshape.cli.control_options import (
    add_controller_args,
    controller_from_args,
    controller_lines,
    controller_payload,
)
from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_bat_args,
    add_json_arg,
    add_model_error_arg,
    add_noise_args,
    add_plan_arg,
    add_quiet_arg,
    add_threads_arg,
    model_error_from_args,
    noise_from_args,
    plan_from_args,
)
from dynshape.cli.output import emit
from dynshape.cli.task_options import JUDGE_FLAGS, add_hit_task_args, judged_task, plan_geometry

__all__ = ["DEFAULT_TRIALS", "add_arguments", "run"]

#: Noisy trials without ``--trials`` (as many as ``dynshape study`` runs per trajectory).
DEFAULT_TRIALS = 1000


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arg(p)
    add_noise_args(p, default=f"default {PAPER_VARIANCE[0]:g} for every joint, the paper's reading")
    add_model_error_arg(p)
    add_controller_args(p, what="every trial")
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS, metavar="N",
                   help=f"noisy trials (default {DEFAULT_TRIALS})")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0; trial i sees the same draws "
                                                       "whatever the plan, and the same plant under "
                                                       "--model-error)")
    p.add_argument("--engine", default="numba", choices=("numba", "mujoco"),
                   help="the Monte Carlo's rollout engine (default numba, the compiled one)")
    add_threads_arg(p)
    add_bat_args(p)
    add_hit_task_args(p, shown=JUDGE_FLAGS, where=" (the plan's own, unless given)", plan_file=True)
    add_arm_args(p)
    add_quiet_arg(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome, outcome_stats
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.progress import stage_display

    plan, arm = plan_from_args(args)
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE, arm=arm)
    task = judged_task(args, plan, arm, command="simulate")
    geometry = plan_geometry(plan, arm, task)
    model_error = model_error_from_args(args)
    controller = controller_from_args(args, arm)
    mc = MonteCarloSettings(trials=args.trials, seed=args.seed, engine=args.engine, threads=args.threads,
                            model_error=model_error, controller=controller)
    start = time.perf_counter()
    bar, on_stage = stage_display("simulate", 1, quiet=args.quiet, start=start)
    with bar:
        on_stage(f"[1/1] {mc.trials} noisy trials on {mc.engine_name}")
        _, outcome = coasting_outcome(arm, plan, geometry, noise, mc=mc)
        bar.advance_to(1)
    seconds = time.perf_counter() - start
    payload = summary(outcome, task.direction_tolerance) | {
        "lateral_offset_mm": outcome_stats(outcome)["lateral_offset_mm"], "plan": str(args.plan),
        "engine": mc.engine_name, "seed": mc.seed, "noise": noise.describe(), "task": task.summary(),
        "seconds": seconds,
    } | ({} if model_error is None else {"model_error": model_error.describe()})
    payload |= controller_payload(controller)
    c, s, b = payload["contact"], payload["success"], payload["ball_direction_deg"]
    lat = payload["lateral_offset_mm"]
    if isinstance(noise, GaussianWhiteNoise) and noise.per_motor_relative is None:  # the paper's kind
        same = np.all(noise.variance == noise.variance[0])
        variance = " ".join(f"{v:g}" for v in (noise.variance[:1] if same else noise.variance))
        shown = f"torque noise of variance {variance} N^2 m^2 held {1e3 * noise.period:g} ms"
    else:
        shown = f"torque noise: {noise.summary()}"

    def num(x: float | None, spec: str) -> str:
        return "—" if x is None else format(x, spec)

    within = None if b["within_tolerance"] is None else 100 * b["within_tolerance"]
    text = "\n".join([
        f"{payload['trials']} trials on {mc.engine_name} (seed {mc.seed}; {shown}"
        + ("" if model_error is None else f"; a plant per trial, model error {model_error.spec()}") + ")",
        f"contact {c['count']}/{payload['trials']} ({100 * c['rate']:.1f} %), success {s['count']} "
        f"({100 * s['rate']:.1f} %: contact and the ball within {payload['direction_tolerance_deg']:g} deg)",
        f"ball direction {num(b['mean'], '.1f')} ± {num(b['std'], '.1f')} deg, {num(within, '.0f')} % of "
        f"the hits within the tolerance; lateral offset {num(lat['mean'], '.2f')} ± "
        f"{num(lat['std'], '.2f')} mm; {seconds:.1f} s",
        *controller_lines(controller),
    ])
    emit(args, payload, text)
    return 0


def summary(outcome: Any, tolerance: float) -> dict[str, Any]:
    """``trials``, ``contact`` and ``success`` {count, rate}, ``fouls``, ``direction_tolerance_deg``
    and ``ball_direction_deg`` {mean, std over the hits, ``within_tolerance``: the share of the hits
    that are successes}."""
    trials, hits = outcome.trials, outcome.hits
    success = int(np.count_nonzero(outcome.success(tolerance)))
    angle = np.rad2deg(outcome.ball_angle[outcome.hit])
    angle = angle[np.isfinite(angle)]
    return {
        "trials": trials,
        "contact": {"count": hits, "rate": hits / trials},
        "success": {"count": success, "rate": success / trials},
        "fouls": outcome.fouls,
        "direction_tolerance_deg": float(np.rad2deg(tolerance)),
        "ball_direction_deg": {
            "mean": float(angle.mean()) if angle.size else None,
            "std": float(angle.std(ddof=1)) if angle.size > 1 else None,
            "within_tolerance": success / hits if hits else None,
        },
    }
