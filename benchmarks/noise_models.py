"""The hit prediction against a 20 000-trial Monte Carlo under each noise model (issue 23 item 1).

Plans: on the reference arm the paper's shaped plan, hit-config-only and a task plan (the paper plan's
start and duration held, planned for the additive noise); on the UR5 (the case of `arms_table.py`)
the shaped plan and hit-config-only. Noise models, each at the arm's base reading (variance s2 every
period p: the reference arm 16 N^2 m^2 every 0.1 ms, the UR5 10 every 1 ms):

- additive: s2 on every joint;
- per-motor: sigma_i = (4/60) tau_max,i every p;
- signal-dependent: no floor, k chosen so that the paper plan's mean variance over its swing
  (mean of k^2 tau^2 over joints and samples up to the hit) equals s2 (issue 23 item 5), every p;
- gain error: 5 % on every joint (with no other noise);
- sum: the signal-dependent noise with k / sqrt(2) plus a 3 % gain error.

Each row: predicted P_hit, the Monte Carlo's with its 95 % Wilson interval, their difference, whether
a valid prediction is within 2 pp (or inside the interval), and the mean lateral offset predicted and
simulated (within 10 % where the simulated mean exceeds 1 mm).

Run: ``python3 benchmarks/noise_models.py [--trials 20000] [--budget 300] [--json out.json]``
(about 10 minutes on 2 cores at 20 000 trials).
"""

from __future__ import annotations

import argparse
import json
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
from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum, SignalDependentNoise
from dynshape.planning import comparison_plan
from dynshape.task import HitTask


def noise_models(arm: ds.Arm, paper: ds.HittingPlan, s2: float, period: float) -> dict[str, ds.NoiseModel]:
    """The models of the module docs for ``arm``, the signal-dependent k from ``paper``'s swing."""
    n = arm.n
    swing = paper.nominal.tau_hold[: paper.hit_index]
    k = float(np.sqrt(s2 / np.mean(swing**2)))
    return {
        "additive": GaussianWhiteNoise(np.full(n, s2), period=period),
        "per-motor": GaussianWhiteNoise.per_motor(arm, period=period),
        f"signal-dependent (k = {k:.3g})": SignalDependentNoise(np.zeros(n), np.full(n, k), period=period),
        "gain error 5 %": GainError.isotropic(0.05, n),
        f"sum (k = {k / np.sqrt(2):.3g} + 3 %)": NoiseSum(
            SignalDependentNoise(np.zeros(n), np.full(n, k / np.sqrt(2)), period=period),
            GainError.isotropic(0.03, n)),
    }


def row(arm: ds.Arm, plan: ds.HittingPlan, noise: ds.NoiseModel, trials: int, seed: int) -> dict[str, object]:
    geo = plan.bat(arm)
    start = time.perf_counter()
    pred = ds.predict_hit(arm, plan, geo, noise)
    seconds = time.perf_counter() - start
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=trials, seed=seed))
    lo, hi = wilson_interval(int(out.hits), int(out.trials))
    lat = np.asarray(out.lateral_offset, dtype=float)
    lat = lat[np.all(np.isfinite(lat), axis=-1)] if lat.ndim == 2 else lat[np.isfinite(lat)]
    sim_mean = float(lat[:, 0].mean() if lat.ndim == 2 else lat.mean()) if lat.size else float("nan")
    p, q = float(out.hit_rate), float(pred.hit_probability)
    within = abs(q - p) <= 0.02 or lo <= q <= hi
    mean_ok = None
    if abs(sim_mean) > 1e-3:
        mean_ok = bool(abs(pred.lateral_offset_mean - sim_mean) <= 0.1 * abs(sim_mean))
    return {"predicted": q, "simulated": p, "lo": lo, "hi": hi, "valid": bool(pred.valid),
            "flags": list(pred.flags), "within_2pp": bool(within),
            "lateral_mean_predicted_m": float(pred.lateral_offset_mean), "lateral_mean_simulated_m": sim_mean,
            "mean_within_10pct": mean_ok, "prediction_seconds": seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=300, help="predictions of the reference task plan")
    parser.add_argument("--json", default=None, metavar="PATH")
    args = parser.parse_args()

    ref = ds.reference_arm()
    shaped = ds.plan_hit(ref, [0.1, 0.45], [2.0, 0.0])
    additive = GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)
    task = HitTask.for_arm(ref, [0.1, 0.45], [2.0, 0.0], start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    cases = [("reference", ref, shaped, {
        "shaped": shaped, "hit-config-only": comparison_plan(ref, "hit-config-only", shaped),
        "task plan": ds.plan_task(ref, task, additive, paper=shaped, budget=args.budget)}, 16.0, 1e-4)]
    factory, where, direction, speed = CASES["ur5"]
    ur5 = factory()
    d = np.asarray(direction, float)
    ur5_shaped = ds.plan_hit(ur5, ur5.position(np.asarray(where, float)), speed * d / np.linalg.norm(d))
    ur5_plans = {"shaped": ur5_shaped, "hit-config-only": comparison_plan(ur5, "hit-config-only", ur5_shaped)}
    cases.append(("ur5", ur5, ur5_shaped, ur5_plans, 10.0, 1e-3))

    rows = []
    print("| arm | plan | noise | predicted | simulated [95 %] | pred - sim [pp] | verdict | within 2 pp "
          "| lateral mean pred / sim [mm] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for arm_name, arm, paper, plans, s2, period in cases:
        for noise_name, noise in noise_models(arm, paper, s2, period).items():
            for plan_name, plan in plans.items():
                r = row(arm, plan, noise, args.trials, args.seed)
                r |= {"arm": arm_name, "plan": plan_name, "noise": noise_name, "describe": noise.describe()}
                rows.append(r)
                verdict = "valid" if r["valid"] else "flagged " + ",".join(r["flags"])
                print(f"| {arm_name} | {plan_name} | {noise_name} | {100 * r['predicted']:.2f} % "
                      f"| {100 * r['simulated']:.2f} % [{100 * r['lo']:.2f}, {100 * r['hi']:.2f}] "
                      f"| {100 * (r['predicted'] - r['simulated']):+.2f} | {verdict} "
                      f"| {'yes' if r['within_2pp'] else 'NO'} "
                      f"| {1e3 * r['lateral_mean_predicted_m']:.2f} "
                      f"/ {1e3 * r['lateral_mean_simulated_m']:.2f} |",
                      flush=True)
    valid = [r for r in rows if r["valid"]]
    print(f"\n{sum(r['within_2pp'] for r in valid)} of {len(valid)} valid rows within 2 pp "
          f"({len(rows) - len(valid)} flagged); lateral mean within 10 % on "
          f"{sum(bool(r['mean_within_10pct']) for r in valid if r['mean_within_10pct'] is not None)} of "
          f"{sum(r['mean_within_10pct'] is not None for r in valid)} rows whose mean exceeds 1 mm")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
