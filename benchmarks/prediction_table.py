"""The hit prediction against a 20 000-trial Monte Carlo, scenario by scenario (issue 10's table).

Rows: {shaped, baseline, hit-config-only} x {sigma^2 = 16 at 0.1 ms, (16, 16, 0) at 0.1 ms, 16 at
1 ms, 4 at 0.1 ms} on the reference arm, plus the vertical reference arm (gravity in the plane): the
same joint-space swings as `hit-config-only` and `baseline` (their nominal torque now holds the arm
against gravity), at the default reading. Each row: predicted P_hit, the Monte Carlo's with its 95 %
interval, the lateral std predicted and simulated, the verdict, and whether a valid row is within
2 percentage points or inside the interval. Then section II-B: the predicted task covariance of the
Fig. 3 motion at t = 0.18 s and at the goal against the Monte Carlo's (relative Frobenius, axes).

Run: ``python3 benchmarks/prediction_table.py [--trials 20000] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import dynshape as ds
from dynshape.analysis import plan_bat, predict_hit_from_nominal
from dynshape.experiments.experiment import ensemble_outcome
from dynshape.experiments.maps import wilson_interval
from dynshape.motion import coast_after, sample_motion
from dynshape.paper import SECTION2_TIME, SECTION2_VARIANCE
from dynshape.planning import comparison_plan
from dynshape.planning.comparison import fig3_trajectory
from dynshape.trajectory import QuinticTrajectory

READINGS = {
    "16 @ 0.1 ms": ((16.0, 16.0, 16.0), 1e-4),
    "(16, 16, 0) @ 0.1 ms": ((16.0, 16.0, 0.0), 1e-4),
    "16 @ 1 ms": ((16.0, 16.0, 16.0), 1e-3),
    "4 @ 0.1 ms": ((4.0, 4.0, 4.0), 1e-4),
}


def _row(arm, nominal, hit, geo, noise, trials, seed):
    start = time.perf_counter()
    pred = predict_hit_from_nominal(arm, nominal, hit, geo, noise)
    seconds = time.perf_counter() - start
    ens = ds.monte_carlo(arm, nominal, noise, trials=trials, seed=seed)
    out = ensemble_outcome(arm, geo, ens)
    p = out.hit_rate
    lo, hi = wilson_interval(out.hits, trials)
    lat = out.lateral_offset[np.isfinite(out.lateral_offset)]
    ok = abs(pred.hit_probability - p) <= 0.02 or lo <= pred.hit_probability <= hi
    return {
        "predicted": pred.hit_probability, "simulated": p, "interval": [lo, hi],
        "lateral_std_mm": {"predicted": 1e3 * pred.lateral_offset_std, "simulated": 1e3 * lat.std()},
        "valid": pred.valid, "flags": list(pred.flags), "agrees": bool(ok), "predict_seconds": seconds,
    }


def scenarios(trials: int, seed: int) -> list[tuple[str, str, dict]]:
    rows = []
    arm = ds.reference_arm()
    shaped = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    plans = {"shaped": shaped} | {n: comparison_plan(arm, n, shaped) for n in ("baseline", "hit-config-only")}
    for reading, (var, period) in READINGS.items():
        noise = ds.GaussianWhiteNoise(var, period=period)
        for name, plan in plans.items():
            geo = plan_bat(arm, plan.q[plan.hit_index], shaped.hit_velocity, shaped.target)
            rows.append((f"reference, {reading}", name,
                         _row(arm, plan.coasting(), plan.hit_index, geo, noise, trials, seed)))
    vertical = ds.reference_arm(vertical=True)
    noise = ds.GaussianWhiteNoise(READINGS["16 @ 0.1 ms"][0], period=1e-4)
    for name in ("hit-config-only", "baseline"):
        plan = plans[name]
        h = plan.hit_index
        swing = QuinticTrajectory.from_boundary(plan.q[0], plan.q[h], plan.swing_duration, qdf=plan.qd[h])
        nominal = coast_after(sample_motion(vertical, swing))
        geo = plan_bat(vertical, plan.q[h], shaped.hit_velocity, shaped.target)
        row = _row(vertical, nominal, h, geo, noise, trials, seed)
        rows.append(("vertical (gravity), 16 @ 0.1 ms", name, row))
    return rows


def section2(trials: int, seed: int) -> list[dict]:
    arm = ds.reference_arm()
    nominal = sample_motion(arm, fig3_trajectory())
    noise = ds.GaussianWhiteNoise(SECTION2_VARIANCE)
    pred = ds.predict_errors(arm, nominal, noise)
    ens = ds.monte_carlo(arm, nominal, noise, trials=trials, seed=seed)
    out = []
    for t in (SECTION2_TIME, float(nominal.t[-1])):
        k = pred.index(t)
        err = ens.position[:, k] - ens.position[:, k].mean(axis=0)
        mc = np.cov(err.T)
        axis = np.linalg.eigh(mc)[1][:, -1]
        out.append({"t": t, "relative_frobenius": float(np.linalg.norm(pred.task_covariance[k] - mc)
                                                         / np.linalg.norm(mc)),
                    "axis_angle_deg": float(np.rad2deg(ds.axis_angle(axis, pred.noise_direction[k])))})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args()
    rows = scenarios(args.trials, args.seed)
    print(f"| arm, noise | trajectory | P_hit predicted | Monte Carlo ({args.trials}) [95 %] | "
          "lateral std pred / MC [mm] | verdict | agrees |")
    print("|---|---|---|---|---|---|---|")
    for where, name, r in rows:
        lo, hi = r["interval"]
        verdict = "valid" if r["valid"] else "invalid: " + "; ".join(f.split(":")[0] for f in r["flags"])
        print(f"| {where} | {name} | {100 * r['predicted']:.2f} % | {100 * r['simulated']:.2f} % "
              f"[{100 * lo:.2f}, {100 * hi:.2f}] | {r['lateral_std_mm']['predicted']:.2f} / "
              f"{r['lateral_std_mm']['simulated']:.2f} | {verdict} | {'yes' if r['agrees'] else 'NO'} |")
    valid = [r for _, _, r in rows if r["valid"]]
    print(f"\nvalid {len(valid)} of {len(rows)}; valid rows that agree: {sum(r['agrees'] for r in valid)}; "
          f"invalid rows that would have agreed: {sum(r['agrees'] for _, _, r in rows if not r['valid'])}; "
          f"prediction time median {1e3 * np.median([r['predict_seconds'] for _, _, r in rows]):.0f} ms")
    s2 = section2(args.trials, args.seed)
    for item in s2:
        print(f"section II-B t = {item['t']:.2f} s: covariance within "
              f"{100 * item['relative_frobenius']:.2f} % (Frobenius), principal axis within "
              f"{item['axis_angle_deg']:.3f} deg")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"rows": [{"where": w, "trajectory": n, **r} for w, n, r in rows], "section2": s2}, fh,
                      indent=2)


if __name__ == "__main__":
    main()
