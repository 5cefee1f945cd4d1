"""The task planner's candidates as its local search evaluates them, and their gradients
(:mod:`~dynshape.planning._task_local`, issue 27).

:func:`evaluate` scores a candidate in full and keeps what its differences reuse (a :class:`Point`).
:func:`gradient` takes the forward differences of the predicted success and of every constraint,
one per variable, with one prediction each and little else. A candidate is linear in its
coefficient stack ``C`` (:mod:`~dynshape.planning._task_eval`), so a difference's samples are exact;
what its constraints need beyond them comes from the base candidate:

- its torques, at the grid samples and the quadrature nodes, to first order:
  ``tau_i = tau + dtau/dq dq + dtau/dqd dqd + M dqdd`` with the partial derivatives of inverse
  dynamics from one batched call (:func:`torque_partials`; forward differences in q and qd, and in
  qdd, where they are exact, M's columns). The error is of the step's order, as the difference's own;
- its clearance: the gap at the base's active sample (its smallest gap before the final approach),
  the final approach and the first contact's verdict held;
- its hitting configuration: the differences' projections onto the target in one batched IK call.

Measured on the held task (docs/guide/task.md): 1.3 of the 1.9 ms a candidate spent outside the
prediction were the motion, the clearance and the bat, redone per difference. The differences are
predictions like any other (they count in the budget and are in the search's history) but never
the search's best, since their torques are first-order: the best is an iterate or a line-search
step, evaluated in full. A difference that changes the duration (by one control period) is
evaluated in full.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.motion import SampledMotion
from dynshape.planning._task_eval import swing_grid
from dynshape.planning.verify import bat_gaps

__all__ = ["THREADS", "TORQUE_BLOCKS", "Point", "evaluate", "gradient", "torque_partials"]

Array = NDArray[np.float64]
#: The torque limits are one constraint per joint and per each of this many runs of samples (their
#: peak; about three samples at 0.39 s): the extreme over the whole swing is a kink the linearisation
#: steps over, one per sample a QP of thousands of rows.
TORQUE_BLOCKS = 128
#: Threads that predict a gradient's differences (the prediction's compiled kernels release the GIL;
#: 1: in the caller's thread).
THREADS = 1
_EPS = 1e-6  # step [rad, rad/s] of the torque's partial derivatives in q and qd
_POOL: ThreadPoolExecutor | None = None


@dataclass
class Point:
    """A candidate evaluated in full: its success and constraints (``value``), coefficient stack, length
    in control periods, motion, bat, and the sample of its clearance's gap (-1: no sound hit)."""

    value: tuple[float, Array]
    coeffs: Array
    steps: int
    nominal: SampledMotion
    bat: BatBall
    gap_index: int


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
    nominal, bat, gap, sound, index = prob.dynamics(grid, coeffs, samples, T, broken)
    pred = prob.predict(nominal, bat)
    if pred is None:
        prob._record(x, seed, T, run_up, None, {**broken, "prediction": 1.0})
        return None
    sd, room = prob.hit_margin(pred, nominal.t.size - 1, coeffs[2], broken)
    prob._record(x, seed, T, run_up, pred, broken)
    g = constraints_of(prob, nominal, gap, sound, sd, room, run_up, clearance, hit_sigmas)
    return Point((float(pred.success_probability), g), coeffs, steps, nominal, bat, index)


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


