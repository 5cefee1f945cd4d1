"""The closed loop's cost in both engines (issue 24): ns per trial and plant step, open loop against feedback.

Each engine runs the same swing open loop and under three controllers, interleaved round by round (the
best of the rounds counts), on one thread, timed in process CPU time, so that the ratios hold on a
loaded machine:

    PYTHONPATH=src python3 benchmarks/closed_loop_engines.py [--rounds 5] [--trials 2048]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from arms import reference, ur5
from dynshape.control import Controller, stiff_gains
from dynshape.motion import coast_after, sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.trajectory import QuinticTrajectory


def cases():
    arm = reference()
    yield "reference", arm, coast_after(sample_motion(arm, fig3_trajectory())), GaussianWhiteNoise([4.0] * 3)
    arm = ur5()
    q0, qf = np.array([0.2, -1.2, 1.0, -0.8, 0.6, 0.3]), np.array([0.9, -0.7, 1.6, -1.4, 1.2, -0.4])
    yield ("ur5", arm, coast_after(sample_motion(arm, QuinticTrajectory.from_boundary(q0, qf, 0.25))),
           GaussianWhiteNoise.isotropic(2.0, 6))


def controllers(arm):
    kp, kd = stiff_gains(arm)
    return {"open loop": None, "PD": Controller.pd(kp, kd, gain_scale=0.1),
            "PD, delay 2, noise, encoder, rate": Controller.pd(
                kp, kd, gain_scale=0.1, delay=2, measurement_std=[1e-3, 1e-2], resolution=1e-4,
                torque_rate=1000.0),
            "computed torque": Controller("computed-torque", [400.0] * arm.n, [40.0] * arm.n)}


def measure(engine, nominal, noise, ctls, trials, rounds):
    best = dict.fromkeys(ctls, np.inf)
    for c in ctls.values():  # warm up (compile)
        engine.rollout_sampled(nominal, noise, seed=0, trials=8, controller=c)
    for _ in range(rounds):
        for name, c in ctls.items():
            t = time.process_time()
            engine.rollout_sampled(nominal, noise, seed=0, trials=trials, controller=c)
            best[name] = min(best[name], time.process_time() - t)
    steps = engine.plant_steps(nominal)
    return {name: 1e9 * v / (trials * steps) for name, v in best.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--trials", type=int, default=2048)
    ap.add_argument("--mujoco-trials", type=int, default=250)
    args = ap.parse_args()
    for name, arm, nominal, noise in cases():
        ctls = controllers(arm)
        for label, engine, trials in (("numba", NumbaEngine(arm, threads=1), args.trials),
                                      ("mujoco", MujocoEngine(arm, threads=1), args.mujoco_trials)):
            ns = measure(engine, nominal, noise, ctls, trials, args.rounds)
            base = ns["open loop"]
            for ctl, v in ns.items():
                print(f"{name:9s} {label:6s} {ctl:34s} {v:10.1f} ns/trial-step  x{v / base:.2f}", flush=True)


if __name__ == "__main__":
    main()
