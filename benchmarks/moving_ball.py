"""The moving ball on the reference arm: the paper's plan and the task planner's (start and 0.39 s
held, the ball at 1 m/s across the swing, sigma^2 = 16 every 0.1 ms), each predicted, simulated by a
4000-trial Monte Carlo and checked on 400 trials against MuJoCo's contact.

Run: python3 benchmarks/moving_ball.py [--budget 1000]   (about a minute on 2 cores)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import dynshape as ds
from dynshape.experiments.contact import mujoco_contact
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.task import HitTask


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--budget", type=int, default=1000, help="predictions of the task plan")
    args = parser.parse_args()
    arm = ds.reference_arm()
    paper = ds.plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    noise = ds.GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)
    task = HitTask.for_arm(arm, [0.1, 0.45], [2.0, 0.0], start=paper.q[0], hit_time=0.39,
                           ball_velocity=[0.0, 1.0])
    clock = time.perf_counter()
    planned = ds.plan_task(arm, task, noise, paper=paper, budget=args.budget)
    print(f"task plan: {time.perf_counter() - clock:.1f} s, checks {planned.verify(arm).failures() or 'ok'}")
    for name, plan in (("paper", paper), ("task", planned)):
        bat = plan.bat(arm, ball_velocity=task.ball_velocity)
        pred = ds.predict_hit(arm, plan, bat, noise)
        _, out = coasting_outcome(arm, plan, bat, noise, mc=MonteCarloSettings(trials=4000, seed=0))
        small = MonteCarloSettings(trials=400, seed=0)
        _, fast = coasting_outcome(arm, plan, bat, noise, mc=small)
        check = mujoco_contact(arm, plan, bat, fast, noise, small)
        success = out.success(np.deg2rad(10)).mean()
        print(f"{name}: predicted contact {pred.contact_probability:.4f} success "
              f"{pred.success_probability:.4f} (valid {pred.valid}); simulated {out.hit_rate:.4f} / "
              f"{success:.4f} ({out.fouls} fouls); MuJoCo agrees on {check.agreement:.4f} of {small.trials}")


if __name__ == "__main__":
    main()
