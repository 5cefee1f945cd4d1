"""The unrolled planar 3-joint RK4 step against the generic lane-vectorised planar step (same lanes, same
state): the specialised kernel is kept only because this shows it pays. Run: python3 benchmarks/planar3_step.py"""
import time, numpy as np
import dynshape as ds
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.simulation._planar3_rk4 import rk4_planar3
from dynshape.simulation._rollout import LANES, _rk4
eng = NumbaEngine(ds.reference_arm()); P = eng._planar_args[0]; n = 3
rng = np.random.default_rng(0)
x, v = rng.uniform(-3, 3, (3, LANES)), rng.uniform(-5, 5, (3, LANES))
base = rng.normal(0, 1, (3, LANES)); brk = np.zeros(LANES)
damping, limits = np.zeros(3), np.full(3, np.inf); g = np.zeros(3)
R, W, M = np.empty((11, n, LANES)), np.empty((13, n + 1, LANES)), np.empty((n, n, LANES))
S, Mm = np.empty((n + 1, 62)), np.empty((n, n, 1))
def gen(k):
    for _ in range(k): _rk4(True, P, g[:2], eng._chain_args, g, 1e-4, x, v, base, brk, damping, limits, LANES, R, W, M, S, Mm)
def sp(k):
    for _ in range(k): rk4_planar3(P, g[:2], 1e-4, x, v, base, brk, damping, limits, LANES)
gen(10); sp(10)
for f, name in ((gen, "generic planar lanes _rk4"), (sp, "unrolled rk4_planar3")):
    best = 1e9
    for _ in range(5):
        t0 = time.perf_counter(); f(20000); best = min(best, time.perf_counter() - t0)
    print(f"{name}: {20000 * LANES / best:.3e} trial-steps/s")
