"""Thread-CPU time of the task planner's hit predictions (its inner loop, issue 27) and of the
reference ``predict_hit``, and every predicted number of those calls, to compare two versions.

Run: ``PYTHONPATH=src python3 benchmarks/predict_task_calls.py [--repeats 5] [--calls calls.pkl]
[--json out.npz] [--against before.npz]``. The calls are those of one ``plan_task`` of the bench's
held task (``dynshape bench``'s ``plan_seconds_task``: the reference arm, start and hit time fixed,
heavy white noise), recorded once (``--calls``: saved there, or read if it exists: the same calls
for two versions of the code; a version's own plans may differ). Prints the best and the median
thread-CPU time of replaying them all, per call, and of the reference shaped plan's ``predict_hit``;
alternate two versions (``PYTHONPATH=/other/src``) on a loaded machine. With ``--against``, the
largest relative change of every predicted number over all calls (an array's over its largest entry).
``--compare OTHER_SRC [--pairs 3]`` does the alternating itself: it runs this script in fresh processes,
this checkout's ``src`` then ``OTHER_SRC`` (each with ``--calls``, which it needs), ``--pairs`` times, and
prints each run's medians and their medians (thread CPU; the load average before and after).
"""

from __future__ import annotations

import argparse
import os
import pickle
import re
import statistics
import subprocess
import sys
import time

import numpy as np

import dynshape.planning.task_planner as task_planner
from dynshape import paper
from dynshape.analysis import predict_hit, predict_hit_from_nominal
from dynshape.bench_report import ROBUST_PERIOD, VARIANCE
from dynshape.errors import InfeasibleError, SimulationError
from dynshape.model import reference_arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import plan_hit, plan_task
from dynshape.task import HitTask

_FIELDS = ("hit_probability", "success_probability", "lateral_offset_mean", "lateral_offset_std",
           "timing_mean", "timing_std", "ball_direction_mean", "ball_direction_std", "no_crossing",
           "noise_direction_vs_umax", "node_offset", "node_hit_probability", "node_pass_time",
           "task_covariance_at_hit")
_ERRORS = ("state_covariance", "task_covariance", "noise_direction", "u_max", "angle_to_u_max", "std_along",
           "std_across")


def _record(arm, shaped) -> list:
    """The (args, kwargs) of every prediction of one task plan."""
    task = HitTask.for_arm(arm, paper.TARGET, paper.HIT_VELOCITY, start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    heavy = GaussianWhiteNoise.isotropic(VARIANCE, arm.n, period=ROBUST_PERIOD)
    calls = []
    own = task_planner.predict_hit_from_nominal

    def record(*args, **kwargs):
        calls.append((args, kwargs))
        return own(*args, **kwargs)

    task_planner.predict_hit_from_nominal = record
    try:
        plan_task(arm, task, heavy, paper=shaped)
    finally:
        task_planner.predict_hit_from_nominal = own
    return calls


def _replay(calls: list) -> list:
    out = []
    for args, kwargs in calls:
        try:
            out.append(predict_hit_from_nominal(*args, **kwargs))
        except (InfeasibleError, SimulationError):
            out.append(None)
    return out


def _numbers(pred) -> dict[str, np.ndarray]:
    if pred is None:
        return {}
    out = {name: np.asarray(getattr(pred, name), dtype=float) for name in _FIELDS}
    return out | {f"errors.{name}": np.asarray(getattr(pred.errors, name), dtype=float) for name in _ERRORS}


def _change(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape != b.shape or not np.array_equal(np.isfinite(a), np.isfinite(b)):
        return float("inf")
    fa = np.isfinite(a)
    if not fa.any():
        return 0.0
    return float(np.max(np.abs(a[fa] - b[fa])) / max(np.max(np.abs(b[fa])), 1e-300))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--calls", default=None, help="pickle of the recorded calls (written if absent)")
    parser.add_argument("--json", default=None, help="write every predicted number here (.npz)")
    parser.add_argument("--against", default=None, help="an earlier --json file to compare with")
    parser.add_argument("--compare", default=None, help="another checkout's src folder: alternate with it")
    parser.add_argument("--pairs", type=int, default=3, help="with --compare: runs of each version")
    args = parser.parse_args()
    if args.compare:
        _compare(args)
        return
    arm = reference_arm()
    shaped = plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY)
    if args.calls and os.path.exists(args.calls):
        with open(args.calls, "rb") as f:
            calls = pickle.load(f)
    else:
        calls = _record(arm, shaped)
        if args.calls:
            with open(args.calls, "wb") as f:
                pickle.dump(calls, f)
    geo = shaped.bat(arm)
    noise = GaussianWhiteNoise.isotropic(VARIANCE, arm.n, period=paper.NOISE_PERIOD)
    preds = _replay(calls)
    predict_hit(arm, shaped, geo, noise)
    task_times, ref_times = [], []
    for _ in range(args.repeats):
        start = time.thread_time()
        _replay(calls)
        task_times.append(time.thread_time() - start)
        for _ in range(10):
            start = time.thread_time()
            predict_hit(arm, shaped, geo, noise)
            ref_times.append(time.thread_time() - start)
    per = [1e3 * t / len(calls) for t in task_times]
    print(f"task planner's {len(calls)} predictions: best {min(per):.3f} median {statistics.median(per):.3f} "
          f"ms per call; reference predict_hit: best {1e3 * min(ref_times):.3f} median "
          f"{1e3 * statistics.median(ref_times):.3f} ms")
    numbers = {f"{i}:{k}": v for i, p in enumerate(preds) for k, v in _numbers(p).items()}
    numbers |= {f"ref:{k}": v for k, v in _numbers(predict_hit(arm, shaped, geo, noise)).items()}
    if args.json:
        np.savez(args.json, **numbers)
    if args.against:
        before = np.load(args.against)
        worst: dict[str, float] = {}
        for key, value in numbers.items():
            field = ("ref:" if key.startswith("ref:") else "task:") + key.split(":", 1)[1]
            change = _change(value, before[key]) if key in before else float("inf")
            worst[field] = max(worst.get(field, 0.0), change)
        for field, change in sorted(worst.items()):
            print(f"  {field:40s} {change:.3g}")


def _compare(args: argparse.Namespace) -> None:
    """Alternate this checkout's src and ``args.compare`` in fresh processes (module docs)."""
    if not args.calls:
        raise SystemExit("--compare needs --calls (the same recorded calls for both versions)")
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    found = {here: [], args.compare: []}
    print(f"load before {os.getloadavg()[0]:.2f}")
    for _ in range(args.pairs):
        for src in (here, args.compare):
            env = dict(os.environ, PYTHONPATH=src)
            cmd = [sys.executable, os.path.abspath(__file__), "--repeats", str(args.repeats),
                   "--calls", args.calls]
            run = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
            line = run.stdout.splitlines()[0]
            task, ref = (float(x) for x in re.findall(r"median ([0-9.]+)", line))
            found[src].append((task, ref))
            print(f"  {src}: task {task:.3f} ms per call, reference predict_hit {ref:.3f} ms")
    for src, runs in found.items():
        print(f"{src}: medians task {statistics.median(r[0] for r in runs):.3f}, reference "
              f"{statistics.median(r[1] for r in runs):.3f} ms")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
