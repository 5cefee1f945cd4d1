"""The task planner's candidates as its local search evaluates them, and their gradients
(:mod:`~dynshape.planning._task_local`, issue 27).

:func:`evaluate` scores a candidate in full and keeps what its differences reuse (a :class:`Point`).
:func:`gradient` takes the forward differences of the predicted success and of every constraint,
one candidate per variable, with two savings over evaluating each alone:

- **Batched**: the differences (of the base's duration) are evaluated together, exactly as
  :func:`evaluate` would (the same numbers to rounding): their samples from the cached basis in one
  matrix product, their torques in one batched inverse dynamics, their clearances in one bat-frame
  and evaluator call per bat, their hitting configurations in one IK call; only the prediction is
  per candidate (over :func:`threads` threads).
- **Fewer predictions**: a candidate is a function of its coefficient stack ``C``
  (:mod:`~dynshape.planning._task_eval`) and its duration, so a difference whose change of ``C``
  lies in the span of the others' (within :data:`INDEPENDENT`) is, to first order, their weighted
  sum, and is not predicted. Where the self-motion manifold has fewer dimensions than the joints
  (n - m), the joint offset of the hitting configuration and the null-space velocity move ``C``
  along only n - m directions each: on the reference arm 23 of the 27 differences are predicted.
  The weighted ones are not candidates (not in the search's history, not counted in its budget).

A difference that changes the duration (by one control period) is evaluated alone. Every predicted
difference is a candidate like any other: the best feasible one seen is what the planner keeps.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.cpus import available_threads
from dynshape.motion import SampledMotion
from dynshape.planning._task_eval import motion_of_parts, swing_grid
from dynshape.planning.verify import swing_clearances

__all__ = ["INDEPENDENT", "THREADS", "TORQUE_BLOCKS", "Point", "evaluate", "gradient", "threads"]

Array = NDArray[np.float64]
#: The torque limits are one constraint per joint and per each of this many runs of samples (their
#: peak; about three samples at 0.39 s): the extreme over the whole swing is a kink the linearisation
#: steps over, one per sample a QP of thousands of rows.
TORQUE_BLOCKS = 128
#: Threads that predict a gradient's differences (the prediction's compiled kernels release the GIL;
#: 1: in the caller's thread; the same numbers either way). ``None`` (default, :func:`threads`): two
#: where a second core is idle, else one. Measured on the held task (2-core AMD EPYC at load average
#: 4-5, 8 plans alternated in one process): 2 threads 3.96 s wall median against 3.32 s with one (the
#: CPU time the same, 1.47 against 1.43 s): with no idle core the second thread only waits.
THREADS: int | None = None
#: A difference whose change of the coefficient stack lies within this (relative) of the span of the
#: others' is their weighted sum, not predicted (:func:`gradient`).
INDEPENDENT = 1e-3
_POOL: ThreadPoolExecutor | None = None


@dataclass
class Point:
    """A candidate evaluated in full: its success and constraints (``value``), coefficient stack, length
    in control periods, motion and bat."""

    value: tuple[float, Array]
    coeffs: Array
    steps: int
    nominal: SampledMotion
    bat: BatBall


def evaluate(prob, x: Array, seed: dict, clearance: float, hit_sigmas: float) -> Point | None:
    """Candidate ``x`` of ``prob`` evaluated in full (its success and its constraints ``g``, >= 0 where
    kept, :mod:`~dynshape.planning._task_local`), recorded in its log; ``None`` where the hitting
    configuration leaves the target or the prediction fails (recorded as broken)."""
    parts = prob.parts_of(x, seed)
    if parts is None:
        prob._record(x, seed, np.nan, np.nan, None, {"target": 1.0})
        return None
    coeffs, steps = parts
    T = steps * prob.dt
    grid = swing_grid(steps, prob.dt, prob.knots)
    samples = grid.samples(coeffs)
    broken, run_up = prob.kinematic(samples)
    nominal, bat, gap, sound = prob.dynamics(grid, coeffs, samples, T, broken)
    pred = prob.predict(nominal, bat)
    if pred is None:
        prob._record(x, seed, T, run_up, None, {**broken, "prediction": 1.0})
        return None
    sd, room = prob.hit_margin(pred, nominal.t.size - 1, coeffs[2], broken)
    prob._record(x, seed, T, run_up, pred, broken)
    g = constraints_of(prob, nominal, gap, sound, sd, room, run_up, clearance, hit_sigmas)
    return Point((float(pred.success_probability), g), coeffs, steps, nominal, bat)


def constraints_of(prob, nominal: SampledMotion, gap: float, sound: bool, sd: Array, room: Array,
                   run_up: float, clearance: float, hit_sigmas: float) -> Array:
    """The constraints ``g`` of a candidate's motion, clearance, joint margin at the hit and run-up."""
    arm, task = prob.arm, prob.task
    q, qd = nominal.q, nominal.qd
    g = [10.0 * (prob.hi - q.max(axis=0)), 10.0 * (q.min(axis=0) - prob.lo),
         1.0 - np.abs(qd).max(axis=0) / arm.velocity_limits,
         1.0 - _block_peaks(np.maximum(np.abs(nominal.tau[:-1]), np.abs(nominal.tau_hold[:-1])))
         / arm.torque_limits,
         1.0 - np.abs(nominal.tau[-1]) / arm.torque_limits,
         [(gap - clearance) / clearance if sound else -1.0], 100.0 * (room - hit_sigmas * sd)]
    if task.run_up > 0:
        g.append([(run_up - task.run_up) / task.run_up])
    return np.concatenate([np.ravel(a) for a in g])


