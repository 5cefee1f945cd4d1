"""The task planner's gradient-based local search (:mod:`~dynshape.planning.task_planner`).

SLSQP (SciPy's sequential least squares programming) maximises the predicted success over the
search vector with the task planner's constraints as smooth inequalities ``g(x) >= 0``: per joint
the joint limits less the margin (the extreme sample) and the velocity limits (the peak ratio), the
torque limits (the peak ratio over each of :data:`TORQUE_BLOCKS` runs of samples, and at the hit),
the clearance (the gap less :data:`~dynshape.planning.task_planner.CLEARANCE`, in its units), the
joint margin at the hit (the room less three predicted standard deviations) and the run-up.

Gradients are forward differences (:func:`gradient`): one candidate per variable, each a full
prediction. Chosen over forward-mode or adjoint derivatives through the covariance recursion (the
issue's suggestion) because the prediction is not this module's to change and is being made cheap
on its own; an adjoint would cost about one prediction for all 27 differences of the reference arm,
and is the next step if the prediction stays the inner loop's cost. Every candidate is recorded in
the search's log like any other, so the best feasible one seen (a difference, a line-search step or
an iterate) is what the planner keeps. SLSQP, not IPOPT or an augmented Lagrangian: it ships with
SciPy (no new dependency) and its active-set steps suit this problem, whose optimum sits on the
torque limits; measured on the held task it beats the first round's CMA-ES in a tenth of the
predictions (docs/guide/task.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from dynshape.planning._task_eval import swing_grid

__all__ = ["FD_STEP", "SCREEN_SHARE", "cma_search", "constraint_values", "gradient", "local_search", "slsqp"]

Array = NDArray[np.float64]
#: Forward-difference step of the gradients, in units of each variable's search scale.
FD_STEP = 1e-4
#: Where the task leaves the duration free: the share of the budget SLSQP spends at the seed
#: durations (each held) before it goes on from the best with the duration free.
SCREEN_SHARE = 0.5
#: The success is scaled by this for SLSQP (its first steps are the gradient's size, in scaled units;
#: measured on the held task: 100 reaches 0.84 predicted in 600 candidates, 300 0.87 in 300, 1000
#: and 3000 need 400).
OBJECTIVE_SCALE = 300.0
#: SLSQP starts again from where it stopped this many times while the budget lasts, as long as the
#: run before raised the best value by :data:`RESTART_GAIN` (a saturated success ends the search).
RESTARTS = 3
RESTART_GAIN = 1e-4
#: SLSQP keeps every constraint this far inside (its iterates close in on an active one from outside).
INSIDE = 2e-3
#: The torque limits are one constraint per joint and per each of this many runs of samples (their
#: peak; about three samples at 0.39 s): the extreme over the whole swing is a kink the linearisation
#: steps over, one per sample a QP of thousands of rows.
TORQUE_BLOCKS = 128


class _Spent(Exception):
    """The local search's budget is spent."""


def constraint_values(prob, x: Array, seed: dict, clearance: float, hit_sigmas: float
                      ) -> tuple[float, Array] | None:
    """The predicted success of candidate ``x`` of ``prob`` and its constraints ``g`` (>= 0 where kept,
    module docs), recorded in its log; ``None`` where the hitting configuration leaves the target
    or the prediction fails (recorded as broken)."""
    arm, task = prob.arm, prob.task
    parts = prob.parts_of(x, seed)
    if parts is None:
        prob._record(x, seed, np.nan, np.nan, None, {"target": 1.0})
        return None
    coeffs, steps = parts
    T = steps * prob.dt
    grid = swing_grid(steps, prob.dt, prob.knots)
    samples = grid.samples(coeffs)
    broken, run_up = prob.kinematic(samples)
    q, qd = samples[0], samples[1]
    nominal, bat, gap, sound = prob.dynamics(grid, coeffs, samples, T, broken)
    pred = prob.predict(nominal, bat)
    if pred is None:
        prob._record(x, seed, T, run_up, None, {**broken, "prediction": 1.0})
        return None
    sd, room = prob.hit_margin(pred, nominal.t.size - 1, coeffs[2], broken)
    prob._record(x, seed, T, run_up, pred, broken)
    g = [10.0 * (prob.hi - q.max(axis=0)), 10.0 * (q.min(axis=0) - prob.lo),
         1.0 - np.abs(qd).max(axis=0) / arm.velocity_limits,
         1.0 - _block_peaks(np.maximum(np.abs(nominal.tau[:-1]), np.abs(nominal.tau_hold[:-1])))
         / arm.torque_limits,
         1.0 - np.abs(nominal.tau[-1]) / arm.torque_limits,
         [(gap - clearance) / clearance if sound else -1.0], 100.0 * (room - hit_sigmas * sd)]
    if task.run_up > 0:
        g.append([(run_up - task.run_up) / task.run_up])
    return float(pred.success_probability), np.concatenate([np.ravel(a) for a in g])


