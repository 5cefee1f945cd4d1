"""The Monte Carlo at its limit, before and after: ``python3 benchmarks/mc_limit.py [--trials N]``.

Times, in one process and interleaved (one run of each per repeat, each first in turn), the compiled
engine's ``rollout_sampled`` on the reference arm (Fig. 3 swing) and the UR5 (0.3 s swing), as
``dynshape bench`` sets them up (RK4 at 1 ms, the paper's 16 N^2 m^2 noise every 0.1 ms):

- ``fresh``: the plain call (fresh arrays, the torque recorded: what ``mc_fast`` measured before
  issue 27);
- ``lean``: into buffers reused across calls, no torque record (``out=``, ``record_torque=False``:
  ``mc_fast`` since issue 27), on 1 and 2 threads;
- ``mujoco``: ``mujoco.rollout`` RK4 through ``MujocoEngine`` (1 thread), the anchor.

An older checkout without ``out=`` runs ``lean`` as ``fresh``. Prints one JSON object: median
trial-steps per second (wall) and ns per trial-step (process CPU time), the ratios, and the load
average before and after. Alternate checkouts to compare them::

    for i in 1 2 3; do for src in /work/main/src /work/wt-mc/src; do
        PYTHONPATH=$src python3 benchmarks/mc_limit.py; done; done
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import arms
import dynshape
from dynshape import paper
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.trajectory import QuinticTrajectory


def _runs(arm, nominal, noise, trials: int, mujoco_trials: int) -> dict[str, tuple[object, int]]:
    one, two = NumbaEngine(arm), NumbaEngine(arm, threads=2)
    lean1 = lean2 = {}
    try:
        from dynshape.simulation import Rollout

        def lean() -> dict[str, object]:
            return {"out": Rollout.empty(trials, nominal.t.shape[0], one.plant_steps(nominal), arm.n, arm.m,
                                         torque=False), "record_torque": False}

        lean1, lean2 = lean(), lean()
        one.rollout_sampled(nominal, noise, seed=0, trials=trials, **lean1)
    except (AttributeError, TypeError):  # a checkout before issue 27
        lean1 = lean2 = {}
    w = noise.sample_trials(0, one.plant_steps(nominal), 1e-3, trials=mujoco_trials)
    mujoco = MujocoEngine(arm, integrator="rk4", threads=1)
    return {
        "fresh": (lambda: one.rollout_sampled(nominal, noise, seed=0, trials=trials), trials),
        "lean": (lambda: one.rollout_sampled(nominal, noise, seed=0, trials=trials, **lean1), trials),
        "lean_2threads": (lambda: two.rollout_sampled(nominal, noise, seed=0, trials=trials, **lean2),
                          trials),
        "mujoco": (lambda: mujoco.rollout(nominal, w), mujoco_trials),
    }


def _case(arm, trials: int, mujoco_trials: int, repeats: int) -> dict[str, object]:
    if arm.n == 3:
        nominal = sample_motion(arm, fig3_trajectory())
    else:
        q0 = np.linspace(0.2, -0.4, arm.n)
        nominal = sample_motion(arm, QuinticTrajectory.from_boundary(q0, q0 + 0.6, 0.3))
    noise = GaussianWhiteNoise.isotropic(16.0, arm.n, period=paper.NOISE_PERIOD)
    runs = _runs(arm, nominal, noise, trials, mujoco_trials)
    steps = nominal.n_steps
    wall: dict[str, list[float]] = {k: [] for k in runs}
    cpu: dict[str, list[float]] = {k: [] for k in runs}
    for run, _ in runs.values():
        run()  # warm-up
    names = list(runs)
    for r in range(repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            run, count = runs[name]
            t0, c0 = time.perf_counter(), time.process_time()
            run()
            t1, c1 = time.perf_counter(), time.process_time()
            wall[name].append(count * steps / (t1 - t0))
            cpu[name].append((c1 - c0) / (count * steps) * 1e9)
    med = {k: float(np.median(v)) for k, v in wall.items()}
    out: dict[str, object] = {f"{k}_per_s": v for k, v in med.items()}
    out.update({f"{k}_cpu_ns": float(np.median(v)) for k, v in cpu.items()})
    out["ratio_fresh_vs_mujoco"] = med["fresh"] / med["mujoco"]
    out["ratio_lean_vs_mujoco"] = med["lean"] / med["mujoco"]
    out["scaling_2threads"] = med["lean_2threads"] / med["lean"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-ur5", action="store_true")
    args = parser.parse_args()
    res: dict[str, object] = {"src": str(Path(dynshape.__file__).parents[1]), "load_before": os.getloadavg()}
    res["reference"] = _case(arms.reference(), args.trials, 300, args.repeats)
    if not args.no_ur5:
        res["ur5"] = _case(arms.ur5(), args.trials // 2, 150, args.repeats)
    res["load_after"] = os.getloadavg()
    print(json.dumps(res))


if __name__ == "__main__":
    main()
