"""Thread-CPU medians of the predictions ``dynshape bench`` times (issue 27), and every predicted number
of a set of cases at full precision, to compare two versions of the code.

Run: ``PYTHONPATH=src python3 benchmarks/predict_compiled.py [--repeats 15] [--json out.json]
[--against before.json] [--only NAME ...]``; alternate two versions (``PYTHONPATH=/other/src``) on a
loaded machine. Prints the median and the best thread-CPU time of each case.
Timed (ms): ``reference_shaped_hit``, ``ur5_errors`` (0.4 s quintic), ``ur5_hit`` (bench's UR5 plan), as
``dynshape.bench_timing.predict_seconds`` times them; also ``reference_closed_loop`` (PD x 0.01),
``reference_model_error`` and ``ur5_model_error_errors`` (5 % mass spread). With ``--against``, the
largest relative change of every predicted number (P_hit, success, offsets, timing, the covariance at
the hit, the flags; an array's largest change over its largest entry).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

import dynshape as ds
from dynshape import bench_timing, paper
from dynshape.analysis import predict_errors, predict_hit
from dynshape.bench_report import VARIANCE
from dynshape.control import Controller, stiff_gains
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import comparison_plan
from dynshape.trajectory import QuinticTrajectory


def _times_ms(run, repeats: int) -> tuple[float, float]:
    """(median, best) thread-CPU time [ms] of ``run`` after one warm call."""
    run()
    times = []
    for _ in range(repeats):
        start = time.thread_time()
        run()
        times.append(time.thread_time() - start)
    return 1e3 * statistics.median(times), 1e3 * min(times)


def _numbers(pred) -> dict[str, object]:
    keys = ("hit_probability", "success_probability", "lateral_offset_mean", "lateral_offset_std",
            "timing_mean", "timing_std", "ball_direction_mean", "ball_direction_std", "no_crossing")
    out = {k: float(getattr(pred, k)) for k in keys}
    out["task_covariance_at_hit"] = np.asarray(pred.task_covariance_at_hit).ravel().tolist()
    out["node_hit_probability"] = np.asarray(pred.node_hit_probability).ravel().tolist()
    out["state_covariance_last"] = np.asarray(pred.errors.state_covariance[-1]).ravel().tolist()
    out["flags"] = list(pred.flags)
    return out


def _cases(ur5):
    """(name, thunk) of the predictions compared and timed."""
    arm = ds.reference_arm()
    shaped = ds.plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY)
    geo = shaped.bat(arm)
    noise = GaussianWhiteNoise.isotropic(VARIANCE, arm.n, period=paper.NOISE_PERIOD)
    kp, kd = stiff_gains(arm)
    pd = Controller.pd(kp, kd, gain_scale=0.01)
    spread = ds.ModelUncertainty(mass=0.05, friction=0.02)
    cases = {"reference_shaped_hit": lambda: predict_hit(arm, shaped, geo, noise),
             "reference_closed_loop": lambda: predict_hit(arm, shaped, geo, noise, controller=pd),
             "reference_model_error": lambda: predict_hit(arm, shaped, geo, noise, model_error=spread)}
    for name in ("baseline", "hit-config-only"):
        plan = comparison_plan(arm, name, shaped)
        cases[f"reference_{name}_hit"] = (lambda p=plan: predict_hit(arm, p, p.bat(arm), noise))
    if ur5 is not None:
        swing = QuinticTrajectory.from_boundary(np.zeros(ur5.n), np.full(ur5.n, 0.5), 0.4)
        nominal = sample_motion(ur5, swing)
        ur5_noise = GaussianWhiteNoise.isotropic(VARIANCE, ur5.n, period=paper.NOISE_PERIOD)
        ur5_plan = ds.plan_hit(ur5, *bench_timing.ur5_request(ur5))
        ur5_geo = ur5_plan.bat(ur5)
        cases["ur5_errors"] = lambda: predict_errors(ur5, nominal, ur5_noise)
        cases["ur5_model_error_errors"] = lambda: predict_errors(ur5, nominal, ur5_noise,
                                                                 model_error=ds.ModelUncertainty(mass=0.05))
        cases["ur5_hit"] = lambda: predict_hit(ur5, ur5_plan, ur5_geo, ur5_noise)
    return cases


def _worst(now: object, old: object) -> float:
    """The relative change of a number, of an array (its largest change over its largest entry) or
    of the flags (0 or inf)."""
    if isinstance(now, list) and (not now or isinstance(now[0], str)):
        return 0.0 if now == old else float("inf")
    a, b = np.asarray(now, dtype=float), np.asarray(old, dtype=float)
    if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
        return float("inf")
    ok = ~np.isnan(a)
    if not ok.any():
        return 0.0
    return float(np.max(np.abs(a[ok] - b[ok])) / max(np.max(np.abs(b[ok])), 1e-300))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--json", metavar="PATH")
    parser.add_argument("--against", metavar="PATH")
    parser.add_argument("--only", nargs="*", help="time only these cases")
    args = parser.parse_args()
    cases = _cases(bench_timing.ur5_arm())
    out: dict[str, dict] = {"ms": {}, "best_ms": {}, "numbers": {}}
    for name, run in cases.items():
        result = run()
        if hasattr(result, "hit_probability"):
            out["numbers"][name] = _numbers(result)
        else:
            out["numbers"][name] = {"state_covariance": np.asarray(result.state_covariance).ravel().tolist(),
                                    "task_covariance": np.asarray(result.task_covariance).ravel().tolist()}
        if not args.only or name in args.only:
            reps = args.repeats if "ur5" not in name else max(3, args.repeats // 3)
            median, best = _times_ms(run, reps)
            out["ms"][name], out["best_ms"][name] = round(median, 3), round(best, 3)
    print(json.dumps({"ms": out["ms"], "best_ms": out["best_ms"], "load": round(os.getloadavg()[0], 2)}))
    if args.against:
        with open(args.against) as fh:
            before = json.load(fh)
        for name, row in out["numbers"].items():
            worst = max(_worst(v, before["numbers"][name][k]) for k, v in row.items())
            print(f"  {name}: largest relative change {worst:.3g}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh)


if __name__ == "__main__":
    main()
