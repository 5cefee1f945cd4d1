"""Issue 24: the Kinova swing of issue 12 re-judged under joint PD.

    python3 benchmarks/kinova_closed_loop.py [--trials 1000] [--scales 0 0.01 0.1 1]

Issue 12's Kinova j2s6s200 task (benchmarks/arms_table.py CASES["kinova"]: the tip at q = (0, 2.9, 1.3,
0, 2.0, 0) rad, 1.5 m/s along x; its paper plan fails the alignment check and its noise-free open-loop
MuJoCo replay misses by 2.7 mm, the replay error doubling every ~25 ms). Every row of the study
(:func:`~dynshape.experiments.arm_study.run_arm_study`) is judged again with PD on top of its torque,
Kp, Kd = s x the arm's stiff set (:func:`dynshape.control.stiff_gains`: Kp = 5 tau_max per rad,
Kd = Kp / 20 s), under the study's noise (sigma^2 = 16 per joint per 0.1 ms): the noise-free miss at
the hit (compiled engine), and the contact and success rates of ``--trials`` trials. Prints a markdown
table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from arms_table import CASES

import arms
from dynshape.control import Controller, stiff_gains
from dynshape.experiments.arm_study import ArmStudyConfig, run_arm_study
from dynshape.experiments.experiment import MonteCarloSettings, ensemble_outcome
from dynshape.simulation import monte_carlo
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--scales", type=float, nargs="+", default=[0.0, 0.001, 0.01, 0.1, 1.0])
    args = parser.parse_args()
    _, where, direction, speed = CASES["kinova"]
    arm = arms.kinova()
    target = arm.position(np.asarray(where, float))
    d = np.asarray(direction, float)
    velocity = speed * d / np.linalg.norm(d)
    cfg = ArmStudyConfig(target=tuple(target.tolist()), velocity=tuple(velocity.tolist()),
                         mc=MonteCarloSettings(trials=10), check_trials=2)
    study = run_arm_study(arm, cfg)
    noise = cfg.noise(arm.n)
    kp, kd = stiff_gains(arm)
    stiff = Controller.pd(kp, kd)
    print(f"Kinova j2s6s200, target {np.round(target, 3).tolist()} m, {speed} m/s along x; "
          f"stiff set Kp = {np.round(kp, 1).tolist()} N m/rad, Kd = {np.round(kd, 2).tolist()} N m s/rad; "
          f"{args.trials} trials, seed 0")
    print("\n| plan | gain scale | noise-free miss at the hit | contact | success |\n|---|---|---|---|---|")
    plans = study.plans | study.over_limits
    for name, plan in plans.items():
        bat = study.geometries.get(name) or plan.bat(arm)  # a plan over a limit has no study geometry
        if name in study.over_limits:
            print(f"| {name} (over the limits: {study.infeasible[name]}) | | | | |")
        nominal = plan.coasting()
        for scale in args.scales:
            ctrl = stiff.with_gain_scale(scale)
            swing = plan.nominal.window(0, plan.hit_index + 1)
            clean = monte_carlo(arm, swing, None, trials=1, controller=ctrl, progress=False)
            miss = float(np.linalg.norm(clean.position[0, -1] - plan.target))
            ens = monte_carlo(arm, nominal, noise, trials=args.trials, seed=0, controller=ctrl,
                              progress=False)
            out = ensemble_outcome(arm, bat, ens)
            success = float(out.success(DEFAULT_DIRECTION_TOLERANCE).mean())
            print(f"| {name} | {scale:g} | {1e3 * miss:.3f} mm | {100 * out.hit_rate:.1f} % | "
                  f"{100 * success:.1f} % |", flush=True)


if __name__ == "__main__":
    main()
