"""``dynshape study``: the whole study for any arm (plans, Monte Carlo, MuJoCo checks) as a report folder.

Run again on the same ``--out``, it replaces its own earlier report there (and says so); any other
existing folder is refused (:func:`~dynshape.cli.options.report_folder`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from dynshape.cli.control_options import (
    add_controller_args,
    controller_from_args,
    controller_lines,
)
from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_bat_args,
    add_model_error_arg,
    add_noise_args,
    add_quiet_arg,
    add_report_folder_args,
    add_threads_arg,
    arm_from_args,
    model_error_from_args,
    noise_from_args,
    report_folder,
)
from dynshape.cli.output import ANIMATION_GHOSTS, results_table
from dynshape.cli.task_options import add_hit_task_args, add_task_args, task_from_args, task_keyword

__all__ = ["DEFAULT_OUT", "add_arguments", "run"]

#: The report folder without ``--out``.
DEFAULT_OUT = "dynshape-study"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_arm_args(p)
    add_task_args(p)
    add_hit_task_args(p, where=" (docs/design.md §8)")
    p.add_argument("--trials", type=int, default=1000, help="noisy trials per trajectory (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    add_noise_args(p, default=f"default {PAPER_VARIANCE[0]:g} for every joint of the reference arm",
                   model_default="additive for the reference arm, per-motor for a URDF arm")
    add_model_error_arg(p, what="every noisy trial (the MuJoCo checks' too)")
    add_controller_args(p, what="every noisy trial (the MuJoCo checks' too) and the predictions assume")
    add_bat_args(p)
    p.add_argument("--check-trials", type=int, default=200, metavar="N",
                   help="trials replayed in MuJoCo for the engine and contact checks (default 200)")
    p.add_argument("--no-robust", action="store_true", help="do not plan 'robust' (the robust planner)")
    p.add_argument("--no-gain-section", action="store_true",
                   help="leave 'closed loop' out (every row under joint PD at five gain scales)")
    p.add_argument("--engine", default="numba", choices=("numba", "mujoco"),
                   help="the Monte Carlo's rollout engine (default numba, the compiled one)")
    add_threads_arg(p)
    add_report_folder_args(p, default=DEFAULT_OUT, what="dynshape study report")
    add_quiet_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")  # the command writes files only (see dynshape.cli.reproduce)

    from dynshape.experiments.arm_study import ArmStudyConfig, arm_stage_count, run_arm_study
    from dynshape.experiments.experiment import MonteCarloSettings
    from dynshape.experiments.frames import swing_frames
    from dynshape.progress import stage_display
    from dynshape.report.arm_report import is_arm_report_folder, write_arm_report

    out = Path(args.out)
    arm = arm_from_args(args)
    task = task_from_args(args, arm, check_reach=False)  # with the sizes; the study says what reaches
    extra = task_keyword(task, args)  # the config's task (docs/design.md §8)
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE, arm=arm,
                            per_motor_default=args.urdf is not None)  # docs/guide/noise.md
    size = task.bat
    controller = controller_from_args(args, arm)
    config = ArmStudyConfig(
        target=tuple(task.target.tolist()), velocity=tuple(task.velocity.tolist()),
        mc=MonteCarloSettings(trials=args.trials, seed=args.seed, engine=args.engine, threads=args.threads,
                              model_error=model_error_from_args(args), controller=controller),
        noise_model=noise,
        check_trials=args.check_trials, robust=not args.no_robust, gain_section=not args.no_gain_section,
        bat_width=size.bat_width, ball_diameter=size.ball_diameter, **extra,
    )
    from dynshape.validation import check_trials_memory

    check_trials_memory("the study's Monte Carlo", args.trials, arm.n)  # before the planning, not after
    force = report_folder(args, is_arm_report_folder)
    if args.engine == "numba":  # as in reproduce
        from dynshape.ahead.build import compile_ahead

        compile_ahead(arm)
    start = time.perf_counter()
    total = arm_stage_count(arm, config) + 1  # the report is the last stage
    bar, on_stage = stage_display("study", total, quiet=args.quiet, start=start)

    with bar:
        result = run_arm_study(arm, config, on_stage=on_stage)
        on_stage("writing the report")
        shown = next(iter(result.plans), None)  # 'shaped', or the first feasible row
        frames = None if shown is None else swing_frames(
            arm, result.plans[shown], geometry=result.geometries[shown], noise=config.noise(arm.n),
            trials=min(args.trials, ANIMATION_GHOSTS), seed=args.seed, engine=args.engine,
            model_error=config.mc.model_error, controller=controller)
        write_arm_report(result, out, force=force, animation=frames)
        bar.advance_to(total)
    summary = result.summary()
    if args.json:
        print(json.dumps({"out": str(out), "seconds": time.perf_counter() - start, "rows": summary["rows"],
                          "results": summary["results"], "replay_error_m": summary["replay_error_m"]}
                         | ({} if controller is None else {"controller": controller.describe()}),
                         indent=2, default=float))
        return 0
    print(results_table(summary["results"], list(summary["results"])))
    for line in controller_lines(controller):
        print(line)
    for name, why in result.infeasible.items():
        print(f"{name}: infeasible: {why}")
    replay = ("no noise-free MuJoCo replay ('shaped' is infeasible)" if result.replay_error is None
              else f"noise-free MuJoCo replay: {1e3 * result.replay_error:.4f} mm from the target at the hit")
    print(f"{replay}. Report: {out / 'report.md'} ({time.perf_counter() - start:.1f} s)")
    return 0
