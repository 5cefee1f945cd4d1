"""Path tracing on the reference arm (issue 25): a 0.3 m straight line and a 0.1 m-radius semicircle,
each rest to rest in 0.5 s, open loop, sigma^2 = 16 N^2 m^2 every 0.1 ms. For each path and method
(shaped, shaped without its Monte-Carlo check, min-norm,
manipulability): the mean and largest angle between u_max and the tangent, the
planning time, the predicted cross-track and along-track std and those of an N-trial Monte Carlo
(mean and worst point along the path), and how close prediction and simulation are (the largest
relative gap of the cross-track std over the samples where the prediction is above 10 % of its peak).

Run: python3 benchmarks/trace_paths.py [--trials 10000] [--methods shaped min-norm]
     (10 000 trials: about 2 minutes per trace on a free core)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import dynshape as ds
from dynshape.path import PathRequest
from dynshape.planning.trace import trace_path
from dynshape.planning.trace_check import simulate_trace

#: The two paths of the issue's table: a line parallel to y at x = 0.3 m, and a semicircle about
#: (0.15, 0) m from 45 deg to 225 deg (counter-clockwise), both inside the arm's reach.
PATHS = {
    "line 0.3 m": PathRequest.line([0.3, -0.05], [0.3, 0.25], duration=0.5),
    "semicircle r 0.1 m": PathRequest.arc([0.15, 0.0], 0.1, np.deg2rad(45.0), np.deg2rad(225.0),
                                          duration=0.5),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--methods", nargs="+",
                        default=["shaped", "shaped-aligned", "min-norm", "manipulability"],
                        help="'shaped-aligned' is the shaped method without its Monte-Carlo check "
                             "(check_trials=0: the linear prediction alone decides)")
    parser.add_argument("--json", default=None, help="also write the rows as JSON here")
    args = parser.parse_args()
    arm = ds.reference_arm()
    noise = ds.GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)
    rows = []
    for name, path in PATHS.items():
        for method in args.methods:
            clock = time.perf_counter()
            aligned = method == "shaped-aligned"
            options = {"method": "shaped", "check_trials": 0} if aligned else {"method": method}
            tr = trace_path(arm, path, noise, **options)
            plan_s = time.perf_counter() - clock
            sim = simulate_trace(arm, tr, noise, trials=args.trials, progress=False)
            s, r = tr.summary(), sim.summary()
            valid = tr.predicted_across > 0.1 * np.max(tr.predicted_across)
            with np.errstate(invalid="ignore", divide="ignore"):
                gap = np.abs(tr.predicted_across - sim.std_across) / sim.std_across
            row = {"path": name, "method": method, "alignment_mean_deg": s["alignment_mean_deg"],
                   "alignment_max_deg": s["alignment_max_deg"], "planning_s": plan_s,
                   "peak_torque_ratio": float(np.max(np.abs(tr.nominal.tau) / arm.torque_limits)),
                   "tracking_error_mm": s["tracking_error_mm"],
                   "pred_cross_mean_mm": s["cross_track_std_mm_mean"],
                   "pred_cross_worst_mm": s["cross_track_std_mm_worst"],
                   "sim_cross_mean_mm": r["cross_track_std_mm_mean"],
                   "sim_cross_worst_mm": r["cross_track_std_mm_worst"],
                   "pred_along_mean_mm": s["along_track_std_mm_mean"],
                   "sim_along_mean_mm": r["along_track_std_mm_mean"],
                   "sim_along_worst_mm": r["along_track_std_mm_worst"],
                   "sim_normal_mean_mm": r["normal_std_mm_mean"],
                   "sim_normal_worst_mm": r["normal_std_mm_worst"],
                   "cross_gap_max": float(np.max(gap[valid])),
                   "cross_within_10pct": float(np.mean(gap[valid] <= 0.10)), "trials": sim.trials}
            rows.append(row)
            print(json.dumps(row), flush=True)
    print()
    print(f"{'path':<20}{'method':<16}{'angle mean/max':>16}{'cross pred mean/worst':>24}"
          f"{'cross sim mean/worst':>24}{'along sim mean/worst':>22}{'gap max':>9}{'<=10%':>7}{'plan s':>8}")
    for r in rows:
        print(f"{r['path']:<20}{r['method']:<16}"
              f"{r['alignment_mean_deg']:>8.1f}/{r['alignment_max_deg']:<7.1f}"
              f"{r['pred_cross_mean_mm']:>12.2f}/{r['pred_cross_worst_mm']:<11.2f}"
              f"{r['sim_cross_mean_mm']:>12.2f}/{r['sim_cross_worst_mm']:<11.2f}"
              f"{r['sim_along_mean_mm']:>11.2f}/{r['sim_along_worst_mm']:<10.2f}"
              f"{100 * r['cross_gap_max']:>8.0f}%"
              f"{100 * r['cross_within_10pct']:>6.0f}%{r['planning_s']:>8.2f}")
    for name in PATHS:
        by = {r["method"]: r for r in rows if r["path"] == name}
        for shaped in ("shaped", "shaped-aligned"):
            if shaped in by and "min-norm" in by:
                a, b = by["min-norm"], by[shaped]
                print(f"{name}: min-norm / {shaped} simulated cross-track std: mean "
                      f"{a['sim_cross_mean_mm'] / b['sim_cross_mean_mm']:.1f}x, worst "
                      f"{a['sim_cross_worst_mm'] / b['sim_cross_worst_mm']:.1f}x")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
