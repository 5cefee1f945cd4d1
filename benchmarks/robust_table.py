"""The robust planner against the paper's, judged by a 20 000-trial Monte Carlo (issue 11).

For each noise reading, a robust plan is made *for that noise* and swung 20 000 times beside the
paper's `shaped` plan and the `hit-config-only` ablation (same noise draws); predicted and simulated
P_hit side by side, the ball direction within +-10 degrees, the planning time. Then the noise sweep
(the study's scales, extended upward until even `robust` falls below 50 %), and MuJoCo's own contact
on 1000 robust trials at the default reading.

Run: ``python3 benchmarks/robust_table.py [--trials 20000] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import dynshape as ds
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.experiments.scene import add_bat_and_ball
from dynshape.planning import comparison_plan
from dynshape.simulation.mujoco_engine import MujocoEngine

READINGS = {
    "16 @ 0.1 ms (default)": ((16.0, 16.0, 16.0), 1e-4),
    "(16, 16, 0) @ 0.1 ms": ((16.0, 16.0, 0.0), 1e-4),
    "16 @ 1 ms": ((16.0, 16.0, 16.0), 1e-3),
}
#: The study's sweep, extended upward (x2 per point) until even `robust` falls below 50 % (it does at 4096).
SCALES = tuple(2.0 ** k for k in range(-4, 14))


def _simulate(arm, plan, noise, trials, seed):
    geo = plan.bat(arm)
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=trials, seed=seed))
    angle = np.rad2deg(out.ball_angle[out.hit])
    within = float(np.mean(np.abs(angle) <= 10.0)) if angle.size else float("nan")
    return out.hit_rate, within, ds.predict_hit(arm, plan, geo, noise)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=9)
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args()
    arm = ds.reference_arm()
    shaped = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    fixed = {"shaped": shaped, "hit-config-only": comparison_plan(arm, "hit-config-only", shaped)}
    out: dict[str, object] = {"readings": {}, "sweep": []}
    print(f"| noise | trajectory | simulated ({args.trials}) | predicted | within ±10° | planning [s] |")
    print("|---|---|---|---|---|---|")
    for label, (var, period) in READINGS.items():
        noise = ds.GaussianWhiteNoise(var, period=period)
        start = time.perf_counter()
        robust = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0), objective="robust", noise=noise)
        seconds = time.perf_counter() - start
        rows = {}
        for name, plan in {**fixed, "robust": robust}.items():
            rate, within, pred = _simulate(arm, plan, noise, args.trials, args.seed)
            rows[name] = {"simulated": rate, "predicted": pred.hit_probability, "valid": pred.valid,
                          "within_10": within}
            when = f"{seconds:.2f}" if name == "robust" else ""
            print(f"| {label} | {name} | {100 * rate:.3f} % | {100 * pred.hit_probability:.3f} %"
                  f"{'' if pred.valid else ' (invalid)'} | {100 * within:.1f} % | {when} |")
        c = robust.robust
        rows["robust"]["choice"] = {"duration_s": c.duration, "path_scale": c.path_scale,
                                    "null_speed": c.null_speed, "planning_s": seconds}
        out["readings"][label] = rows
    print("\nsweep (sigma^2 = 16 x scale at 0.1 ms; robust planned for each point):")
    print("| intensity [N² m² s] | shaped | hit-config-only | robust | robust − max(others) |")
    print("|---|---|---|---|---|")
    for scale in SCALES:
        noise = ds.GaussianWhiteNoise(np.full(3, 16.0 * scale), period=1e-4)
        robust = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0), objective="robust", noise=noise)
        rates = {name: _simulate(arm, plan, noise, args.trials, args.seed)[0]
                 for name, plan in {**fixed, "robust": robust}.items()}
        gap = rates["robust"] - max(rates["shaped"], rates["hit-config-only"])
        out["sweep"].append({"scale": scale, "intensity": 16.0 * scale * 1e-4, **rates})
        print(f"| {16.0 * scale * 1e-4:.2e} | {100 * rates['shaped']:.2f} % | "
              f"{100 * rates['hit-config-only']:.2f} % | {100 * rates['robust']:.2f} % | "
              f"{100 * gap:+.2f} pp |")
        if rates["robust"] < 0.5:
            break
    noise = ds.GaussianWhiteNoise([16.0] * 3)
    robust = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0), objective="robust", noise=noise)
    geo = robust.bat(arm)
    engine = MujocoEngine(arm, scene=lambda spec: add_bat_and_ball(spec, arm, geo))
    ens, fast = coasting_outcome(arm, robust, geo, noise, mc=MonteCarloSettings(trials=1000, seed=args.seed,
                                                                               engine=engine))
    speed = np.linalg.norm(ens.scene_state[:, -1, 7:9], axis=1)
    mujoco = speed > 1e-3
    out["contact_check"] = {"trials": 1000, "mujoco_hits": int(mujoco.sum()), "evaluator_hits": fast.hits,
                            "agreement": float(np.mean(mujoco == fast.hit))}
    print(f"\nMuJoCo contact, robust at the default reading: {int(mujoco.sum())}/1000 hits "
          f"(evaluator {fast.hits}/1000, agreement {100 * np.mean(mujoco == fast.hit):.1f} %)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
