"""Coverage of the task planner on the issue-15 3-D map with a fixed ready pose (issue 22, "Coverage").

For every cell (target on a 3 x 3 x 3 box in the arm's reach, azimuth 0/45/90 deg in the horizontal
plane, speed 1.5 m/s) of one arm, from that arm's ready pose at rest:

1. the *reference* feasibility: limit-respecting IK (``project_within_limits`` from the ready pose and
   from a seeded spread) reaches the target, and some plain quintic from the ready pose at rest to
   one of those IK solutions, with the minimum-norm hitting joint velocity ``J^+ v`` and zero hitting
   acceleration, of a duration on the grid 0.2, 0.3, ..., 1.5 s, keeps the joint, joint-velocity and
   torque (samples and held) limits;
2. the task planner (``plan_task``, hit-time window 0.1-1.5 s, start = the ready pose) under the
   default reading (sigma^2 = 16 N^2 m^2 on every joint, every 0.1 ms), its feasibility or the
   verbatim reason, its predictions, and a Monte Carlo of its plan (``coasting_outcome``, seed 0):
   contact, success (contact and the ball within +-10 deg), and the share of hits within +-10 deg.

    PYTHONPATH=src python3 benchmarks/task_coverage.py --arm ur5 --budget 300 --trials 400 \
        --out benchmarks/results/task_coverage_ur5.json

Boxes: the UR5's is the issue-15 map's (docs/guide/maps.md: x 0.2-0.6, y 0.2-0.6, z 0-0.4 m); the
Panda's x 0.3-0.6, y -0.2-0.2, z 0.2-0.6 m and the xArm7's x 0.25-0.55, y -0.2-0.2, z 0.1-0.5 m were
chosen around each ready pose's tip. A run resumes from its --out file (same settings only); the
cells run in a seeded order, so a partial run is a spread over the grid. Results of issue 22 in
benchmarks/results/task_coverage_*.json (the summary holds the counts, the reasons by kind and the
cells a quintic reaches that the planner does not).
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import arms
import dynshape as ds
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError, SimulationError
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import ShapedSwing, project_within_limits
from dynshape.task import HitTask

SPEED = 1.5
AZIMUTHS_DEG = (0.0, 45.0, 90.0)
TOLERANCE = float(np.deg2rad(10.0))
QUINTIC_DURATIONS = tuple(np.round(np.arange(0.2, 1.5001, 0.1), 3))
HIT_TIME_WINDOW = (0.1, 1.5)
IK_SPREAD = 64

#: per arm: factory, ready pose [deg], the box (x, y, z as (lo, hi, count)) [m]
ARMS = {
    # the UR5 box is the issue-15 map's (docs/guide/maps.md)
    "ur5": (arms.ur5, (0, -90, 90, -90, -90, 0), ((0.2, 0.6, 3), (0.2, 0.6, 3), (0.0, 0.4, 3))),
    "panda": (arms.panda, (0, -45, 0, -135, 0, 90, 45), ((0.3, 0.6, 3), (-0.2, 0.2, 3), (0.2, 0.6, 3))),
    "xarm7": (arms.xarm7, (0, -30, 0, 30, 0, 60, 0), ((0.25, 0.55, 3), (-0.2, 0.2, 3), (0.1, 0.5, 3))),
}


def cells(box):
    axes = [np.linspace(lo, hi, k) for lo, hi, k in box]
    return [(np.array(p), a) for p in itertools.product(*axes) for a in AZIMUTHS_DEG]


def ik_solutions(arm, ready, target, rng):
    """Distinct limit-respecting IK solutions at ``target`` from the ready pose and a seeded spread."""
    spread = rng.uniform(arm.lower_limits, arm.upper_limits, size=(IK_SPREAD, arm.n))
    q, ok = project_within_limits(arm, np.vstack([ready, spread]), target)
    out = []
    for row in q[ok]:
        if all(np.max(np.abs(row - o)) > 1e-3 for o in out):
            out.append(row)
    return out


def quintic_ok(arm, dyn, ready, q_h, velocity):
    """The shortest duration on the grid whose plain quintic keeps every limit, else None, and why."""
    qd_h = np.linalg.pinv(dyn.jacobian(q_h)) @ velocity
    if np.any(np.abs(qd_h) > arm.velocity_limits):
        return None, f"J+v over the velocity limits ({np.max(np.abs(qd_h) / arm.velocity_limits):.3f}x)"
    why = "no duration"
    for T in QUINTIC_DURATIONS:
        swing = ShapedSwing.from_quintic(ready, np.zeros(arm.n), q_h, qd_h, np.zeros(arm.n), T, 6)
        try:
            smp = sample_motion(arm, swing, control_period=1e-3)
        except InvalidInputError:
            why = "joint limits"
            continue
        if np.any(np.abs(smp.qd) > arm.velocity_limits * (1 + 1e-9)):
            why = "velocity"
            continue
        if np.any(np.abs(smp.tau) > arm.torque_limits * (1 + 1e-9)) or \
                np.any(np.abs(smp.tau_hold) > arm.torque_limits * (1 + 1e-9)):
            why = "torque"
            continue
        return float(T), "ok"
    return None, why


def run_cell(arm, dyn, ready, target, azimuth_deg, noise, budget, trials, index):
    a = np.deg2rad(azimuth_deg)
    velocity = SPEED * np.array([np.cos(a), np.sin(a), 0.0])
    rec = {"cell": index, "target": target.tolist(), "azimuth_deg": azimuth_deg,
           "velocity": velocity.tolist()}
    rng = np.random.default_rng(index)
    sols = ik_solutions(arm, ready, target, rng)
    rec["ik_solutions"] = len(sols)
    rec["reachable"] = bool(sols)
    best, whys = None, []
    for q_h in sols:
        T, why = quintic_ok(arm, dyn, ready, q_h, velocity)
        whys.append(why)
        if T is not None and (best is None or T < best):
            best = T
    rec["quintic_feasible"] = best is not None
    rec["quintic_duration"] = best
    rec["quintic_reasons"] = sorted(set(w for w in whys if not w.startswith("J+v")))
    ratios = [float(w.split("(")[1].rstrip("x)")) for w in whys if w.startswith("J+v")]
    rec["jpv_over_velocity_limits"] = len(ratios)
    rec["jpv_ratio_min"] = min(ratios) if ratios else None
    clock = time.perf_counter()
    try:
        task = HitTask.for_arm(arm, target, velocity, start=ready, hit_time_window=HIT_TIME_WINDOW)
        plan = ds.plan_task(arm, task, noise, budget=budget, seed=0)
    except (InfeasibleError, InvalidInputError) as err:
        rec.update(feasible=False, reason=f"{type(err).__name__}: {err}",
                   plan_seconds=time.perf_counter() - clock)
        return rec
    rec["plan_seconds"] = time.perf_counter() - clock
    ch = plan.robust
    rec.update(feasible=True, reason=None, duration=ch.duration, run_up=ch.run_up,
               predicted_contact=ch.predicted_contact, predicted_direction=ch.predicted_direction,
               predicted_success=ch.predicted_success, prediction_valid=bool(ch.prediction_valid))
    try:
        mc = MonteCarloSettings(trials=trials, seed=0)
        _, out = coasting_outcome(arm, plan, plan.bat(arm), noise, mc=mc)
    except (SimulationError, InvalidInputError) as err:
        rec["mc_error"] = f"{type(err).__name__}: {err}"
        return rec
    hit = np.asarray(out.hit)
    ok = np.asarray(out.success(TOLERANCE))
    rec.update(mc_trials=trials, mc_contact=float(hit.mean()), mc_success=float(ok.mean()),
               mc_within_10deg_of_hits=float(ok.sum() / hit.sum()) if hit.any() else None,
               mc_fouls=int(np.sum(out.foul)) if out.foul is not None else None,
               mc_angle_deg_mean=float(np.rad2deg(np.mean(np.abs(out.ball_angle[hit]))))
               if hit.any() else None)
    return rec


def _seed_durations():
    """The durations the task planner seeds its search at for the window (its four, geometric)."""
    return np.geomspace(max(HIT_TIME_WINDOW[0], 4e-3), HIT_TIME_WINDOW[1], 4)


def summarise(records):
    ref = [r for r in records if r["quintic_feasible"]]
    feas = [r for r in records if r["feasible"]]
    feas_ref = [r for r in ref if r["feasible"]]
    with_mc = [r for r in feas_ref if "mc_success" in r]
    hits = sum(r["mc_contact"] * r["mc_trials"] for r in with_mc)
    within = sum(r["mc_success"] * r["mc_trials"] for r in with_mc)
    reasons, kinds = {}, {}
    for r in records:
        if not r["feasible"]:
            reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
            kind = re.sub(r"\([-0-9.e+]+\)", "(...)", re.sub(r"closest of \d+", "closest of N", r["reason"]))
            kinds[kind] = kinds.get(kind, 0) + 1
    return {
        "cells": len(records),
        "reachable": sum(r["reachable"] for r in records),
        "reachable_and_quintic_feasible": len(ref),
        "planner_feasible_among_them": len(feas_ref),
        "planner_feasible_outside_them": len(feas) - len(feas_ref),
        "planner_feasible_share_among_them": len(feas_ref) / len(ref) if ref else None,
        "mean_mc_success_over_feasible_reference_cells": float(np.mean([r["mc_success"] for r in with_mc]))
        if with_mc else None,
        "mean_mc_success_over_all_feasible_cells":
            float(np.mean([r["mc_success"] for r in feas if "mc_success" in r]))
        if feas else None,
        "share_of_hits_within_10deg": within / hits if hits else None,
        "mean_predicted_success_over_feasible": float(np.mean([r["predicted_success"] for r in feas]))
        if feas else None,
        "plan_seconds_mean": float(np.mean([r["plan_seconds"] for r in records])),
        "plan_seconds_max": float(np.max([r["plan_seconds"] for r in records])),
        "plan_seconds_mean_feasible": float(np.mean([r["plan_seconds"] for r in feas])) if feas else None,
        "mean_mc_contact_over_feasible": float(np.mean([r["mc_contact"] for r in with_mc]))
        if with_mc else None,
        "mean_predicted_direction_over_feasible": float(np.mean([r["predicted_direction"] for r in feas]))
        if feas else None,
        "quintic_feasible_planner_infeasible_cells": [r["cell"] for r in ref if not r["feasible"]],
        "planner_durations_on_a_seed": sum(any(abs(r["duration"] - T) < 1e-3 for T in _seed_durations())
                                           for r in feas),
        "infeasible_reason_kinds": dict(sorted(kinds.items(), key=lambda kv: -kv[1])),
        "infeasible_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arm", choices=sorted(ARMS), required=True)
    p.add_argument("--budget", type=int, default=300)
    p.add_argument("--trials", type=int, default=500)
    p.add_argument("--cells", type=int, default=None,
                   help="run the first N cells of a seeded order (a spread)")
    p.add_argument("--only", type=int, nargs="*", default=None, help="run these cell indices")
    p.add_argument("--noise-variance", type=float, default=16.0,
                   help="sigma^2 [N^2 m^2] on every joint, every 0.1 ms (default 16: the default reading)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    factory, ready_deg, box = ARMS[args.arm]
    arm = factory()
    dyn = Dynamics(arm)
    ready = np.deg2rad(np.asarray(ready_deg, float))
    noise = GaussianWhiteNoise(np.full(arm.n, args.noise_variance), period=1e-4)
    grid = cells(box)
    index = list(range(len(grid)))
    if args.only:
        index = args.only
    else:  # a seeded order, so that the cells done so far are a spread over the grid
        index = np.random.default_rng(0).permutation(len(grid)).tolist()
        if args.cells is not None:
            index = index[:args.cells]
    records = []
    done = {}
    if args.out.exists():  # resume a run of the same settings
        old = json.loads(args.out.read_text())
        if (old.get("budget"), old.get("trials"), old.get("arm")) != (args.budget, args.trials, args.arm) or \
                not old.get("noise", "").startswith(f"isotropic {args.noise_variance:g} "):
            raise SystemExit(f"{args.out} holds a run of other settings; give another --out")
        done = {r["cell"]: r for r in old.get("records", [])}
    for i in index:
        if i in done:
            records.append(done[i])
            continue
        target, az = grid[i]
        rec = run_cell(arm, dyn, ready, target, az, noise, args.budget, args.trials, i)
        records.append(rec)
        shown = ("cell", "target", "azimuth_deg", "quintic_feasible", "feasible", "plan_seconds",
                 "predicted_success", "mc_success", "reason")
        print(json.dumps({k: rec.get(k) for k in shown}), flush=True)
        result = {"arm": args.arm, "ready_deg": list(ready_deg), "box": box, "speed": SPEED,
                  "azimuths_deg": AZIMUTHS_DEG, "hit_time_window": HIT_TIME_WINDOW, "budget": args.budget,
                  "trials": args.trials, "noise": f"isotropic {args.noise_variance:g} N^2 m^2 every 1e-4 s",
                  "quintic_durations": QUINTIC_DURATIONS, "records": records}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({**result, "summary": summarise(records)}, indent=1))
    final = json.loads(args.out.read_text())
    final["records"] = records
    final["summary"] = summarise(records)
    args.out.write_text(json.dumps(final, indent=1))
    print(json.dumps(final["summary"], indent=1))


if __name__ == "__main__":
    main()
