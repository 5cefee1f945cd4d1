"""The task planner's gradient-based local search (:mod:`~dynshape.planning.task_planner`).

SLSQP (SciPy's sequential least squares programming) maximises the predicted success over the
search vector with the task planner's constraints as smooth inequalities ``g(x) >= 0``: per joint
the joint limits less the margin (the extreme sample) and the velocity limits (the peak ratio), the
torque limits (the peak ratio over each of :data:`TORQUE_BLOCKS` runs of samples, and at the hit),
the clearance (the gap less :data:`~dynshape.planning.task_planner.CLEARANCE`, in its units), the
joint margin at the hit (the room less three predicted standard deviations) and the run-up.

Gradients are forward differences: one candidate per variable, evaluated together and without
the predictions that others' give to first order (:func:`~dynshape.planning._task_grad.gradient`;
:data:`FAST` False: each alone, as before). Chosen over forward-mode or adjoint derivatives through
the covariance recursion (the issue's suggestion) because the prediction is not this module's to
change and is being made cheap on its own; an adjoint would cost about one prediction for all 27
differences of the reference arm, and is the next step if the prediction stays the inner loop's
cost. Every predicted candidate is recorded in the search's log like any other, so the best
feasible one seen (a difference, a line-search step or an iterate) is what the planner keeps.
SLSQP, not IPOPT or an augmented Lagrangian: it ships with SciPy (no new dependency) and its
active-set steps suit this problem, whose optimum sits on the torque limits; measured on the held
task it beats the first round's CMA-ES in a twelfth of the predictions (docs/guide/task.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from dynshape.planning._task_grad import TORQUE_BLOCKS, Point, evaluate
from dynshape.planning._task_grad import gradient as fast_gradient

__all__ = ["FAST", "FD_STEP", "SCREEN_SHARE", "TORQUE_BLOCKS", "cma_search", "constraint_values",
           "differences", "local_search", "slsqp"]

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
#: The differences of a gradient from the base candidate's motion (:mod:`~dynshape.planning._task_grad`);
#: False: each evaluated in full like any candidate (the search before issue 27's second round).
FAST = True


class _Spent(Exception):
    """The local search's budget is spent."""


def constraint_values(prob, x: Array, seed: dict, clearance: float, hit_sigmas: float
                      ) -> tuple[float, Array] | None:
    """The predicted success of candidate ``x`` of ``prob`` and its constraints ``g`` (>= 0 where kept,
    module docs), recorded in its log; ``None`` where the hitting configuration leaves the target
    or the prediction fails (recorded as broken)."""
    got = evaluate(prob, x, seed, clearance, hit_sigmas)
    return None if got is None else got.value


def differences(at: tuple[float, Array], values: list, steps: Array) -> tuple[Array, Array] | None:
    """The forward differences (steps (N,)) of (success, g) from ``at`` to ``values`` (one per
    variable): the gradient of the success (N,) and the Jacobian of ``g`` (C, N); ``None`` where a
    value is missing."""
    if any(v is None for v in values):
        return None
    f0, g0 = at
    df = np.array([(v[0] - f0) / h for v, h in zip(values, steps, strict=True)])
    dg = np.stack([(v[1] - g0) / h for v, h in zip(values, steps, strict=True)], axis=1)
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
    cache: dict[bytes, Point | None] = {}

    def point(z: Array) -> Point | None:
        key = z.tobytes()
        if key not in cache:
            if len(prob.log.history) >= stop:
                raise _Spent
            cache[key] = evaluate(prob, x0 + scale * z, base, clearance, hit_sigmas)
        return cache[key]

    def measure(z: Array) -> tuple[float, Array] | None:
        got = point(z)
        return None if got is None else got.value

    derivs: dict[bytes, tuple[Array, Array]] = {}

    def derivatives(z: Array) -> tuple[Array, Array]:
        key = z.tobytes()
        if key not in derivs:
            at = point(z)
            if at is None:
                raise _Spent
            zs = [z + steps[i] * np.eye(z.size)[i] for i in range(z.size)]
            if FAST:
                values = fast_gradient(prob, [x0 + scale * zi for zi in zs], at, base, clearance,
                                       hit_sigmas, lambda i: measure(zs[i]), stop - len(prob.log.history))
            else:
                values = [measure(zi) for zi in zs]
            got = None if values is None else differences(at.value, values, steps)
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
