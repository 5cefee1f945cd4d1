"""The UR5's predictions on the general-chain path: time and numbers, for comparing two checkouts.

Run it once per checkout, alternating (``PYTHONPATH=<checkout>/src python3 benchmarks/predict_chain.py
--out a.json``, then the other, several times), and compare the medians; ``--against b.json`` also prints
the largest relative change of each predicted number against the other run's.

What it times (best of ``--repeats`` in one process, after a warm-up call; wall and CPU time):
``predict_hit`` of the UR5's shaped plan (``dynshape bench``'s ``predict_seconds.ur5_hit``) and
``predict_errors`` of a 0.4 s UR5 swing (``predict_seconds.ur5_errors``).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from dynshape import paper
from dynshape.analysis import predict_errors, predict_hit
from dynshape.bench_report import VARIANCE as _VARIANCE
from dynshape.bench_timing import ur5_arm as _ur5_arm
from dynshape.bench_timing import ur5_request as _ur5_request
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import plan_hit
from dynshape.trajectory import QuinticTrajectory


def _best(fn, repeats: int, clock=time.perf_counter) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--out", default=None, help="write the times and numbers here (JSON)")
    ap.add_argument("--against", default=None, help="another run's JSON: print the largest relative changes")
    args = ap.parse_args()
    ur5 = _ur5_arm()
    noise = GaussianWhiteNoise.isotropic(_VARIANCE, ur5.n, period=paper.NOISE_PERIOD)
    plan = plan_hit(ur5, *_ur5_request(ur5))
    geo = plan.bat(ur5)
    swing = QuinticTrajectory.from_boundary(np.zeros(ur5.n), np.full(ur5.n, 0.5), 0.4)
    nominal = sample_motion(ur5, swing)
    hit = predict_hit(ur5, plan, geo, noise)
    err = predict_errors(ur5, nominal, noise)
    numbers = {
        "hit_probability": hit.hit_probability, "success_probability": hit.success_probability,
        "lateral_offset_mean": hit.lateral_offset_mean, "lateral_offset_std": hit.lateral_offset_std,
        "side_offset_std": hit.side_offset_std, "timing_mean": hit.timing_mean, "timing_std": hit.timing_std,
        "ball_direction_mean": hit.ball_direction_mean,
        "node_pass_time": np.nan_to_num(hit.node_pass_time).tolist(),
        "hit_state_covariance": hit.errors.state_covariance[plan.hit_index].ravel().tolist(),
        "errors_task_covariance": err.task_covariance[-1].ravel().tolist(),
        "errors_state_covariance": err.state_covariance[-1].ravel().tolist(),
    }
    out = {"ur5_hit": _best(lambda: predict_hit(ur5, plan, geo, noise), args.repeats),
           "ur5_errors": _best(lambda: predict_errors(ur5, nominal, noise), args.repeats),
           "load": os.getloadavg()[0], "numbers": numbers}
    # the process's CPU time too: on a shared, loaded host the wall time mostly measures the others
    cpu = time.process_time
    out["ur5_hit_cpu"] = _best(lambda: predict_hit(ur5, plan, geo, noise), args.repeats, cpu)
    out["ur5_errors_cpu"] = _best(lambda: predict_errors(ur5, nominal, noise), args.repeats, cpu)
    print(f"ur5_hit {1e3 * out['ur5_hit']:.2f} ms  ur5_errors {1e3 * out['ur5_errors']:.2f} ms  "
          f"(CPU {1e3 * out['ur5_hit_cpu']:.2f}, {1e3 * out['ur5_errors_cpu']:.2f} ms)  "
          f"load {out['load']:.2f}")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out, fh)
    if args.against:
        with open(args.against) as fh:
            other = json.load(fh)["numbers"]
        for key, value in numbers.items():
            a, b = np.asarray(value, dtype=float), np.asarray(other[key], dtype=float)
            scale = max(float(np.max(np.abs(b))), 1e-300)
            print(f"  {key}: max relative change {float(np.max(np.abs(a - b))) / scale:.2e}")


if __name__ == "__main__":
    main()
