"""The task planner's candidate swings sampled fast (:mod:`~dynshape.planning.task_planner`).

A :class:`~dynshape.planning.swing.ShapedSwing` is linear in its boundary values and its shape:
``q(t) = Phi(t) C`` with ``C`` the (5 + knots, n) stack ``[q0, qd0, q_hit, qd_hit, qdd_hit, shape]``
(the start's acceleration is zero). :class:`SwingGrid` holds ``Phi`` and its two time derivatives on
the control grid and on the 4-point Gauss-Legendre nodes :func:`~dynshape.motion.sample_motion`
averages the held torque over, for one duration, so a candidate's samples are three matrix
products and its torques one batched inverse dynamics: the same
:class:`~dynshape.motion.SampledMotion` as ``sample_motion(arm, swing)`` to rounding (a test holds
them to 1e-9), without building the B-spline and the quintic per candidate.

:func:`coasted` is :func:`~dynshape.motion.coast_after` of a candidate, and :func:`motion_of_parts` a
:class:`~dynshape.motion.SampledMotion` of arrays made on the grid, both without the checks of the
user's inputs (a uniform grid, matching shapes: true by construction here; a test holds
:func:`coasted` to ``coast_after`` bit for bit). They were 6 % of a plan's CPU time (issue 27).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from dynshape.dynamics import Dynamics
from dynshape.motion import COAST_WINDOW, SampledMotion, sample_times
from dynshape.planning.swing import ShapedSwing

__all__ = ["SwingGrid", "coasted", "coefficients", "motion_of_parts", "swing_grid"]

Array = NDArray[np.float64]
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


def coefficients(q0: Array, qd0: Array, q_hit: Array, qd_hit: Array, qdd_hit: Array, shape: Array) -> Array:
    """The stack ``C`` (5 + knots, n) of a shaped swing (module docs)."""
    return np.vstack([q0, qd0, q_hit, qd_hit, qdd_hit, shape])


class SwingGrid:
    """The basis of every shaped swing of ``steps`` control periods ``dt`` [s] and ``knots`` interior
    knots (module docs): ``value``, ``rate``, ``accel`` (K, 5 + knots) on the grid, ``nodes_*``
    (4 (K - 1), 5 + knots) on the quadrature nodes."""

    def __init__(self, steps: int, dt: float, knots: int) -> None:
        T = steps * dt
        size = 5 + knots
        eye = np.eye(size)
        unit = ShapedSwing(q0=eye[0], qd0=eye[1], q_hit=eye[2], qd_hit=eye[3], qdd_hit=eye[4],
                           duration_s=T, shape=eye[5:])
        t = sample_times(0.0, T, dt)
        if len(t) > 2 and not np.isclose(t[-1] - t[-2], dt, rtol=0, atol=1e-9):
            t = t[:-1]  # as sample_motion: a uniform grid
        grid = unit.evaluate(t)
        mids = 0.5 * (t[:-1] + t[1:])
        nodes = (mids[:, None] + 0.5 * dt * _GL_NODES[None, :]).ravel()
        sub = unit.evaluate(np.clip(nodes, 0.0, T))
        self.t, self.dt, self.steps, self.knots = t, dt, steps, knots
        self.value, self.rate, self.accel = grid.q, grid.qd, grid.qdd
        self.nodes = (sub.q, sub.qd, sub.qdd)
        #: (3, K + 4 (K - 1), 5 + knots): value, rate and acceleration on the grid, then on the nodes
        self.basis = np.stack([np.vstack([self.value, sub.q]), np.vstack([self.rate, sub.qd]),
                               np.vstack([self.accel, sub.qdd])])

    def samples(self, coeffs: Array) -> tuple[Array, Array, Array]:
        """q, qd, qdd (K, n) of the swing of ``coeffs`` on the grid."""
        return self.value @ coeffs, self.rate @ coeffs, self.accel @ coeffs

    def motion(self, dyn: Dynamics, coeffs: Array, samples: tuple[Array, Array, Array] | None = None
               ) -> SampledMotion:
        """``sample_motion(arm, swing)`` of the swing of ``coeffs`` (``samples``: its grid samples
        when the caller has them)."""
        q, qd, qdd = self.samples(coeffs) if samples is None else samples
        sq, sqd, sqdd = (basis @ coeffs for basis in self.nodes)
        tau_all = dyn.inverse_dynamics(np.vstack([q, sq]), np.vstack([qd, sqd]), np.vstack([qdd, sqdd]))
        return self.motion_of(q, qd, qdd, tau_all)

    def points(self, coeffs: Array) -> Array:
        """q, qd, qdd (3, K + 4 (K - 1), n) of the swing of ``coeffs`` on the grid, then on the nodes
        (of every stack of ``coeffs`` (..., 5 + knots, n): (3, ..., K + 4 (K - 1), n)): the points
        whose inverse dynamics :meth:`motion_of` takes."""
        flat = self.basis.reshape(-1, self.basis.shape[2])
        if coeffs.ndim == 2:  # one matrix product
            return (flat @ coeffs).reshape(3, self.basis.shape[1], coeffs.shape[1])
        out = np.empty((3, *coeffs.shape[:-2], self.basis.shape[1], coeffs.shape[-1]))
        for i in np.ndindex(coeffs.shape[:-2]):  # one per swing (faster than a batched product here)
            out[(slice(None), *i)] = (flat @ coeffs[i]).reshape(3, self.basis.shape[1], coeffs.shape[-1])
        return out

    def motion_of(self, q: Array, qd: Array, qdd: Array, tau_all: Array) -> SampledMotion:
        """The :class:`~dynshape.motion.SampledMotion` of grid samples q, qd, qdd (K, n) whose torques
        at the grid and the nodes are ``tau_all`` (:meth:`points`)."""
        tau, tau_hold = self.torques(tau_all)
        return motion_of_parts(self.t, q, qd, qdd, tau, tau_hold, self.dt)

    def torques(self, tau_all: Array) -> tuple[Array, Array]:
        """The sampled and held torques (..., K, n) of the torques at the grid and the nodes
        ``tau_all`` (..., K + 4 (K - 1), n): the held torque is the nodes' Gauss-Legendre average (the
        last sample's its own)."""
        k = self.t.size
        tau = tau_all[..., :k, :]
        nodes = tau_all[..., k:, :]
        hold = np.empty((*nodes.shape[:-2], k - 1, nodes.shape[-1]))
        for i in np.ndindex(nodes.shape[:-2]):  # per swing, the order of the sum sample_motion's
            hold[i] = 0.5 * np.einsum("g,kgn->kn", _GL_WEIGHTS, nodes[i].reshape(k - 1, 4, nodes.shape[-1]))
        return tau, np.concatenate([hold, tau[..., -1:, :]], axis=-2)


