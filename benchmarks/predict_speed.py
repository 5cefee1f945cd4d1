"""Warm time of the hit prediction and of the robust planner, and the predicted P_hit
(full precision) of the reference plans, to compare two versions of the code (issue 14, item 4).

Run: ``PYTHONPATH=src python3 benchmarks/predict_speed.py [--repeats 10] [--json out.json]
[--against before.json]``: with ``--against``, also the largest change of every predicted number.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import dynshape as ds
from dynshape.analysis import predict_hit
from dynshape.planning import comparison_plan

READINGS = {
    "16 @ 0.1 ms": ((16.0, 16.0, 16.0), 1e-4),
    "(16, 16, 0) @ 0.1 ms": ((16.0, 16.0, 0.0), 1e-4),
    "16 @ 1 ms": ((16.0, 16.0, 16.0), 1e-3),
}


def _best(run, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--robust-repeats", type=int, default=2)
    parser.add_argument("--json", metavar="PATH")
    parser.add_argument("--against", metavar="PATH")
    args = parser.parse_args()
    arm = ds.reference_arm()
    shaped = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    plans = {"shaped": shaped, "hit-config-only": comparison_plan(arm, "hit-config-only", shaped)}
    out: dict[str, object] = {"predicted": {}}
    for name, plan in plans.items():
        geo = plan.bat(arm)
        for label, (var, period) in READINGS.items():
            pred = predict_hit(arm, plan, geo, ds.GaussianWhiteNoise(var, period=period))
            out["predicted"][f"{name} | {label}"] = {
                "hit_probability": pred.hit_probability, "lateral_offset_std": pred.lateral_offset_std,
                "timing_std": pred.timing_std, "no_crossing": pred.no_crossing, "valid": pred.valid}
    geo = shaped.bat(arm)
    noise = ds.GaussianWhiteNoise([16.0] * 3, period=1e-4)
    out["predict_hit_ms"] = 1e3 * _best(lambda: predict_hit(arm, shaped, geo, noise), args.repeats)
    print(f"predict_hit (reference shaped plan, warm, best of {args.repeats}): "
          f"{out['predict_hit_ms']:.2f} ms")
    robust = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0), objective="robust", noise=noise)  # warm-up
    out["robust_plan_s"] = _best(
        lambda: ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0), objective="robust", noise=noise),
        args.robust_repeats)
    print(f"robust planner (warm, best of {args.robust_repeats}): {out['robust_plan_s']:.2f} s")
    c = robust.robust
    out["robust_choice"] = {"duration_s": c.duration, "path_scale": c.path_scale, "null_speed": c.null_speed}
    for key, row in out["predicted"].items():
        print(f"  {key}: P_hit {row['hit_probability']!r}")
    if args.against:
        with open(args.against) as fh:
            before = json.load(fh)
        worst = 0.0
        for key, row in out["predicted"].items():
            for field, value in row.items():
                old = before["predicted"][key][field]
                if isinstance(value, bool):
                    worst = worst if value == old else float("inf")
                else:
                    worst = max(worst, abs(value - old) / max(abs(old), 1e-300))
        print(f"largest relative change of a predicted number: {worst:.3g}")
        print(f"robust choice before {before['robust_choice']}, now {out['robust_choice']}")
        print(f"predict_hit {before['predict_hit_ms']:.2f} -> {out['predict_hit_ms']:.2f} ms; "
              f"robust planner {before['robust_plan_s']:.2f} -> {out['robust_plan_s']:.2f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1, default=lambda x: np.asarray(x).tolist())


if __name__ == "__main__":
    main()
