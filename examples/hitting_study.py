"""The paper's hitting study through the Python API: plan, simulate noisy swings, count hits.

Run:  python examples/hitting_study.py [--trials 50] [--out DIR]
"""

from __future__ import annotations

import argparse

import numpy as np

import dynshape as ds
from dynshape.experiments.experiment import MonteCarloSettings, run_experiment
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import comparison_plan, plan_hit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="also save the shaped plan here (.npz)")
    args = parser.parse_args()

    arm = ds.reference_arm()
    shaped = plan_hit(arm, target=[0.1, 0.45], velocity=[2.0, 0.0])
    print(f"hitting configuration {np.rad2deg(shaped.q[shaped.hit_index]).round(3)} deg, "
          f"swing {shaped.swing_duration:.3f} s, checks ok: {shaped.verify(arm).ok}")
    if args.out:
        shaped.save(args.out)

    noise = GaussianWhiteNoise(np.full(arm.n, 16.0), period=1e-4)  # docs/design.md §4's reading
    for plan in (shaped, comparison_plan(arm, "baseline", shaped)):
        bat = plan.bat(arm)
        mc = MonteCarloSettings(trials=args.trials, seed=args.seed, engine="mujoco")
        result = run_experiment(arm, plan, bat, noise, mc=mc)
        stats = result.stats()
        print(f"{plan.name:>9}: {stats['hits']}/{stats['trials']} hits, ball direction "
              f"within ±10°: {stats['ball_direction_deg']['within_10']}")


if __name__ == "__main__":
    main()
