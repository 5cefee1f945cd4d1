"""The 3-D hit prediction against the Monte Carlo: the shaped plan of an arm's case of `arms_table.py`.

    python3 benchmarks/prediction_table_3d.py ARM PERIOD VARIANCES [TRIALS]
    python3 benchmarks/prediction_table_3d.py ur5 1e-3 5,10,20,30 2000

For each torque-noise variance [N^2 m^2] (every joint, held for PERIOD [s]) it prints one markdown
row: the predicted P_hit (default ``turn_nodes=1``), the compiled engine's hit rate over TRIALS
coasting trials with its 95 % Wilson interval, their difference [pp], predicted / simulated share of
trials that never reach the ball's plane, the verdict, the prediction's time, and the prediction
with ``turn_nodes=12`` (the paddle's turn through the exact geometry too).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from arms_table import CASES

import dynshape as ds
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.experiments.maps import wilson_interval


def main() -> None:
    name, period, levels = sys.argv[1], float(sys.argv[2]), [float(x) for x in sys.argv[3].split(",")]
    trials = int(sys.argv[4]) if len(sys.argv) > 4 else 2000
    factory, where, direction, speed = CASES[name]
    arm = factory()
    where = np.asarray(where, float)
    target = arm.position(where) if where.size == arm.n else where
    d = np.asarray(direction, float)
    plan = ds.plan_hit(arm, target, speed * d / np.linalg.norm(d))
    geo = plan.bat(arm)
    print("| arm | noise | predicted | simulated [95 % Wilson] | pred - sim [pp] | no crossing pred / sim "
          "| verdict | prediction time | turn_nodes=12 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s2 in levels:
        noise = ds.GaussianWhiteNoise([s2] * arm.n, period=period)
        start = time.perf_counter()
        pred = ds.predict_hit(arm, plan, geo, noise)
        seconds = time.perf_counter() - start
        turned = ds.predict_hit(arm, plan, geo, noise, turn_nodes=12)
        _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=trials, seed=5))
        lo, hi = wilson_interval(out.hits, out.trials)
        never = float(np.mean(~np.isfinite(out.pass_time)))
        print(f"| {name} | {s2:g} per {1e3 * period:g} ms | {100 * pred.hit_probability:.1f} % "
              f"| {100 * out.hit_rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] "
              f"| {100 * (pred.hit_probability - out.hit_rate):+.1f} "
              f"| {100 * pred.no_crossing:.1f} / {100 * never:.1f} % "
              f"| {'valid' if pred.valid else 'flagged'} | {seconds:.2f} s "
              f"| {100 * turned.hit_probability:.1f} % ({100 * turned.no_crossing:.1f} % no crossing) |",
              flush=True)


if __name__ == "__main__":
    main()