@lru_cache(maxsize=64)
def swing_grid(steps: int, dt: float, knots: int) -> SwingGrid:
    """The :class:`SwingGrid` of a duration (cached: a search visits few durations)."""
    return SwingGrid(steps, dt, knots)


def motion_of_parts(t: Array, q: Array, qd: Array, qdd: Array, tau: Array, tau_hold: Array, dt: float,
                    tracked: int | None = None) -> SampledMotion:
    """The :class:`~dynshape.motion.SampledMotion` of these fields, unchecked (module docs: the caller
    made them on a uniform grid of step ``dt``, each (K, n))."""
    motion = object.__new__(SampledMotion)
    for name, value in (("t", t), ("q", q), ("qd", qd), ("qdd", qdd), ("tau", tau), ("tau_hold", tau_hold),
                        ("control_period", dt), ("tracked", tracked)):
        object.__setattr__(motion, name, value)
    return motion


def coasted(swing: SampledMotion) -> SampledMotion:
    """``coast_after(swing)`` (:func:`~dynshape.motion.coast_after`, its default window) of a candidate's
    swing, the same arrays bit for bit, built without its checks."""
    dt = swing.control_period
    k, n = swing.q.shape
    extra = round(COAST_WINDOW / dt)
    t = swing.t[0] + dt * np.arange(k + extra)
    s = (t[k:] - swing.t[-1])[:, None]
    q, qd = np.empty((k + extra, n)), np.empty((k + extra, n))
    q[:k], q[k:] = swing.q, swing.q[-1] + s * swing.qd[-1]
    qd[:k], qd[k:] = swing.qd, swing.qd[-1]
    qdd, tau, hold = np.zeros((k + extra, n)), np.zeros((k + extra, n)), np.zeros((k + extra, n))
    qdd[:k], tau[:k - 1], hold[:k - 1] = swing.qdd, swing.tau[:-1], swing.tau_hold[:-1]
    return motion_of_parts(t, q, qd, qdd, tau, hold, dt, swing.tracked_samples)
