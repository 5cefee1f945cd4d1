"""The unrolled planar 3-joint RK4 step against the two steps it could be replaced by.

Same lanes, same state, same step of the reference arm: the specialised kernel
(`dynshape.simulation._planar3_rk4`) is kept only because this shows that it pays, against the general
serial chain's lane step (`dynshape.simulation._chain_rk4`, what the reference arm would take without
it) and against the generic planar lane step the library once had (its reference copy,
tests/planar_lanes_reference.py). Process CPU time, the best of five, in trial-steps per second.
Run: ``python3 benchmarks/planar3_step.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import dynshape as ds
from dynshape.dynamics.chain_lanes import chain_scratch
from dynshape.dynamics.lane_math import LANES
from dynshape.simulation._chain_rk4 import rk4_chain
from dynshape.simulation._planar3_rk4 import step_planar3
from dynshape.simulation._slots import slot_rows
from dynshape.simulation.numba_engine import NumbaEngine
from planar_lanes_reference import rk4_planar

STEPS = 20_000


def main() -> None:
    arm = ds.reference_arm()
    eng = NumbaEngine(arm)
    general = NumbaEngine(arm, path="general")
    P = eng._planar_args[0]
    n = 3
    rng = np.random.default_rng(0)
    x, v = rng.uniform(-3, 3, (n, LANES)), rng.uniform(-5, 5, (n, LANES))
    base, brk = rng.normal(0, 1, (n, LANES)), np.zeros(LANES)
    damping, limits, g = np.zeros(n), np.full(n, np.inf), np.zeros(3)
    scratch = (np.empty((11, n, LANES)), np.empty((13, n + 1, LANES)), np.empty((n, n, LANES)))
    S, Mm = chain_scratch(n, np.ascontiguousarray(general.chain.gravity)), np.empty((n, n, LANES))
    rows = slot_rows(n)
    Y = np.zeros((2, rows.size, LANES))  # the unrolled step's lane record (it also records torque, tip)
    Y[0, rows.q:rows.q + n], Y[0, rows.qd:rows.qd + n], Y[0, rows.noise:rows.noise + n] = x, v, base
    big = np.full(n, 1e9)

    def planar(k: int) -> None:
        for _ in range(k):
            rk4_planar(P, g[:2], 1e-4, x, v, base, brk, damping, limits, LANES, *scratch)

    def chain(k: int) -> None:
        for _ in range(k):
            rk4_chain(general._chain_args, 1e-4, x, v, base, brk, damping, limits, LANES, S, Mm)

    def unrolled(k: int) -> None:
        for _ in range(k):
            step_planar3(P, g[:2], 1e-4, Y.reshape(-1), np.zeros(n), damping, limits, -big, big, eng._tip,
                         LANES)

    rates = {}
    for name, step in (("general chain lane step", chain), ("generic planar lane step", planar),
                       ("unrolled 3-joint step", unrolled)):
        step(10)  # compile
        best = min(_time(step) for _ in range(5))
        rates[name] = STEPS * LANES / best
        print(f"{name:<26} {rates[name]:.3e} trial-steps/s  {1e9 / rates[name]:7.1f} ns/trial-step")
    for other in ("general chain lane step", "generic planar lane step"):
        print(f"unrolled / {other}: {rates['unrolled 3-joint step'] / rates[other]:.1f}x")


def _time(step) -> float:
    start = time.process_time()
    step(STEPS)
    return time.process_time() - start


if __name__ == "__main__":
    main()
