"""The closed loop's noise-free rollouts and its linearisation along them (:mod:`._closed_loop`'s module
docs): the plant's RK4 period by period under the law's command, compiled for a planar chain (one call
of :func:`~dynshape.analysis._planar_linear.linearise_planar` or ``rollout_planar`` per control period),
Pinocchio's else. Private to :mod:`dynshape.analysis.covariance` and the hit prediction."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape.analysis._closed_loop import Advance, FeedbackLaw, augment, closed_roll
from dynshape.analysis._planar_linear import linearise_planar, rollout_planar, scratch
from dynshape.analysis._rk4 import _friction, _rk4_jacobians, _rk4_step
from dynshape.analysis.linear_steps import LinearSteps
from dynshape.control import Controller
from dynshape.dynamics.planar import planar_chain
from dynshape.errors import SimulationError
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["closed_rollout_from", "linearise_closed", "period_advance"]

Array = NDArray[np.float64]


def period_advance(n: int, h: float, p: int, table: Array | None = None, gravity: Array | None = None,
                   model: pin.Model | None = None, friction: tuple | None = None) -> Advance:
    """One control period of the plant's RK4 (p steps of h [s]) without derivatives: on a planar table
    (``table``, ``gravity``: compiled) or a Pinocchio ``model`` with its joint ``friction``."""
    if table is not None:
        sc = scratch(n)

        def planar(k: int, x: Array, c: Array) -> bool:
            u = np.ascontiguousarray(c[None], dtype=float)
            rollout_planar(table, gravity, x[k].copy(), u, h, p, 0, p, x[k:k + 2], *sc)
            return bool(np.all(np.isfinite(x[k + 1])))

        return planar
    data = model.createData()

    def general(k: int, x: Array, c: Array) -> bool:
        q, v = x[k, :n].copy(), x[k, n:].copy()
        for _ in range(p):
            q, v = _rk4_step(model, data, q, v, c, h, friction=friction)
        x[k + 1, :n], x[k + 1, n:] = q, v
        return bool(np.all(np.isfinite(x[k + 1])))

    return general


def _arm_advance(arm: Arm, h: float, p: int) -> Advance:
    chain = planar_chain(arm)
    if chain is not None:
        return period_advance(arm.n, h, p, chain.table, chain.gravity)
    return period_advance(arm.n, h, p, model=arm.model, friction=_friction(arm))


def linearise_closed(arm: Arm, nominal: SampledMotion, controller: Controller, h: float, p: int,
                     path: str) -> LinearSteps:
    """:func:`~dynshape.analysis.covariance.linearise_steps` under a feedback ``controller``: the plant's
    F and G along the noise-free closed-loop rollout, and the augmented closed loop (``loop``)."""
    law = FeedbackLaw.of(arm, nominal, controller)
    n, K, S = arm.n, nominal.t.size, nominal.n_steps * p
    x = np.empty((K, 2 * n))
    x[0] = np.concatenate([nominal.q[0], nominal.qd[0]])
    F, G = np.empty((S, 2 * n, 2 * n)), np.empty((S, 2 * n, n))
    chain = planar_chain(arm) if path != "general" else None
    derivs = None
    if chain is not None:
        sc = scratch(n)

        def advance(k: int, xs: Array, c: Array) -> bool:
            rows = slice(k * p, (k + 1) * p)
            return linearise_planar(chain.table, chain.gravity, xs[k].copy(),
                                    np.ascontiguousarray(c[None], dtype=float), h, p, xs[k:k + 2], F[rows],
                                    G[rows], *sc) < 0
    else:
        model, data, friction = arm.model, arm.model.createData(), _friction(arm)
        derivs = np.empty((3, S, 4, n, n))

        def advance(k: int, xs: Array, c: Array) -> bool:
            q, v = xs[k, :n].copy(), xs[k, n:].copy()
            for s in range(k * p, (k + 1) * p):
                q, v = _rk4_step(model, data, q, v, c, h, derivs[:, s], friction)
            xs[k + 1, :n], xs[k + 1, n:] = q, v
            return bool(np.all(np.isfinite(xs[k + 1])))

    cmd, free, change, bad = closed_roll(law, advance, x, 0, K - 1, law.hold[0])
    if bad >= 0:
        raise SimulationError(f"the noise-free closed-loop rollout of the nominal diverged at "
                              f"t = {nominal.t[bad + 1]:g} s")
    if derivs is not None:
        F, G = _rk4_jacobians(*derivs, h)
    command = np.vstack([cmd, cmd[-1:]])
    free = np.vstack([free, np.ones((1, n), dtype=bool)])
    change = np.vstack([change, np.zeros((1, n))])
    loop = augment(law, F, G, p, command, free, change)
    return LinearSteps(timestep=h, steps_per_sample=p, x=x, F=F, G=G, loop=loop)


def closed_rollout_from(arm: Arm, k0: int, history: Array, steps: LinearSteps, k_end: int) -> Array:
    """Noise-free closed-loop states (k_end + 1 - k0, 2n) from sample k0 to k_end, the controller having
    measured ``history`` (at least k0 + 1 rows: the states up to k0, exactly), its previous command the
    nominal's (``steps.loop.command[k0 - 1]``)."""
    loop = steps.loop
    x = np.empty((k_end + 1, history.shape[1]))
    x[:k0 + 1] = history[:k0 + 1]
    previous = loop.command[k0 - 1] if k0 > 0 else loop.law.hold[0]
    closed_roll(loop.law, _arm_advance(arm, steps.timestep, steps.steps_per_sample), x, k0, k_end, previous)
    return x[k0:]
