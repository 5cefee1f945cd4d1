"""``dynshape reproduce``: the paper's figures and numbers, regenerated as a report folder.

Run again on the same ``--out``, it replaces its own earlier report there (and says so); any other
existing folder is refused (:func:`~dynshape.cli.options.report_folder`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from dynshape import paper
from dynshape.cli.options import add_quiet_arg, add_report_folder_args, add_threads_arg, report_folder
from dynshape.cli.output import ANIMATION_GHOSTS, results_table

__all__ = ["DEFAULT_OUT", "add_arguments", "run"]

#: The report folder without ``--out``: the library's default, :data:`dynshape.report.markdown.DEFAULT_OUT`
#: (named here so that ``--help`` imports no report module; a test keeps the two equal).
DEFAULT_OUT = "dynshape-report"
#: The defaults of "the paper's task, held": :class:`~dynshape.experiments.study_values.StudyConfig`'s
#: ``task_budget`` and ``task_trials`` (named here for the same reason; the same test keeps them equal).
TASK_BUDGET = None
TASK_TRIALS = 2000


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_report_folder_args(p, default=DEFAULT_OUT, what="dynshape reproduce report")
    trials = paper.RESULTS["trials"]
    p.add_argument("--trials", type=int, default=trials,
                   help=f"noisy trials per trajectory (default {trials}, the paper's)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    variance = " ".join(f"{v:g}" for v in paper.NOISE_VARIANCE)
    p.add_argument("--noise-variance", type=float, nargs="+", default=list(paper.NOISE_VARIANCE),
                   metavar="S2",
                   help="per-sample torque-noise variance in N^2 m^2, one per joint or one for all "
                        f"(default {variance})")
    p.add_argument("--noise-period", type=float, default=paper.NOISE_PERIOD, metavar="SECONDS",
                   help=f"noise sample period in s (default {paper.NOISE_PERIOD:g})")
    p.add_argument("--brake-trigger", default="after-hit", metavar="after-hit|nominal",
                   help="when braking starts: after-hit (default; once the bat touched the ball or passed "
                        "its plane) or nominal (at the nominal hitting time)")
    p.add_argument("--brake", dest="brake_trigger", help=argparse.SUPPRESS)  # the old name of the flag
    p.add_argument("--engine", default="numba",
                   help="Monte Carlo engine: numba (default, compiled) or mujoco (the plant itself); "
                        "the contact check always runs in MuJoCo")
    p.add_argument("--task-budget", type=int, default=TASK_BUDGET, metavar="N",
                   help="predictions per task-planner plan in 'the paper's task, held' and 'real "
                        "disturbances' (default: the task planner's own, 300 with the duration held and "
                        "800 with it free or in a window)")
    p.add_argument("--task-trials", type=int, default=TASK_TRIALS, metavar="N",
                   help=f"Monte Carlo trials per row of that section (default {TASK_TRIALS})")
    p.add_argument("--no-task-section", action="store_true",
                   help="leave 'the paper's task, held' out (its six plans take most of the run)")
    p.add_argument("--no-gain-section", action="store_true",
                   help="leave 'closed loop' out (every plan under joint PD at five gain scales)")
    p.add_argument("--no-disturbance-section", action="store_true",
                   help="leave 'real disturbances' out (two task plans and each plan under six disturbances)")
    add_threads_arg(p)
    add_quiet_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args: argparse.Namespace) -> int:
    import matplotlib

    # The command only writes files, never shows a window: the non-interactive backend, chosen here
    # (the application) and not in the library, before anything imports pyplot.
    matplotlib.use("Agg")

    from dynshape.experiments.experiment import MonteCarloSettings
    from dynshape.experiments.frames import swing_frames
    from dynshape.experiments.study import run_study, stage_count
    from dynshape.experiments.study_values import TRAJECTORY_NAMES, StudyConfig
    from dynshape.progress import stage_display
    from dynshape.report.markdown import is_report_folder, write_report

    out = Path(args.out)
    mc = MonteCarloSettings(trials=args.trials, seed=args.seed, engine=args.engine, threads=args.threads)
    config = StudyConfig(mc=mc, noise_variance=tuple(args.noise_variance), noise_period=args.noise_period,
                         brake_trigger=args.brake_trigger, task_section=not args.no_task_section,
                         disturbance_section=not args.no_disturbance_section,
                         gain_section=not args.no_gain_section,
                         task_budget=args.task_budget, task_trials=args.task_trials)
    force = report_folder(args, is_report_folder)
    if args.engine == "numba":  # the kernels of the planner's prediction and of the Monte Carlo, meanwhile
        from dynshape.ahead.build import compile_ahead
        from dynshape.model import reference_arm

        compile_ahead(reference_arm())
    start = time.perf_counter()
    total = stage_count(config) + 1  # the report is the last stage
    bar, on_stage = stage_display("reproduce", total, quiet=args.quiet, start=start)

    with bar:
        study = run_study(config, on_stage=on_stage)
        on_stage("writing the report and the swing's animation")
        shaped = study.plans["shaped"]
        frames = swing_frames(study.arm, shaped, geometry=study.geometries["shaped"],
                              noise=config.noise(study.arm.n), trials=min(args.trials, ANIMATION_GHOSTS),
                              seed=args.seed, engine=args.engine)
        write_report(study, out, force=force, animation=frames)
        bar.advance_to(total)
    summary = study.summary()
    if args.json:
        print(json.dumps({"out": str(out), "seconds": time.perf_counter() - start,
                          "results": summary["results"], "section2": summary["section2"]}, indent=2,
                         default=float))
        return 0
    print(results_table(summary["results"], TRAJECTORY_NAMES))
    r = paper.RESULTS
    print(f"paper: shaped {r['shaped_hits']}/{r['trials']}, baseline {r['baseline_hits']}/{r['trials']}, "
          f"ball within ±{r['direction_band_deg']:g}°. Report: {out / 'report.md'} "
          f"({time.perf_counter() - start:.1f} s)")
    return 0
