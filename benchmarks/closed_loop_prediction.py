"""The closed-loop hit prediction against a 20 000-trial closed-loop Monte Carlo (issue 24).

Plans: on the reference arm the paper's shaped plan and hit-config-only (as ``noise_models.py`` builds
them), at the hard reading (sigma^2 = 16 N^2 m^2 held 1 ms, where open loop hits about half the time)
and the default one (16 every 0.1 ms); on the UR5 (the case of ``arms_table.py``) the shaped plan and
hit-config-only at sigma^2 = 10 every 1 ms (the base reading) and 40 every 1 ms (harder). Controllers:
PD on the arm's stiff gain set (:func:`dynshape.control.stiff_gains`: the reference arm's Kp = (1000,
300, 30) N m/rad, Kd = (50, 15, 1.5) N m s/rad) at gain scales 0.001, 0.003, 0.01, 0.03 and 0.1, no
delay and exact measurements; then one row per plan at 0.01 with a delay of one sample, measurement
noise (sq = 1e-4 rad, sqd = 1e-2 rad/s) and a 17-bit encoder (the realistic sensor path), and one at
0.1 under Franka's torque-rate limit of 1000 N m/s (flagged where the limit is within reach).

Each row: predicted P_hit (``predict_hit(..., controller=)``), the Monte Carlo's
(``monte_carlo(..., controller=)``, the compiled engine) with its 95 % Wilson interval, their difference,
whether a valid prediction is within 2 pp (or inside the interval), and the prediction's time.

Run: ``python3 benchmarks/closed_loop_prediction.py [--trials 20000] [--out benchmarks/results/...md]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from arms_table import CASES

import dynshape as ds
from dynshape.control import Controller, stiff_gains
from dynshape.experiments.experiment import ensemble_outcome
from dynshape.experiments.maps import wilson_interval
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import comparison_plan

SCALES = (0.001, 0.003, 0.01, 0.03, 0.1)
ENCODER = 2 * np.pi / 2**17  # rad


def controllers(arm: ds.Arm) -> dict[str, Controller]:
    kp, kd = stiff_gains(arm)
    out = {f"PD x {s:g}": Controller.pd(kp, kd, gain_scale=s) for s in SCALES}
    out["PD x 0.01, delay 1, sensor noise, encoder"] = Controller.pd(
        kp, kd, gain_scale=0.01, delay=1, measurement_std=(1e-4, 1e-2), resolution=ENCODER)
    out["PD x 0.1, torque rate <= 1000 N m/s"] = Controller.pd(kp, kd, gain_scale=0.1, torque_rate=1000.0)
    return out


def row(arm: ds.Arm, plan: ds.HittingPlan, noise: ds.NoiseModel, ctl: Controller | None, trials: int,
        seed: int) -> dict[str, object]:
    geo = plan.bat(arm)
    ds.predict_hit(arm, plan, geo, noise, controller=ctl)  # warm
    start = time.perf_counter()
    for _ in range(3):
        pred = ds.predict_hit(arm, plan, geo, noise, controller=ctl)
    seconds = (time.perf_counter() - start) / 3
    start = time.perf_counter()
    ens = ds.monte_carlo(arm, plan.coasting(), noise, trials=trials, seed=seed, controller=ctl,
                         progress=False)
    mc_seconds = time.perf_counter() - start
    out = ensemble_outcome(arm, geo, ens)
    lo, hi = wilson_interval(int(out.hits), int(out.trials))
    p, q = float(out.hit_rate), float(pred.hit_probability)
    within = abs(q - p) <= 0.02 or lo <= q <= hi
    return {"predicted": q, "simulated": p, "lo": lo, "hi": hi, "valid": bool(pred.valid),
            "flags": list(pred.flags), "within_2pp": bool(within), "prediction_seconds": seconds,
            "monte_carlo_seconds": mc_seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"
                                             / "closed_loop_prediction.md"))
    args = parser.parse_args()

    ref = ds.reference_arm()
    shaped = ds.plan_hit(ref, [0.1, 0.45], [2.0, 0.0])
    ref_plans = {"shaped": shaped, "hit-config-only": comparison_plan(ref, "hit-config-only", shaped)}
    factory, where, direction, speed = CASES["ur5"]
    ur5 = factory()
    d = np.asarray(direction, float)
    ur5_shaped = ds.plan_hit(ur5, ur5.position(np.asarray(where, float)), speed * d / np.linalg.norm(d))
    ur5_plans = {"shaped": ur5_shaped, "hit-config-only": comparison_plan(ur5, "hit-config-only", ur5_shaped)}
    cases = [
        ("reference", ref, ref_plans, "16 held 1 ms", GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)),
        ("reference", ref, ref_plans, "16 every 0.1 ms", GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)),
        ("ur5", ur5, ur5_plans, "10 every 1 ms", GaussianWhiteNoise(np.full(6, 10.0), period=1e-3)),
        ("ur5", ur5, ur5_plans, "40 every 1 ms", GaussianWhiteNoise(np.full(6, 40.0), period=1e-3)),
    ]
    lines = ["# Closed-loop prediction against the closed-loop Monte Carlo (issue 24)", "",
             f"`python3 benchmarks/closed_loop_prediction.py --trials {args.trials}` (seed {args.seed}); "
             "the compiled engine. Open loop first (the controller `None`) for reference.", "",
             "| arm | plan | noise sigma^2 | controller | predicted | simulated [95 %] | pred - sim [pp] "
             "| verdict | within 2 pp | predict [ms] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    rows = []
    for arm_name, arm, plans, reading, noise in cases:
        for plan_name, plan in plans.items():
            for ctl_name, ctl in {"open loop": None, **controllers(arm)}.items():
                r = row(arm, plan, noise, ctl, args.trials, args.seed)
                r |= {"arm": arm_name, "plan": plan_name, "noise": reading, "controller": ctl_name}
                rows.append(r)
                verdict = "valid" if r["valid"] else "flagged: " + "; ".join(r["flags"])
                line = (f"| {arm_name} | {plan_name} | {reading} | {ctl_name} | {100 * r['predicted']:.2f} % "
                        f"| {100 * r['simulated']:.2f} % [{100 * r['lo']:.2f}, {100 * r['hi']:.2f}] "
                        f"| {100 * (r['predicted'] - r['simulated']):+.2f} | {verdict} "
                        f"| {'yes' if r['within_2pp'] else 'NO'} | {1e3 * r['prediction_seconds']:.1f} |")
                lines.append(line)
                print(line, flush=True)
    closed = [r for r in rows if r["controller"] != "open loop"]
    valid = [r for r in closed if r["valid"]]
    worst = max((abs(r["predicted"] - r["simulated"]) for r in valid), default=float("nan"))
    summary = (f"\nClosed loop: {sum(r['within_2pp'] for r in valid)} of {len(valid)} valid rows within 2 pp "
               f"({len(closed) - len(valid)} flagged); largest |pred - sim| of the valid rows "
               f"{100 * worst:.2f} pp.")
    for arm_name in ("reference", "ur5"):
        mine = [r for r in rows if r["arm"] == arm_name]
        t_open = [r["prediction_seconds"] for r in mine if r["controller"] == "open loop"]
        t_closed = [r["prediction_seconds"] for r in mine if r["controller"] != "open loop"]
        summary += (f"\n{arm_name}: predict_hit {1e3 * np.median(t_open):.1f} ms open loop, "
                    f"{1e3 * np.median(t_closed):.1f} ms closed loop (medians).")
    lines.append(summary)
    print(summary)
    Path(args.out).write_text("\n".join(lines) + "\n")
    Path(args.out).with_suffix(".json").write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