def _block_peaks(values: Array) -> Array:
    """The largest of ``values`` (K, n) over each of :data:`TORQUE_BLOCKS` consecutive runs of samples
    (zero where a run is empty): the same count of constraints whatever the duration."""
    k, n = values.shape
    if k >= TORQUE_BLOCKS:  # every run has samples: their starts
        starts = np.searchsorted((np.arange(k) * TORQUE_BLOCKS) // k, np.arange(TORQUE_BLOCKS))
        return np.maximum.reduceat(values, starts, axis=0)
    out = np.zeros((TORQUE_BLOCKS, n))
    np.maximum.at(out, (np.arange(k) * TORQUE_BLOCKS) // k, values)
    return out


def gradient(prob, xs: list[Array], at: Point, seed: dict, clearance: float, hit_sigmas: float,
             full, room: int) -> list[tuple[float, Array] | None] | None:
    """(success, g) of the candidates ``xs`` of ``prob``, the forward differences of ``at`` (module
    docs), predicting at most ``room`` of them (``None`` where more are needed); ``full(i)`` evaluates
    difference ``i`` alone where its duration differs. An entry is ``None`` where a difference leaves
    the target or its prediction fails."""
    parts = _parts(prob, xs, seed)
    out: list = [None] * len(xs)
    light = []
    for i, got in enumerate(parts):
        if got is None:
            prob._record(xs[i], seed, np.nan, np.nan, None, {"target": 1.0})
        elif got[1] != at.steps:
            out[i] = full(i)
        else:
            light.append(i)
    if not light:
        return out
    coeffs = np.stack([parts[i][0] for i in light])
    chosen, weights = _independent((coeffs - at.coeffs).reshape(len(light), -1))
    if len(chosen) > room:
        return None
    for i, got in zip((light[j] for j in chosen), _evaluate_all(prob, [xs[light[j]] for j in chosen],
                                                                 coeffs[chosen], at, seed, clearance,
                                                                 hit_sigmas), strict=True):
        out[i] = got
    for j, (among, w) in weights.items():  # a change of C along the others': their differences' sum
        if any(out[light[c]] is None for c in among):
            continue
        f0, g0 = at.value
        out[light[j]] = (f0 + sum(wc * (out[light[c]][0] - f0) for c, wc in zip(among, w, strict=True)),
                         g0 + sum(wc * (out[light[c]][1] - g0) for c, wc in zip(among, w, strict=True)))
    return out


def _independent(delta: Array, tol: float = INDEPENDENT
                 ) -> tuple[list[int], dict[int, tuple[list[int], Array]]]:
    """The rows of ``delta`` (L, D) to evaluate: greedily, largest first, each whose part orthogonal to
    those chosen is more than ``tol`` of its size; and for every other row its least-squares weights
    on the chosen ones (its indices among them, weights)."""
    order = np.argsort(-np.linalg.norm(delta, axis=1), kind="stable")
    basis = np.zeros((0, delta.shape[1]))
    chosen: list[int] = []
    rest: list[int] = []
    for j in order:
        size = np.linalg.norm(delta[j])
        r = delta[j].copy()
        for _ in range(2):  # Gram-Schmidt, twice
            r -= basis.T @ (basis @ r)
        if size > 0 and np.linalg.norm(r) > tol * size:
            basis = np.vstack([basis, r / np.linalg.norm(r)])
            chosen.append(int(j))
        else:
            rest.append(int(j))
    chosen.sort()
    weights = {}
    for j in rest:
        w = np.linalg.lstsq(delta[chosen].T, delta[j], rcond=None)[0] if chosen and np.any(delta[j]) else \
            np.zeros(len(chosen))
        keep = np.flatnonzero(np.abs(w) > 1e-9 * np.abs(w).max()) if np.any(w) else np.zeros(0, int)
        weights[j] = ([chosen[c] for c in keep], w[keep])
    return chosen, weights


def _evaluate_all(prob, xs: list[Array], coeffs: Array, at: Point, seed: dict, clearance: float,
                  hit_sigmas: float) -> list[tuple[float, Array] | None]:
    """:func:`evaluate` of candidates ``xs`` (coefficient stacks ``coeffs`` (L, 5 + knots, n), the
    duration of ``at``), batched: one inverse dynamics, one clearance per bat, the predictions over
    :func:`threads` threads; each recorded in the log like any candidate."""
    arm, task = prob.arm, prob.task
    grid = swing_grid(at.steps, prob.dt, prob.knots)
    pts = grid.points(coeffs)  # (3, L, P, n)
    n = arm.n
    tau, tau_hold = grid.torques(prob.dyn.inverse_dynamics(*(p.reshape(-1, n) for p in pts)).reshape(
        pts.shape[1:]))
    k = grid.t.size
    q, qd, qdd = pts[:, :, :k]
    broken, run_up = prob.kinematic_batch(q, qd)
    same = np.array([np.array_equal(c[2], at.coeffs[2]) for c in coeffs])
    bats = [at.bat if s else plan_bat(arm, c[2], task.velocity, task.target, task.bat,
                                      ball_velocity=task.ball_velocity, hit_time=at.steps * prob.dt)
            for c, s in zip(coeffs, same, strict=True)]
    gap, sound = np.zeros(len(xs)), np.zeros(len(xs), dtype=bool)
    groups = [np.flatnonzero(same)] + [np.array([j]) for j in np.flatnonzero(~same)]
    for group in groups:
        if group.size:
            gap[group], sound[group] = swing_clearances(arm, grid.t, q[group], qd[group, -1], k - 1,
                                                           bats[group[0]], position=prob.dyn.position)
    motions = [motion_of_parts(grid.t, q[j], qd[j], qdd[j], tau[j], tau_hold[j], prob.dt)
               for j in range(len(xs))]
    limits = _limits_batch(prob, tau, tau_hold, gap, sound)
    cons = _constraints_batch(prob, q, qd, tau, tau_hold, gap, sound, run_up, clearance)
    preds = _predict_all(prob, list(zip(motions, bats, strict=True)))
    T = at.steps * prob.dt
    out: list = []
    for j, pred in enumerate(preds):
        bad = {name: float(v[j]) for name, v in broken.items() if name != "run-up" or v[j] > 0}
        bad.update({name: float(v[j]) for name, v in limits.items()})
        if pred is None:
            prob._record(xs[j], seed, T, float(run_up[j]), None, {**bad, "prediction": 1.0})
            out.append(None)
            continue
        sd, room = prob.hit_margin(pred, k - 1, coeffs[j, 2], bad)
        prob._record(xs[j], seed, T, float(run_up[j]), pred, bad)
        out.append((float(pred.success_probability), _with_margin(cons[j], sd, room, hit_sigmas, prob)))
    return out


def _limits_batch(prob, tau: Array, tau_hold: Array, gap: Array, sound: Array) -> dict[str, Array]:
    """``prob.limits`` of L motions (torques (L, K, n), gaps and first-contact verdicts (L,)): the
    torque-limit and clearance violations (L,), each as ``prob.limits`` gives it bit for bit."""
    got = prob.limits_batch(tau, tau_hold, gap, True)
    got["clearance"] = np.where(sound, got["clearance"], 1.0)
    return got


def _constraints_batch(prob, q: Array, qd: Array, tau: Array, tau_hold: Array, gap: Array, sound: Array,
                       run_up: Array, clearance: float) -> Array:
    """:func:`constraints_of` of L motions (samples (L, K, n)) but for the joint margin at the hit, whose
    rows are zero (:func:`_with_margin` fills them): (L, C), each row as :func:`constraints_of` gives it
    bit for bit (maxima and elementwise operations only)."""
    arm, task = prob.arm, prob.task
    n = arm.n
    peaks = np.stack([_block_peaks(np.maximum(np.abs(tau[j, :-1]), np.abs(tau_hold[j, :-1])))
                      for j in range(len(q))])
    g = [10.0 * (prob.hi - q.max(axis=1)), 10.0 * (q.min(axis=1) - prob.lo),
         1.0 - np.abs(qd).max(axis=1) / arm.velocity_limits,
         (1.0 - peaks / arm.torque_limits).reshape(len(q), -1),
         1.0 - np.abs(tau[:, -1]) / arm.torque_limits,
         np.where(sound, (gap - clearance) / clearance, -1.0)[:, None], np.zeros((len(q), n))]
    if task.run_up > 0:
        g.append(((run_up - task.run_up) / task.run_up)[:, None])
    return np.concatenate(g, axis=1)


def _with_margin(g: Array, sd: Array, room: Array, hit_sigmas: float, prob) -> Array:
    """The constraints ``g`` of :func:`_constraints_batch` with the joint margin at the hit filled in."""
    n = prob.arm.n
    at = g.size - n - (1 if prob.task.run_up > 0 else 0)
    g[at:at + n] = 100.0 * (room - hit_sigmas * sd)
    return g


def _parts(prob, xs: list[Array], seed: dict) -> list:
    """``prob.parts_of`` of every candidate, their hitting configurations projected in one batch."""
    guesses = [np.clip(seed["q_hit"] + prob.split(x)["q_hit"], prob.arm.lower_limits, prob.arm.upper_limits)
               for x in xs]
    prob.prefetch(np.array(guesses))
    return [prob.parts_of(x, seed) for x in xs]


def threads() -> int:
    """The threads a gradient's predictions run on: :data:`THREADS` where set, else two where this
    process is no worker of a pool (``multiprocessing.parent_process()``: ``dynshape reproduce``
    plans its tasks in forked workers, one per core), may use two cores or more, and the load average
    of the last minute is below its cores less 1/2 (about one core idle, counting this process's own
    thread), else one."""
    if THREADS is not None:
        return THREADS
    cores = available_threads()
    if cores < 2 or multiprocessing.parent_process() is not None:
        return 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # not available: no idle core assumed
        return 1
    return 2 if load < cores - 0.5 else 1


def _predict_all(prob, items: list[tuple[SampledMotion, BatBall]]) -> list:
    """``prob.predict`` of every (motion, bat), in order; over :func:`threads` threads."""
    global _POOL
    count = threads() if len(items) > 1 else 1
    if count <= 1:
        return [prob.predict(*item) for item in items]
    if _POOL is None or _POOL._max_workers != count:
        _POOL = ThreadPoolExecutor(count, thread_name_prefix="dynshape-task")
    return list(_POOL.map(lambda item: prob.predict(*item), items))