def gradient(measure, z: Array, at: tuple[float, Array], steps: Array) -> tuple[Array, Array] | None:
    """Forward differences (steps (N,)) of ``measure`` (z -> (success, g) or None) at ``z`` where it
    gives ``at``: the gradient of the success (N,) and the Jacobian of ``g`` (C, N); ``None`` where
    a step fails."""
    f0, g0 = at
    df = np.empty(z.size)
    dg = np.empty((g0.size, z.size))
    for i in range(z.size):
        zi = z.copy()
        zi[i] += steps[i]
        got = measure(zi)
        if got is None:
            return None
        df[i] = (got[0] - f0) / steps[i]
        dg[:, i] = (got[1] - g0) / steps[i]
    return df, dg


def slsqp(prob, base: dict, x0: Array, scale: Array, budget: int, clearance: float, hit_sigmas: float,
          iterations: int = 50) -> None:
    """SLSQP from ``x0`` (a candidate of ``prob`` around ``base``, feasible or not) in the scaled
    variables ``z = (x - x0) / scale`` for at most ``budget`` candidates (module docs), restarted
    :data:`RESTARTS` times from where it stops; the best is in ``prob.log``. It ends early where a
    difference leaves the target (no gradient there)."""
    stop = len(prob.log.history) + budget
    steps = np.full(x0.size, FD_STEP)
    if prob.parts["duration"]:  # the duration moves on the control grid: its difference is one period
        steps[prob.vector(duration=np.ones(1)) > 0] = prob.dt / scale[prob.vector(duration=np.ones(1)) > 0]
    cache: dict[bytes, tuple[float, Array] | None] = {}

    def measure(z: Array) -> tuple[float, Array] | None:
        key = z.tobytes()
        if key not in cache:
            if len(prob.log.history) >= stop:
                raise _Spent
            cache[key] = constraint_values(prob, x0 + scale * z, base, clearance, hit_sigmas)
        return cache[key]

    derivs: dict[bytes, tuple[Array, Array]] = {}

    def derivatives(z: Array) -> tuple[Array, Array]:
        key = z.tobytes()
        if key not in derivs:
            at = measure(z)
            if at is None:
                raise _Spent
            got = gradient(measure, z, at, steps)
            if got is None:
                raise _Spent
            derivs[key] = got
        return derivs[key]

    def objective(z: Array) -> float:
        got = measure(z)
        return OBJECTIVE_SCALE * (1.0 if got is None else -got[0])

    def constraints(z: Array) -> Array:
        got = measure(z)
        return -np.ones(width) if got is None else got[1] - INSIDE

    if budget < 1:
        return
    start = measure(np.zeros(x0.size))
    if start is None:
        return
    width = start[1].size
    z0 = np.zeros(x0.size)
    for _ in range(RESTARTS + 1):  # a restart (its Hessian estimate afresh) from where it stopped
        before = prob.log.value
        try:
            res = minimize(objective, z0, method="SLSQP", jac=lambda z: -OBJECTIVE_SCALE * derivatives(z)[0],
                           constraints=[{"type": "ineq", "fun": constraints,
                                         "jac": lambda z: derivatives(z)[1]}],
                           options={"maxiter": iterations, "ftol": 1e-6 * OBJECTIVE_SCALE})
        except _Spent:
            return
        if np.array_equal(res.x, z0) or prob.log.value - before < RESTART_GAIN:
            return
        z0 = res.x


