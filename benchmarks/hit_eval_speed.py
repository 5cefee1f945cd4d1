"""How long the hit evaluator takes on a Monte Carlo ensemble: ``python3 benchmarks/hit_eval_speed.py``.

Cases: the reference arm's paper plan (``plan_hit(arm, (0.1, 0.45), (2.0, 0.0))``), its coasting swing
under sigma^2 = 16 N^2 m^2 held 1 ms (``--trials``, default 2000; 511 samples), and the UR5's 0.3 s
paddle swing of the tests under the same noise on every joint (``--ur5-trials``, default 500; 331
samples). For each it times, in one run (process CPU time, the median of ``--repeat``):

- the Monte Carlo itself (the anchor: how busy the machine was);
- ``ensemble_outcome`` (what every Monte Carlo section of ``dynshape reproduce`` calls);
- unless ``--outcome-only``: the NumPy evaluator this replaced (``tests/hits_reference.py``: NumPy
  bat frames and the vectorised evaluator), ``bat_frames`` alone, and the kernel given the frames
  (``evaluate_hits``).

``--outcome-only`` needs nothing but ``ensemble_outcome``, so the same command times another checkout
(``PYTHONPATH=/path/to/other/src``); alternate the two to compare them on a shared machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import dynshape as ds
from dynshape.experiments.experiment import ensemble_outcome

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(TESTS))

from arms import ur5  # noqa: E402


def _cpu(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return statistics.median(times)


def cases(trials: int, ur5_trials: int) -> list[tuple[str, ds.Arm, object, Callable[[], object]]]:
    from dynshape.analysis.bat import bat_and_ball
    from dynshape.motion import coast_after, sample_motion

    arm = ds.reference_arm()
    plan = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    noise = ds.GaussianWhiteNoise([16.0] * 3, period=1e-3)
    out = [("reference arm", arm, plan.bat(arm),
            lambda: ds.monte_carlo(arm, plan.coasting(), noise, trials=trials, seed=0, progress=False))]
    if ur5_trials:
        a5 = ur5()
        q_hit, v = np.array([0.3, -1.2, 1.5, -1.6, -1.57, 0.4]), np.array([0.0, 2.0, 0.0])
        qd_hit = np.linalg.pinv(a5.jacobian(q_hit)) @ v
        swing = ds.QuinticTrajectory.from_boundary(q_hit - 0.12 * qd_hit, q_hit, 0.3, qdf=qd_hit)
        nominal = coast_after(sample_motion(a5, swing), window=0.03)
        noise5 = ds.GaussianWhiteNoise([16.0] * 6, period=1e-3)
        out.append(("UR5 paddle", a5, bat_and_ball(a5, q_hit, v, target=a5.position(q_hit)),
                    lambda: ds.monte_carlo(a5, nominal, noise5, trials=ur5_trials, seed=1, progress=False)))
    return out


def _case(name: str, arm: ds.Arm, geo, run: Callable[[], object], args: argparse.Namespace) -> str:
    ens = run()  # the first calls compile (or load) the kernels
    ensemble_outcome(arm, geo, ens)
    mc = _cpu(run, 1)
    outcome = _cpu(lambda: ensemble_outcome(arm, geo, ens), args.repeat)
    line = (f"{name}: {ens.q.shape[0]} trials x {ens.q.shape[1]} samples; Monte Carlo {mc:.3f} s, "
            f"ensemble_outcome {1e3 * outcome:.1f} ms")
    if args.outcome_only:
        return line
    import hits_reference as reference
    from dynshape.analysis.bat import bat_frames
    from dynshape.analysis.hitting import evaluate_hits

    def numpy_path() -> object:
        normal, face = reference.numpy_frames(arm, geo, ens.q)
        return reference.evaluate_hits(ens.t, ens.position, normal, face, geo)

    normal, face = bat_frames(arm, geo, ens.q)
    slow = _cpu(numpy_path, max(1, args.repeat // 2))
    frames = _cpu(lambda: bat_frames(arm, geo, ens.q), args.repeat)
    kernel = _cpu(lambda: evaluate_hits(ens.t, ens.position, normal, face, geo), args.repeat)
    return line + (f"; NumPy reference {1e3 * slow:.0f} ms (x{slow / outcome:.0f}); bat_frames "
                   f"{1e3 * frames:.1f} ms, evaluate_hits given them {1e3 * kernel:.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--ur5-trials", type=int, default=500)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--outcome-only", action="store_true")
    args = parser.parse_args()
    for name, arm, geo, run in cases(args.trials, args.ur5_trials):
        print(_case(name, arm, geo, run, args), flush=True)


if __name__ == "__main__":
    main()
