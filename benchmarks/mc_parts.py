"""Where a compiled Monte Carlo trial-step goes: ``python3 benchmarks/mc_parts.py [ref] [ur5]``.

For the reference arm (Fig. 3 swing) and the UR5 (a 0.3 s swing, as ``dynshape bench`` sets them up;
RK4 at 1 ms, the paper's 16 N^2 m^2 noise at 0.1 ms, one thread), it times in one run:

- the whole ``NumbaEngine.rollout_sampled`` (noise drawn in the kernel, everything recorded into fresh
  arrays), and the same into buffers reused across calls without the torque (``out=``,
  ``record_torque=False``: what ``dynshape bench`` reports as ``mc_fast``);
- the parts alone, on the kernel's own compiled functions: the noise draw (SeedSequence seeding per
  trial, PCG64, ziggurat, lane by lane), the RK4 step of a block of lanes (the general chain's on the
  lane kernels, then on the chain's own compiled RK4 step, :mod:`dynshape.dynamics.chain_gen`,
  which the engine runs since issue 27; for the 3-joint arm with the
  torque, task point and limit check it records in the same loop), the recording of a state
  (the task point into the kernel's lane record, and that record's q, qd and task point written out to
  trial-major results; the general chain's kernel reads the task point off its first RK4 stage, which
  this row computes apart: an upper bound there) and the first touch of fresh output memory (what the
  page faults cost);
- ``mujoco.rollout`` RK4 through :class:`~dynshape.simulation.mujoco_engine.MujocoEngine` (noise given),
  the anchor that says how busy the machine was.

Times are process CPU time (the best of five), in ns per trial-step: on a shared machine wall time
counts other people's work, CPU time mostly does not. The parts need not add up to the whole (the
loops overlap a little, and the kernel has small per-step loops of its own: the torque record, the
limit check).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import arms
from dynshape.dynamics.chain_lanes import chain_scratch
from dynshape.dynamics.lane_math import LANES
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation import Rollout
from dynshape.simulation import _rollout as ro
from dynshape.simulation._chain_rk4 import rk4_chain
from dynshape.simulation._planar3_rk4 import step_planar3
from dynshape.simulation._rng import fill_lanes, seed_lane, seed_words
from dynshape.simulation._slots import slot_rows
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.trajectory import QuinticTrajectory


@njit(nogil=True)
def _noise(words, blocks, steps, scale):
    n, lanes = scale.size, LANES
    st, one = np.empty((4, lanes), dtype=np.uint64), np.empty(4, dtype=np.uint64)
    pool, ent = np.empty(4, dtype=np.uint64), np.empty(words.size + 6, dtype=np.uint64)
    out, acc = np.empty((n, lanes)), 0.0
    for b in range(blocks):
        for ln in range(lanes):
            seed_lane(words, b * lanes + ln, one, pool, ent)
            st[:, ln] = one
        for _ in range(steps):
            fill_lanes(st, scale, out, lanes)
            acc += out[0, 0]
    return acc


@njit(nogil=True)
def _steps(P3, g2, chain, grav, tip, blocks, steps, x0, v0, base):
    n, lanes = x0.shape
    x, v = x0.copy(), v0.copy()
    brk, damping, limits = np.zeros(lanes), np.zeros(n), np.full(n, np.inf)
    S, Mm = np.empty((1, 1)), np.empty((1, 1, 1))
    if chain is not None:
        S, Mm = chain_scratch(n, grav), np.empty((n, n, lanes))
    rows = slot_rows(n)
    Y = np.zeros((2, rows.size, lanes))  # the 3-joint step's lane record: noise = base, no nominal
    Y[0, rows.noise:rows.noise + n] = base
    flat, hold, big = Y.reshape(Y.size), np.zeros(n), np.full(n, 1e9)
    for _ in range(blocks):
        x[:] = x0
        v[:] = v0
        Y[0, rows.q:rows.q + n] = x0
        Y[0, rows.qd:rows.qd + n] = v0
        for _ in range(steps):
            if P3 is not None:  # the step with its record (torque, task point, limit check)
                step_planar3(P3, g2, 1e-3, flat, hold, damping, limits, -big, big, tip, lanes)
                Y[0, :2 * n] = Y[1, :2 * n]
            if chain is not None:
                rk4_chain(chain, 1e-3, x, v, base, brk, damping, limits, lanes, S, Mm)
    return x[0, 0] + Y[0, 0, 0]


@njit(nogil=True)
def _chain_steps(chain, grav, gen, blocks, steps, x0, v0, base):
    """The general chain's RK4 step on its own compiled step (since issue 27: ``gen``)."""
    n, lanes = x0.shape
    x, v = x0.copy(), v0.copy()
    brk, damping, limits = np.zeros(lanes), np.zeros(n), np.full(n, np.inf)
    S, Mm = chain_scratch(n, grav), np.empty((n, n, lanes))
    for _ in range(blocks):
        x[:] = x0
        v[:] = v0
        for _ in range(steps):
            rk4_chain(chain, 1e-3, x, v, base, brk, damping, limits, lanes, S, Mm, None, None, None, gen)
    return x[0, 0]


