"""The unrolled planar 3-joint RK4 step against the generic lane-vectorised planar step.

Same lanes, same state, same step; the specialised kernel (`dynshape.simulation._planar3_rk4`) is
kept only because this shows that it pays. Run: ``python3 benchmarks/planar3_step.py``.
"""

from __future__ import annotations

import time

import numpy as np

import dynshape as ds
from dynshape.simulation._planar3_rk4 import step_planar3
from dynshape.simulation._rollout import LANES, _rk4
from dynshape.simulation._slots import slot_rows
from dynshape.simulation.numba_engine import NumbaEngine

STEPS = 20_000


def main() -> None:
    eng = NumbaEngine(ds.reference_arm())
    P = eng._planar_args[0]
    n = 3
    rng = np.random.default_rng(0)
    x, v = rng.uniform(-3, 3, (n, LANES)), rng.uniform(-5, 5, (n, LANES))
    base, brk = rng.normal(0, 1, (n, LANES)), np.zeros(LANES)
    damping, limits, g = np.zeros(n), np.full(n, np.inf), np.zeros(3)
    scratch = (np.empty((11, n, LANES)), np.empty((13, n + 1, LANES)), np.empty((n, n, LANES)))
    rows = slot_rows(n)
    Y = np.zeros((2, rows.size, LANES))  # the unrolled step's lane record (it also records torque, tip)
    Y[0, rows.q:rows.q + n], Y[0, rows.qd:rows.qd + n], Y[0, rows.noise:rows.noise + n] = x, v, base
    big = np.full(n, 1e9)

    def generic(k: int) -> None:
        for _ in range(k):
            _rk4(P, g[:2], 1e-4, x, v, base, brk, damping, limits, LANES, *scratch)

    def unrolled(k: int) -> None:
        for _ in range(k):
            step_planar3(P, g[:2], 1e-4, Y.reshape(-1), np.zeros(n), damping, limits, -big, big, eng._tip,
                         LANES)

    rates = {}
    for name, step in (("generic planar lane step", generic), ("unrolled 3-joint step", unrolled)):
        step(10)  # compile
        best = min(_time(step) for _ in range(5))
        rates[name] = STEPS * LANES / best
        print(f"{name:<26} {rates[name]:.3e} trial-steps/s")
    print(f"unrolled / generic: {rates['unrolled 3-joint step'] / rates['generic planar lane step']:.1f}x")


def _time(step) -> float:
    start = time.perf_counter()
    step(STEPS)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
