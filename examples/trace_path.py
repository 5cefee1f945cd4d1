"""Trace a path on the reference arm with u_max along its tangent (issue 25): a 0.3 m line rest to
rest in 0.5 s, by each redundancy resolution, predicted and simulated under the paper's noise.

Run:  python examples/trace_path.py [--trials 1000] [--out trace.npz]
"""

from __future__ import annotations

import argparse

import numpy as np

import dynshape as ds
from dynshape.path import PathRequest
from dynshape.planning.trace import METHODS, trace_path
from dynshape.planning.trace_check import simulate_trace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--out", default=None, help="also save the shaped trace here (.npz)")
    args = parser.parse_args()

    arm = ds.reference_arm()
    noise = ds.GaussianWhiteNoise(np.full(arm.n, 16.0), period=1e-4)  # docs/design.md §4's reading
    path = PathRequest.line([0.3, -0.05], [0.3, 0.25], duration=0.5)
    print(path.describe())
    for method in METHODS:
        trace = trace_path(arm, path, noise, method=method)
        sim = simulate_trace(arm, trace, noise, trials=args.trials)
        print(f"{method:>15}: u_max {np.rad2deg(trace.alignment.mean()):5.1f} deg off the tangent; "
              f"cross-track std predicted {1e3 * trace.predicted_across.mean():5.1f} mm mean, "
              f"simulated {1e3 * sim.std_across.mean():5.1f} mm mean, {1e3 * sim.std_across.max():5.1f} mm "
              f"worst; along-track {1e3 * sim.std_along.mean():5.1f} mm; planned in {trace.seconds:.2f} s")
        if method == "shaped" and args.out:
            trace.save(args.out)


if __name__ == "__main__":
    main()