@njit(nogil=True)
def _records(P3, chain, grav, tip, axes, blocks, samples, x, v):
    n, lanes = x.shape
    W, S = np.empty(lanes), np.empty((1, 1))
    if chain is not None:
        S = chain_scratch(n, grav)
    rows, T = slot_rows(n), ro.ROWS
    Y = np.empty((T + 1, rows.size, lanes))
    for t in range(T):
        Y[t, rows.q:rows.q + n] = x
        Y[t, rows.qd:rows.qd + n] = v
    q, qd = np.empty((lanes, samples, n)), np.empty((lanes, samples, n))
    pos = np.empty((lanes, samples, axes.size))
    bad = np.zeros(lanes, dtype=np.int64)
    for _ in range(blocks):
        for k0 in range(0, samples, T):
            count = min(T, samples - k0)
            for t in range(count):
                ro._tip(P3, chain, tip, x, lanes, W, S, Y[t, rows.pos:rows.pos + 3])
            ro._flush_state(Y, rows, k0, count, 1, axes, 0, lanes, q, qd, pos, bad)
    return q[0, 0, 0]


def _cpu(run: Callable[[], object], repeats: int = 5) -> float:
    run()
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        run()
        best = min(best, time.process_time() - start)
    return best


def _case(arm, label: str, trials: int) -> None:
    if arm.n == 3:
        nominal = sample_motion(arm, fig3_trajectory())
    else:
        q0 = np.linspace(0.2, -0.4, arm.n)
        nominal = sample_motion(arm, QuinticTrajectory.from_boundary(q0, q0 + 0.6, 0.3))
    noise = GaussianWhiteNoise.isotropic(16.0, arm.n)
    n, steps, samples = arm.n, nominal.n_steps, nominal.t.shape[0]
    blocks = trials // LANES
    trials = blocks * LANES
    eng = NumbaEngine(arm)
    P, g2 = eng._planar_args
    planar = eng.path == "planar"
    P3 = P if planar else None
    chain = None if planar else eng._chain_args
    x0 = np.repeat(nominal.q[0][:, None], LANES, 1)
    v0 = np.repeat(nominal.qd[0][:, None], LANES, 1)
    base = np.repeat(nominal.tau_hold[0][:, None], LANES, 1)
    words, scale = seed_words(0), np.sqrt(noise.step_variance(1e-3))
    given = noise.sample_trials(0, steps, 1e-3, trials=100)
    mujoco = MujocoEngine(arm, integrator="rk4")
    fresh_bytes = 8 * trials * (samples * (2 * n + arm.m) + steps * n)

    def first_touch() -> None:
        np.empty(fresh_bytes // 8).fill(0.0)

    rows = [("whole rollout_sampled", trials,
             lambda: eng.rollout_sampled(nominal, noise, seed=0, trials=trials))]
    if hasattr(Rollout, "empty"):  # since issue 27
        lean = {"out": Rollout.empty(trials, samples, steps, n, arm.m, torque=False), "record_torque": False}
        rows.append(("  into reused buffers, no torque", trials,
                     lambda: eng.rollout_sampled(nominal, noise, seed=0, trials=trials, **lean)))
        if not planar and hasattr(eng, "_compiled_chain"):  # the lane kernels' forward dynamics instead
            lanes = NumbaEngine(arm, compiled_chain=False)
            rows.append(("    the same on the lane kernels", trials,
                         lambda: lanes.rollout_sampled(nominal, noise, seed=0, trials=trials, **lean)))
    rows += [
        ("noise draw", trials, lambda: _noise(words, blocks, steps, scale)),
        ("RK4 step", trials,
         lambda: _steps(P3, g2, chain, eng.chain.gravity, eng._tip, blocks, steps, x0, v0, base)),
    ]
    gen = eng._compiled_chain() if hasattr(eng, "_compiled_chain") else None
    if gen is not None:
        rows.append(("  on the chain's compiled step", trials,
                     lambda: _chain_steps(chain, eng.chain.gravity, gen, blocks, steps, x0, v0, base)))
    rows += [
        ("record (every control sample)", trials * steps / samples,
         lambda: _records(P3, chain, eng.chain.gravity, eng._tip, eng._axes, blocks, samples, x0, v0)),
        ("first touch of the outputs", trials, first_touch),
        ("mujoco.rollout RK4 (anchor)", 100, lambda: mujoco.rollout(nominal, given)),
    ]
    print(f"{label}: {n} joints, {steps} plant steps, {samples} control samples, {trials} trials")
    for name, count, run in rows:
        ns = _cpu(run) / (count * steps) * 1e9
        print(f"  {name:<32} {ns:9.1f} ns/trial-step  {1e9 / ns:10.3e} trial-steps/s")


def main(argv: list[str]) -> None:
    which = argv or ["ref", "ur5"]
    if "ref" in which:
        _case(arms.reference(), "reference arm", 2048)
    if "ur5" in which:
        _case(arms.ur5(), "UR5", 1024)


if __name__ == "__main__":
    main(sys.argv[1:])
