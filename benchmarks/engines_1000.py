"""Issue 12: on 1000 noisy trials the compiled engine and MuJoCo agree, or differ exactly where flagged.

    python3 benchmarks/engines_1000.py [ARM ...]     (the arms and tasks of benchmarks/arms_table.py)

For each arm it plans the shaped hit, rolls its coasting trials (σ² = 16 N²m² per joint per 0.1 ms,
seed 0) through both engines, and prints the largest final-state difference over the trials neither
engine flagged as a joint-limit crossing, how many each flagged, and whether every trial that differs
by more than 1e-9 rad is flagged.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from arms_table import CASES

import dynshape as ds
from dynshape.simulation.monte_carlo import monte_carlo


def main() -> None:
    for name in sys.argv[1:] or list(CASES):
        factory, where, direction, speed = CASES[name]
        arm = factory()
        where = np.asarray(where, float)
        target = arm.position(where) if where.size == arm.n else where
        velocity = speed * np.asarray(direction, float) / np.linalg.norm(direction)
        plan = ds.plan_hit(arm, target, velocity)
        noise = ds.GaussianWhiteNoise([16.0] * arm.n, period=1e-4)
        start = time.perf_counter()
        a = monte_carlo(arm, plan.coasting(), noise, trials=1000, seed=0, engine="numba", progress=False)
        b = monte_carlo(arm, plan.coasting(), noise, trials=1000, seed=0, engine="mujoco", progress=False)
        diff = np.abs(a.q - b.q).max(axis=(1, 2))
        fa, fb = np.asarray(a.limit_crossed), np.asarray(b.limit_crossed)
        flagged, differ = fa | fb, diff > 1e-9
        clean = f"{diff[~flagged].max():.2e} rad" if (~flagged).any() else "—"
        print(f"{name}: clean trials {int((~flagged).sum())}, largest difference {clean}; "
              f"flagged {int(flagged.sum())} "
              f"(compiled {int(fa.sum())}, MuJoCo {int(fb.sum())}, same flags {bool(np.all(fa == fb))}); "
              f"{int(differ.sum())} differ by > 1e-9 rad, all flagged: {bool(np.all(flagged[differ]))} "
              f"({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
