"""The task planner's speed and the success it buys (issue 27 item 1).

Plans the reference arm's task held at the paper plan's start and duration (what ``dynshape bench``
times as ``plan_seconds_task``: sigma^2 = 16 held 1 ms) at the given budgets, and judges each plan by
the Monte Carlo of reproduce's section "the paper's task, held" (20 000 trials, seed 0, the fast
engine, success = contact and the ball within +-10 deg). Run it against two checkouts alternated::

    PYTHONPATH=/work/main/src python3 benchmarks/task_speed.py --budgets 3000
    PYTHONPATH=src python3 benchmarks/task_speed.py --budgets 100 200 400

Prints one JSON line per budget: seconds (warm, after one plan of budget 8; the median wall time and
the median CPU time of the process, the steadier figure on a shared machine), predicted and
simulated contact and success, with the Monte Carlo's 95 % interval of the success, and the threads
a gradient's predictions ran on (``_task_grad.threads()`` at the end of the run).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", type=int, nargs="*", default=[None])
    parser.add_argument("--trials", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--knots", type=int, default=None,
                        help="the swing's interior knots (default: the planner's)")
    parser.add_argument("--ur5", action="store_true", help="also time the UR5 task of dynshape bench")
    parser.add_argument("--window", action="store_true",
                        help="the duration free in [0.1, 0.39] s instead of held (reproduce's second task)")
    parser.add_argument("--set", nargs="*", default=[], metavar="MODULE.NAME=VALUE",
                        help="set a constant of dynshape.planning's task modules first, e.g. "
                             "_task_grad.THREADS=2 (a study; the printed rows name them)")
    args = parser.parse_args()

    import importlib

    import dynshape as ds
    from dynshape.analysis.bat import plan_bat
    from dynshape.errors import InfeasibleError
    from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
    from dynshape.planning import _task_grad, plan_hit, plan_task
    from dynshape.task import DEFAULT_DIRECTION_TOLERANCE, HitTask

    settings = {}
    for item in args.set:
        name, value = item.split("=")
        module, attr = name.rsplit(".", 1)
        setattr(importlib.import_module(f"dynshape.planning.{module}"), attr, json.loads(value))
        settings[name] = json.loads(value)
    arm = ds.reference_arm()
    shaped = plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    if args.window:
        task = HitTask.for_arm(arm, shaped.target, shaped.hit_velocity, start=shaped.q[0],
                               hit_time_window=(0.1, round(shaped.swing_duration, 3)))
    else:
        task = HitTask.for_arm(arm, shaped.target, shaped.hit_velocity, start=shaped.q[0],
                               hit_time=round(shaped.swing_duration, 3))
    noise = ds.GaussianWhiteNoise.isotropic(16.0, arm.n, period=1e-3)
    knots = {} if args.knots is None else {"knots": args.knots}
    try:
        plan_task(arm, task, noise, paper=shaped, budget=8, **knots)  # warm: kernels compiled
    except InfeasibleError:
        pass
    for budget in args.budgets:
        times, cpu = [], []
        for _ in range(args.repeats):
            start, clock = time.perf_counter(), time.process_time()
            plan = plan_task(arm, task, noise, paper=shaped, budget=budget, **knots)
            times.append(time.perf_counter() - start)
            cpu.append(time.process_time() - clock)
        row = {"budget": budget, "seconds": float(np.median(times)), "all_seconds": times,
               "cpu_seconds": float(np.median(cpu)),
               "evaluations": int(plan.robust.history.shape[0]),
               "predicted_success": plan.robust.predicted_success,
               "predicted_contact": plan.robust.predicted_contact, "duration": plan.robust.duration,
               "load": os.getloadavg()[0], "threads": _task_grad.threads(), **settings, **knots}
        if args.trials:
            bat = plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)
            mc = MonteCarloSettings(trials=args.trials, seed=0, engine="numba")
            _, out = coasting_outcome(arm, plan, bat, noise, mc=mc)
            success = out.success(DEFAULT_DIRECTION_TOLERANCE)
            p = float(success.mean())
            row.update(contact=out.hit_rate, success=p, success_ci95=1.96 * np.sqrt(p * (1 - p) / out.trials),
                       within=float(success.sum() / out.hits) if out.hits else float("nan"))
        print(json.dumps(row), flush=True)
    if args.ur5:
        from dynshape import bench_timing

        seconds = bench_timing.plan_seconds_task_ur5(bench_timing.ur5_arm(), None)
        print(json.dumps({"ur5_seconds": seconds, "load": os.getloadavg()[0]}), flush=True)


if __name__ == "__main__":
    main()