def _block_peaks(values: Array) -> Array:
    """The largest of ``values`` (K, n) over each of :data:`TORQUE_BLOCKS` consecutive runs of samples
    (zero where a run is empty): the same count of constraints whatever the duration."""
    k, n = values.shape
    out = np.zeros((TORQUE_BLOCKS, n))
    np.maximum.at(out, (np.arange(k) * TORQUE_BLOCKS) // k, values)
    return out


def local_search(prob, seeds: list[dict], values: Array, durations: list[float], budget: int, seed: int,
                 clearance: float, hit_sigmas: float) -> None:
    """The task planner's search after its seeds (scored ``values``), in ``budget`` candidates in all:
    SLSQP (:func:`slsqp`) from the best seed where the task holds the duration; else SLSQP at each
    seed duration from its best seed (:data:`SCREEN_SHARE` of the budget, shared), then with the
    duration free from the best found. CMA-ES (:func:`cma_search`, seeded by ``seed``) with what is
    left where no candidate kept the constraints."""
    log = prob.log
    if not prob.parts["duration"]:
        base = seeds[int(np.argmax(values))]
        slsqp(prob, base, prob.vector(**base.get("init", {})), prob.scales(base["duration"]),
              budget - len(log.history), clearance, hit_sigmas)
    else:
        found = []  # (value, x, seed) of the best at each duration
        at = [T for T in durations if any(s["duration"] == T for s in seeds)]
        share = int(SCREEN_SHARE * (budget - len(log.history))) // max(len(at), 1)
        for T in at:
            base = seeds[max((j for j, s in enumerate(seeds) if s["duration"] == T), key=lambda j: values[j])]
            timed = prob.timed(T)
            timed.log = type(log)()  # its own best; merged into the search's below
            slsqp(timed, base, timed.vector(**base.get("init", {})), timed.scales(T), share, clearance,
                  hit_sigmas)
            _merge(log, timed.log)
            if timed.log.best is not None:
                found.append((timed.log.value, timed.log.best["x"], base))
        if found:
            x, base = max(found, key=lambda f: f[0])[1:]
            x0 = prob.vector(**{**prob.timed(base["duration"]).split(x), "duration": np.zeros(1)})
            slsqp(prob, base, x0, prob.scales(base["duration"]), budget - len(log.history), clearance,
                  hit_sigmas)
    if log.value <= -1.0 and budget - len(log.history) >= 4 and log.best is not None:
        base = log.best["seed"]
        cma_search(log.best["problem"], base, budget - len(log.history), seed, base["duration"],
                   x0=log.best["x"])


def _merge(log, other) -> None:
    """Add the search log ``other`` to ``log`` (its history, best and closest violations)."""
    log.history.extend(other.history)
    if other.value > log.value:
        log.value, log.best = other.value, other.best
    log.least = min(log.least, other.least, key=lambda v: v[0])
    log.least_deep = min(log.least_deep, other.least_deep, key=lambda v: v[0])


def cma_search(prob, base: dict, budget: int, seed: int, T: float, x0: Array | None = None,
               sigma: float = 1.0) -> None:
    """CMA-ES (seeded) on ``prob`` around ``base`` for ``budget`` evaluations, its initial step
    ``sigma`` times ``prob.scales(T)``."""
    import cma

    if budget < 4:
        return
    start = prob.vector(**base.get("init", {})) if x0 is None else x0
    stop = len(prob.log.history) + budget
    es = cma.CMAEvolutionStrategy(start, sigma, {"CMA_stds": prob.scales(T), "seed": seed + 1,
                                               "maxfevals": budget, "verbose": -9})
    while not es.stop() and len(prob.log.history) + es.popsize <= stop:  # whole generations only
        xs = es.ask()
        es.tell(xs, [-prob.score(np.asarray(x), base) for x in xs])
