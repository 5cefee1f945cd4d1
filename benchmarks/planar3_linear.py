"""The unrolled 3-joint linearised RK4 step against the generic planar loops.

Run: ``python3 benchmarks/planar3_linear.py``.

Both roll the noise-free RK4 step with its Jacobians F, G along the reference arm's Fig. 3 swing
(:func:`dynshape.analysis._planar_linear.linearise_planar`, the covariance's fast path): the generic
loops for any planar chain, and the unrolled step of :mod:`dynshape.analysis._planar3_linear`, which is
kept only because this shows that it pays. It also checks that both give the same numbers. Process
CPU time, the best of 20, per RK4 step.
"""

from __future__ import annotations

import time

import numpy as np

import dynshape as ds
from dynshape.analysis._planar_linear import linearise_planar, scratch
from dynshape.dynamics.planar import planar_chain
from dynshape.motion import sample_motion
from dynshape.planning.comparison import fig3_trajectory


def main() -> None:
    arm = ds.reference_arm()
    nominal = sample_motion(arm, fig3_trajectory())
    chain = planar_chain(arm)
    hold = np.ascontiguousarray(nominal.tau_hold[:-1])
    steps = hold.shape[0]
    x0 = np.concatenate([nominal.q[0], nominal.qd[0]])
    best, outs = {}, {}
    for name, unroll in (("generic planar loops", False), ("unrolled 3-joint step", True)):
        pair = scratch(3, unroll)
        x, F, G = np.empty((steps + 1, 6)), np.empty((steps, 6, 6)), np.empty((steps, 6, 3))

        def run(x=x, F=F, G=G, pair=pair) -> None:
            linearise_planar(chain.table, chain.gravity, x0, hold, 1e-3, 1, x, F, G, *pair)

        run()  # compile
        times = []
        for _ in range(20):
            start = time.process_time()
            run()
            times.append(time.process_time() - start)
        best[name], outs[name] = min(times), (x, F, G)
        print(f"{name:<22} {best[name] / steps * 1e6:7.2f} us per step ({steps} steps)")
    same = all(np.array_equal(a, b) for a, b in zip(*outs.values()))
    print(f"unrolled / generic: {best['generic planar loops'] / best['unrolled 3-joint step']:.1f}x, "
          f"same numbers: {same}")


if __name__ == "__main__":
    main()
