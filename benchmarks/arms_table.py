"""Issue 12's table: `dynshape study` on the arms of example-robot-data and the vertical reference arm.

    python3 benchmarks/arms_table.py [ARM ...] [--trials 1000] [--out DIR]

For each arm (a 3-D task at a reachable target, a speed inside its torque limits; the cases below
say which) it runs the study of :func:`dynshape.experiments.arm_study.run_arm_study` and prints one
markdown row: n, r, phase-1 families, the mean angle between u_max and the path, verify(), the
noise-free MuJoCo replay's miss, the engines' agreement, the hit rates, and the study's wall time.
With ``--out`` each report is written as ``DIR/<arm>``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import arms
from dynshape.experiments.arm_study import ArmStudyConfig, run_arm_study
from dynshape.experiments.experiment import MonteCarloSettings

#: arm -> (factory, configuration whose tip is the target [rad] or the target [m], direction, speed [m/s])
CASES = {
    "ur5": (arms.ur5, [0.0, -1.5, 2.0, -0.5, 0.0, 0.0], [1.0, 1.0, 0.0], 1.5),
    "panda": (arms.panda, [0.0, 0.0, 0.0, -1.8, 0.0, 1.8, 0.8], [1.0, 0.0, 0.0], 0.5),
    "xarm7": (arms.xarm7, [0.0, 0.3, 0.0, 1.2, 0.0, 0.9, 0.0], [1.0, 0.0, 0.0], 1.5),
    "kinova": (arms.kinova, [0.0, 2.9, 1.3, 0.0, 2.0, 0.0], [1.0, 0.0, 0.0], 1.5),
    "reference_vertical": (arms.reference_vertical, [0.3, 0.3], [1.0, -1.0], 1.5),
}


def run(name: str, trials: int, out: Path | None) -> str:
    factory, where, direction, speed = CASES[name]
    arm = factory()
    where = np.asarray(where, float)
    target = arm.position(where) if where.size == arm.n else where
    d = np.asarray(direction, float)
    velocity = speed * d / np.linalg.norm(d)
    cfg = ArmStudyConfig(target=tuple(target.tolist()), velocity=tuple(velocity.tolist()),
                         mc=MonteCarloSettings(trials=trials))
    start = time.perf_counter()
    try:
        result = run_arm_study(arm, cfg)
    except Exception as exc:
        where_ = np.round(target, 3).tolist()
        return f"| {name} | {arm.n} | {arm.n - arm.m} | {where_} | — | {type(exc).__name__}: {exc} |"
    seconds = time.perf_counter() - start
    if out is not None:
        from dynshape.report.arm_report import write_arm_report

        out.mkdir(parents=True, exist_ok=True)
        write_arm_report(result, out / name, force=True)
    s = result.summary()
    shaped = s["plans"].get("shaped")  # made (judged or over the limits), or absent
    rates = ", ".join(f"{k} {100 * s['results'][k]['hit_rate']:.1f} %" if r["feasible"]
                      else f"{k} infeasible ({r['reason']})" for k, r in s["rows"].items())
    engines = max(((c["max_difference_rad"] or 0.0) for c in s["engine_check"].values()), default=0.0)
    flagged = sum(c["flagged_limit_crossings"] for c in s["engine_check"].values())
    plan = result.plans.get("shaped") or result.over_limits.get("shaped")
    failed = ("no plan",) if plan is None else plan.verify(arm).failed
    align = "—" if shaped is None else f"{shaped['alignment_deg']['mean']:.1f}°"
    replay = "—" if result.replay_error is None else f"{1e3 * result.replay_error:.4f} mm"
    return (f"| {name} | {arm.n} | {arm.n - arm.m} | {np.round(target, 3).tolist()}, "
            f"{np.round(velocity, 3).tolist()} m/s | {len(s['families'])} | {align} | "
            f"{'passes' if not failed else 'fails ' + ', '.join(failed)} | "
            f"{replay} | {engines:.1e} rad ({flagged} flagged) | {rates} | "
            f"{seconds:.0f} s |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="*", default=list(CASES),
                        help=f"any of {', '.join(CASES)} (default all)")
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    unknown = sorted(set(args.arms) - set(CASES))
    if unknown:
        parser.error(f"unknown arm(s) {', '.join(unknown)}; choose from {', '.join(CASES)}")
    print("| arm | n | r | target, velocity | families | u_max vs path (mean) | verify | MuJoCo replay miss "
          "| engines (max final Δq) | hit rates | study time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.arms:
        print(run(name, args.trials, args.out), flush=True)


if __name__ == "__main__":
    main()
