"""The reference arm's linearised RK4 steps: two passes (nominal, then the Jacobians vectorised across
steps) against the step-by-step kernel, alternated in one process.

Run: ``python3 benchmarks/planar_linear_split.py [--repeats N]``.

Both produce x, F and G of :func:`dynshape.analysis._planar_linear.linearise_planar` along the
reference arm's Fig. 3 swing: :func:`~dynshape.analysis._planar3_split.linearise3_stepwise` (one
:func:`~dynshape.analysis._planar3_linear.step3` after the other, the kernel before the split) and
:func:`~dynshape.analysis._planar3_split.linearise3` (what ``linearise_planar`` runs for a 3-joint
chain); and the value-only rollout (``rollout_planar``) by step3 without Jacobians and by
:func:`~dynshape.analysis._planar3_split.roll3`. Thread CPU time per RK4 step,
medians of alternated runs; it checks that the two give the same bits.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numba import njit

import dynshape as ds
from dynshape.analysis._planar3_linear import scratch3, step3
from dynshape.analysis._planar3_split import linearise3, linearise3_stepwise
from dynshape.analysis._planar_linear import rollout_planar, scratch
from dynshape.dynamics.planar import planar_chain
from dynshape.motion import sample_motion
from dynshape.planning.comparison import fig3_trajectory


@njit(cache=True, nogil=True)
def _rollout_stepwise(P, g, x0, hold, h, out, S3):
    """The value-only rollout as before: step3 with empty Jacobians."""
    none2 = np.empty((0, 0))
    q, v = x0[:3].copy(), x0[3:].copy()
    for s in range(hold.shape[0] - 1):
        step3(P, g, q, v, hold[s], h, none2, none2, S3)
        out[s + 1, :3] = q
        out[s + 1, 3:] = v


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60)
    args = parser.parse_args()
    arm = ds.reference_arm()
    nominal = sample_motion(arm, fig3_trajectory())
    chain = planar_chain(arm)
    P, g, h = chain.table, chain.gravity, nominal.control_period
    hold = np.ascontiguousarray(nominal.tau_hold, dtype=float)
    S = nominal.n_steps
    x0 = np.concatenate([nominal.q[0], nominal.qd[0]])
    outs = {k: (np.empty((S + 1, 6)), np.empty((S, 6, 6)), np.empty((S, 6, 3))) for k in ("step", "split")}
    S3 = scratch3()
    roll, roll0 = np.empty((S + 1, 6)), np.empty((S + 1, 6))
    runs = {
        "stepwise (step3)": lambda: linearise3_stepwise(P, g, x0, hold, h, 1, *outs["step"], S3),
        "two passes (linearise3)": lambda: linearise3(P, g, x0, hold, h, 1, *outs["split"]),
        "rollout (step3)": lambda: _rollout_stepwise(P, g, x0, hold, h, roll0, S3),
        "rollout (roll3)": lambda: rollout_planar(P, g, x0, hold, h, 1, 0, S, roll, *scratch(3)),
    }
    for run in runs.values():
        run()  # compile
    same = all(np.array_equal(a.view(np.int64), b.view(np.int64))
               for a, b in zip(outs["step"], outs["split"]))
    times = {k: [] for k in runs}
    for _ in range(args.repeats):
        for k, run in runs.items():
            start = time.thread_time()
            run()
            times[k].append(time.thread_time() - start)
    print(f"reference arm, Fig. 3 swing, {S} RK4 steps; load {os.getloadavg()[0]:.1f}")
    for k, t in times.items():
        print(f"{k:<24} median {np.median(t) / S * 1e6:6.3f} us per step, best {np.min(t) / S * 1e6:6.3f}")
    same_roll = np.array_equal(roll[1:].view(np.int64), roll0[1:].view(np.int64))
    roll_ratio = np.median(times["rollout (step3)"]) / np.median(times["rollout (roll3)"])
    print(f"rollout step3 / roll3: {roll_ratio:.2f}x, same bits: {same_roll}")
    ratio = np.median(times["stepwise (step3)"]) / np.median(times["two passes (linearise3)"])
    print(f"stepwise / two passes: {ratio:.2f}x, same bits: {same}")


if __name__ == "__main__":
    main()
