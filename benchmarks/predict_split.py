"""Thread-CPU medians of the hit prediction and its stages on the reference shaped plan (issue 10).

Run: ``PYTHONPATH=src python3 benchmarks/predict_split.py [--repeats 30] [--robust]``; on a loaded
machine compare two versions by alternating runs (``PYTHONPATH=/other/src`` for the other one).
Prints one JSON line: ``predict_hit`` (the public call), ``predict_hit_steps`` (linearisation
passed in), ``coasting`` (the nominal), ``linearise`` and ``predict_errors`` (covariance), [ms];
with ``--robust`` also the robust planner [s] and its choice.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import dynshape as ds
from dynshape.analysis import predict_hit
from dynshape.analysis.covariance import linearise_steps, predict_errors


def _median_ms(run, repeats: int) -> float:
    run()
    times = []
    for _ in range(repeats):
        start = time.thread_time()
        run()
        times.append(time.thread_time() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--robust", action="store_true")
    args = parser.parse_args()
    arm = ds.reference_arm()
    shaped = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    geo = shaped.bat(arm)
    noise = ds.GaussianWhiteNoise([16.0] * 3, period=1e-4)
    nominal = shaped.coasting()
    steps = linearise_steps(arm, nominal)
    out = {
        "predict_hit": _median_ms(lambda: predict_hit(arm, shaped, geo, noise), args.repeats),
        "predict_hit_steps": _median_ms(lambda: predict_hit(arm, shaped, geo, noise, steps=steps),
                                        args.repeats),
        "coasting": _median_ms(shaped.coasting, args.repeats),
        "linearise": _median_ms(lambda: linearise_steps(arm, nominal), args.repeats),
        "predict_errors": _median_ms(lambda: predict_errors(arm, nominal, noise), args.repeats),
    }
    if args.robust:
        def robust():
            return ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0), objective="robust", noise=noise)
        out["robust_plan_s"] = 1e-3 * _median_ms(robust, 3)
        c = robust().robust
        out["robust_choice"] = [c.duration, c.path_scale, c.null_speed]
    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}))


if __name__ == "__main__":
    main()
