"""The hit prediction under a model-error ensemble against a 20 000-trial Monte Carlo (issue 23 item 3).

Every trial simulates its own plant, drawn from the ensemble (docs/guide/model-error.md); the prediction
carries the mean plant and the parameter term (docs/design.md §8). Rows: the reference arm's shaped,
baseline and hit-config-only plans at the paper's reading (16 N^2 m^2 per 0.1 ms), the UR5's shaped and
hit-config-only plans (10 N^2 m^2 per 1 ms), each without and with the ensemble. Each row: the predicted
P_hit, the Monte Carlo's with its 95 % Wilson interval, the lateral offset's mean and standard deviation
predicted and simulated, the verdict; a valid row agrees when the prediction is within 2 percentage
points or inside the interval, and its mean lateral offset within 10 % of the Monte Carlo's where that
mean exceeds 1 mm (the issue's checks).

Run: ``python3 benchmarks/model_error.py [--trials 20000] [--spec SPEC] [--json out.json]`` (default
spec: the issue's ``mass=0.1,inertia=0.1,com=0.005,friction=0.3,armature=0.05``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import arms
import dynshape as ds
from dynshape.analysis import plan_bat
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.experiments.maps import wilson_interval
from dynshape.planning import comparison_plan

SPEC = "mass=0.1,inertia=0.1,com=0.005,friction=0.3,armature=0.05"


def _row(arm, plan, geo, noise, spread, trials, seed) -> dict:
    start = time.perf_counter()
    pred = ds.predict_hit(arm, plan, geo, noise, model_error=spread)
    seconds = time.perf_counter() - start
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=trials, seed=seed,
                                                                          model_error=spread))
    lo, hi = wilson_interval(out.hits, out.trials)
    lat = out.lateral_offset[np.isfinite(out.pass_time)]
    lat = lat if lat.ndim == 1 else lat[:, 0]  # 3-D: along the paddle's face axis
    mean = float(lat.mean())
    hit_ok = abs(pred.hit_probability - out.hit_rate) <= 0.02 or lo <= pred.hit_probability <= hi
    mean_ok = None if abs(mean) <= 1e-3 else bool(abs(pred.lateral_offset_mean - mean) <= 0.1 * abs(mean))
    return {"predicted": pred.hit_probability, "simulated": out.hit_rate, "interval": [lo, hi],
            "lateral_mean_mm": {"predicted": 1e3 * pred.lateral_offset_mean, "simulated": 1e3 * mean},
            "lateral_std_mm": {"predicted": 1e3 * pred.lateral_offset_std,
                               "simulated": 1e3 * float(lat.std())},
            "valid": pred.valid, "flags": list(pred.flags), "agrees": bool(hit_ok), "mean_agrees": mean_ok,
            "predict_seconds": seconds}


def cases():
    """(arm label, arm, {plan name: plan}, noise, geometry of each plan)."""
    arm = arms.reference()
    shaped = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    plans = {"shaped": shaped} | {n: comparison_plan(arm, n, shaped) for n in ("baseline", "hit-config-only")}
    geos = {n: plan_bat(arm, p.q[p.hit_index], shaped.hit_velocity, shaped.target) for n, p in plans.items()}
    yield "reference", arm, plans, ds.GaussianWhiteNoise([16.0] * 3), geos
    ur5 = arms.ur5()
    target = ur5.position([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
    shaped = ds.plan_hit(ur5, target, 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0))
    plans = {"shaped": shaped, "hit-config-only": comparison_plan(ur5, "hit-config-only", shaped)}
    geos = {n: plan_bat(ur5, p.q[p.hit_index], shaped.hit_velocity, shaped.target) for n, p in plans.items()}
    yield "ur5", ur5, plans, ds.GaussianWhiteNoise([10.0] * ur5.n, period=1e-3), geos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--spec", default=SPEC, help=f"the model error (default {SPEC})")
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args()
    spread = ds.ModelUncertainty.parse(args.spec)
    print(f"model error `{spread.spec()}`, {args.trials} trials per row\n")
    print("| arm | plan | model error | P_hit predicted | Monte Carlo [95 %] | lateral mean pred / MC [mm] "
          "| lateral std pred / MC [mm] | verdict | agrees (P_hit, mean) |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for label, arm, plans, noise, geos in cases():
        for name, plan in plans.items():
            for model_error in (None, spread):
                r = _row(arm, plan, geos[name], noise, model_error, args.trials, args.seed)
                rows.append({"arm": label, "plan": name, "model_error": model_error is not None, **r})
                lo, hi = r["interval"]
                why = "; ".join(f.split(":")[0] for f in r["flags"])
                verdict = "valid" if r["valid"] else f"invalid: {why}"
                mean = "—" if r["mean_agrees"] is None else ("yes" if r["mean_agrees"] else "NO")
                print(f"| {label} | {name} | {'yes' if model_error else 'no'} | {100 * r['predicted']:.2f} % "
                      f"| {100 * r['simulated']:.2f} % [{100 * lo:.2f}, {100 * hi:.2f}] "
                      f"| {r['lateral_mean_mm']['predicted']:.2f} / {r['lateral_mean_mm']['simulated']:.2f} "
                      f"| {r['lateral_std_mm']['predicted']:.2f} / {r['lateral_std_mm']['simulated']:.2f} "
                      f"| {verdict} | {'yes' if r['agrees'] else 'NO'}, {mean} |", flush=True)
    ens = [r for r in rows if r["model_error"] and r["valid"]]
    print(f"\nunder the ensemble: valid {len(ens)} of {sum(r['model_error'] for r in rows)}; P_hit agrees on "
          f"{sum(r['agrees'] for r in ens)}; mean lateral offset > 1 mm on "
          f"{sum(r['mean_agrees'] is not None for r in ens)}, within 10 % on "
          f"{sum(bool(r['mean_agrees']) for r in ens)}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"spec": spread.spec(), "trials": args.trials, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