def torque_partials(dyn, q: Array, qd: Array, qdd: Array) -> tuple[Array, Array]:
    """Inverse dynamics at the points q, qd, qdd (P, n) and its partial derivatives (P, n, 3 n) with
    respect to (q, qd, qdd), in one batched call (module docs)."""
    p, n = q.shape
    steps = np.concatenate([np.full(2 * n, _EPS), np.ones(n)])
    stack = [np.repeat(a[None], 1 + 3 * n, axis=0) for a in (q, qd, qdd)]
    for j in range(3 * n):
        stack[j // n][1 + j, :, j % n] += steps[j]
    tau = dyn.inverse_dynamics(*(a.reshape(-1, n) for a in stack)).reshape(1 + 3 * n, p, n)
    return tau[0], ((tau[1:] - tau[0]) / steps[:, None, None]).transpose(1, 2, 0)


def gradient(prob, xs: list[Array], at: Point, seed: dict, clearance: float, hit_sigmas: float,
             full) -> list[tuple[float, Array] | None]:
    """(success, g) of the candidates ``xs`` of ``prob``, the forward differences of ``at`` (module
    docs); ``full(i)`` evaluates difference ``i`` in full where its duration differs. An entry is
    ``None`` where a difference leaves the target or its prediction fails."""
    arm, task = prob.arm, prob.task
    parts = _parts(prob, xs, seed)
    out: list = [None] * len(xs)
    light = []
    for i, got in enumerate(parts):
        if got is None:
            prob._record(xs[i], seed, np.nan, np.nan, None, {"target": 1.0}, eligible=False)
        elif got[1] != at.steps:
            out[i] = full(i)
        else:
            light.append(i)
    if not light:
        return out
    grid = swing_grid(at.steps, prob.dt, prob.knots)
    base = grid.points(at.coeffs)
    tau0, partials = torque_partials(prob.dyn, *base)
    coeffs = np.stack([parts[i][0] for i in light])
    pts = grid.points(coeffs)  # (3, L, P, n)
    dx = np.moveaxis(pts - base[:, None], 0, 2).reshape(len(light), base.shape[1], -1)
    tau, tau_hold = grid.torques(tau0 + np.moveaxis(partials @ np.moveaxis(dx, 0, -1), -1, 0))
    k = grid.t.size
    q, qd, qdd = pts[:, :, :k]
    broken, run_up = prob.kinematic_batch(q, qd)
    bats = [at.bat if np.array_equal(c[2], at.coeffs[2]) else plan_bat(
        arm, c[2], task.velocity, task.target, task.bat, ball_velocity=task.ball_velocity,
        hit_time=at.steps * prob.dt) for c in coeffs]
    gap = _gaps_at(prob, bats, at.bat, q, qd, at.gap_index)
    sound = at.gap_index >= 0
    broken.update(prob.limits_batch(tau, tau_hold, gap, sound))
    motions = [SampledMotion(t=grid.t, q=q[j], qd=qd[j], qdd=qdd[j], tau=tau[j], tau_hold=tau_hold[j],
                             control_period=prob.dt) for j in range(len(light))]
    preds = _predict_all(prob, list(zip(motions, bats, strict=True)))
    T = at.steps * prob.dt
    for j, (i, pred) in enumerate(zip(light, preds, strict=True)):
        bad = {name: float(v[j]) for name, v in broken.items() if name != "run-up" or v[j] > 0}
        if pred is None:
            prob._record(xs[i], seed, T, float(run_up[j]), None, {**bad, "prediction": 1.0}, eligible=False)
            continue
        sd, room = prob.hit_margin(pred, k - 1, coeffs[j, 2], bad)
        prob._record(xs[i], seed, T, float(run_up[j]), pred, bad, eligible=False)
        out[i] = (float(pred.success_probability),
                  constraints_of(prob, motions[j], float(gap[j]), sound, sd, room, float(run_up[j]),
                                 clearance, hit_sigmas))
    return out


def _parts(prob, xs: list[Array], seed: dict) -> list:
    """``prob.parts_of`` of every candidate, their hitting configurations projected in one batch."""
    guesses = [np.clip(seed["q_hit"] + prob.split(x)["q_hit"], prob.arm.lower_limits, prob.arm.upper_limits)
               for x in xs]
    prob.prefetch(np.array(guesses))
    return [prob.parts_of(x, seed) for x in xs]


def _gaps_at(prob, bats: list[BatBall], common: BatBall, q: Array, qd: Array, index: int) -> Array:
    """The clearance's gaps [m] (L,) of L swings (q, qd (L, K, n), bats) at sample ``index`` of their
    samples to the hit and then their coast (:func:`~dynshape.planning.verify.swing_clearance_at`), 0
    where negative; 0 for index -1. Those whose bat is ``common`` in one call."""
    gap = np.zeros(len(bats))
    if index < 0:
        return gap
    h = q.shape[1] - 1
    conf = q[:, index] if index <= h else q[:, h] + (index - h) * prob.dt * qd[:, h]
    t = np.full(1, prob.dt * index)
    same = np.array([b is common for b in bats])
    if same.any():
        gap[same] = bat_gaps(prob.arm, common, np.repeat(t, same.sum()), conf[same],
                             position=prob.dyn.position)
    for j in np.flatnonzero(~same):
        gap[j] = bat_gaps(prob.arm, bats[j], t, conf[j][None], position=prob.dyn.position)[0]
    return np.maximum(gap, 0.0)


def _predict_all(prob, items: list[tuple[SampledMotion, BatBall]]) -> list:
    """``prob.predict`` of every (motion, bat), in order; over :data:`THREADS` threads."""
    global _POOL
    if THREADS <= 1 or len(items) < 2:
        return [prob.predict(*item) for item in items]
    if _POOL is None or _POOL._max_workers != THREADS:
        _POOL = ThreadPoolExecutor(THREADS, thread_name_prefix="dynshape-task")
    return list(_POOL.map(lambda item: prob.predict(*item), items))
