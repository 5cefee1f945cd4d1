"""The reference arm's Monte Carlo kernel in parts: ``python3 benchmarks/mc_reference.py [--trials N]``.

The configuration of ``dynshape bench``'s ``mc_fast`` (the Fig. 3 swing, RK4 at 1 ms, the paper's
16 N^2 m^2 noise every 0.1 ms, one thread, q, qd and the task point into reused buffers, no torque),
timed in one process, interleaved (one run of each per repeat, each first in turn), in process CPU
ns per trial-step (median of the repeats):

- ``lean``: ``NumbaEngine.rollout_sampled`` (what ``mc_fast`` times);
- ``kernel``: the compiled ``rollout_chunk`` alone on the arguments that call passes (captured once);
- ``kernel_no_noise``: the same with no draw (the noise table (0, n): zero noise), so that
  ``kernel - kernel_no_noise`` is the noise draw's cost inside the kernel;
- ``noise``: the draws alone (:func:`~dynshape.simulation._rng.fill_lanes`, three per trial-step);
- ``mujoco``: ``mujoco.rollout`` RK4 through ``MujocoEngine`` (the anchor of the bench's ratio).

Prints one JSON object, with the load average before and after. Issue 27, second round (this 2-core
AMD EPYC, Zen 5 with AVX-512, load 3.5-4.3, two alternations): main 18d235f kernel 66.9 / 66.7, lean
68.5 / 69.9 ns; with the flush's check in its own pass and the draws lane by lane 61.3 / 59.5 and
65.3 / 64.8 ns (the same numbers bit for bit). Alternate checkouts to compare them::

    for i in 1 2 3; do for src in /work/main/src /work/wt-ref/src; do
        PYTHONPATH=$src python3 benchmarks/mc_reference.py; done; done
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import arms
import dynshape
from dynshape import paper
from dynshape.dynamics.lane_math import LANES
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation import Rollout
from dynshape.simulation import _rollout as ro
from dynshape.simulation._rng import fill_lanes, seed_lane
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine


@njit(nogil=True)
def _noise(words, blocks, steps, scale):
    n = scale.size
    st, one = np.empty((4, LANES), dtype=np.uint64), np.empty(4, dtype=np.uint64)
    pool, ent = np.empty(4, dtype=np.uint64), np.empty(words.size + 6, dtype=np.uint64)
    out, acc = np.empty((n, LANES)), 0.0
    for b in range(blocks):
        for ln in range(LANES):
            seed_lane(words, b * LANES + ln, one, pool, ent)
            st[:, ln] = one
        for _ in range(steps):
            fill_lanes(st, scale, out, LANES)
            acc += out[0, 0]
    return acc


def _captured(call) -> list[tuple[object, ...]]:
    """The arguments of every call of the compiled kernel that ``call`` makes (one per chunk)."""
    seen: list[tuple[object, ...]] = []
    kernel = ro.rollout_chunk

    def spy(*args):
        seen.append(args)
        return kernel(*args)

    ro.rollout_chunk = spy
    try:
        call()
    finally:
        ro.rollout_chunk = kernel
    return seen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    arm = arms.reference()
    nominal = sample_motion(arm, fig3_trajectory())
    noise = GaussianWhiteNoise.isotropic(16.0, arm.n, period=paper.NOISE_PERIOD)
    trials, steps = args.trials, nominal.n_steps
    eng = NumbaEngine(arm)
    out = Rollout.empty(trials, nominal.t.shape[0], eng.plant_steps(nominal), arm.n, arm.m, torque=False)

    def lean() -> None:
        eng.rollout_sampled(nominal, noise, seed=0, trials=trials, out=out, record_torque=False)

    calls = _captured(lean)
    quiet = [list(c) for c in calls]
    for c in quiet:
        c[18] = np.zeros((0, arm.n))  # scale: nothing drawn
    words, scale = calls[0][16], np.ascontiguousarray(calls[0][18][0])

    def kernel(chunks) -> None:
        for c in chunks:
            ro.rollout_chunk(*c)

    w = noise.sample_trials(0, steps, 1e-3, trials=300)
    mujoco = MujocoEngine(arm, integrator="rk4", threads=1)
    runs = {
        "lean": (lean, trials),
        "kernel": (lambda: kernel(calls), trials),
        "kernel_no_noise": (lambda: kernel(quiet), trials),
        "noise": (lambda: _noise(words, trials // LANES, steps, scale), trials // LANES * LANES),
        "mujoco": (lambda: mujoco.rollout(nominal, w), 300),
    }
    res: dict[str, object] = {"src": str(Path(dynshape.__file__).parents[1]), "load_before": os.getloadavg()}
    for run, _ in runs.values():
        run()
    cpu: dict[str, list[float]] = {k: [] for k in runs}
    wall: dict[str, list[float]] = {k: [] for k in runs}
    names = list(runs)
    for r in range(args.repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            run, count = runs[name]
            t0, c0 = time.perf_counter(), time.process_time()
            run()
            t1, c1 = time.perf_counter(), time.process_time()
            cpu[name].append((c1 - c0) / (count * steps) * 1e9)
            wall[name].append((t1 - t0) / (count * steps) * 1e9)
    for k in runs:
        res[f"{k}_cpu_ns"] = round(float(np.median(cpu[k])), 2)
    res["ratio_lean_vs_mujoco_cpu"] = float(np.median(cpu["mujoco"]) / np.median(cpu["lean"]))
    res["ratio_lean_vs_mujoco_wall"] = float(np.median(wall["mujoco"]) / np.median(wall["lean"]))
    res["load_after"] = os.getloadavg()
    print(json.dumps(res))


if __name__ == "__main__":
    main()
