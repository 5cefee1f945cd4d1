"""The ball seen from the bat along many motions, for the hit prediction (:mod:`.hit_prediction`).

:class:`BatView` gives, for configurations q (..., n), the ball's offset on the bat face, the face's
normal distance to the ball and the bat normal's direction error (:meth:`BatView.local`), and their
derivatives by central differences (:meth:`BatView.gradients`); :func:`evaluate_near` finds where
each motion's face crosses the ball's plane, with the arithmetic of
:func:`~dynshape.analysis.hitting.evaluate_hits`.

For a planar chain whose bat turns by the sum of the joint angles (the reference arm) the local
quantities run in one compiled loop over the batch (:func:`_planar_track`: the chain's
:func:`~dynshape.dynamics.planar.kin` and the closed-form frames of
:func:`~dynshape.analysis.hitting.bat_frames`, the same operations in the same order, so the same
numbers to rounding); otherwise in NumPy over the batch through :func:`bat_frames`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dynshape.analysis.hitting import BatBall, _plane_bases, bat_frames
from dynshape.dynamics import Dynamics
from dynshape.dynamics.planar import kin
from dynshape.model import Arm

Array = NDArray[np.float64]
_FD_STEP = 1e-7  # [rad] for the crossing's sensitivities
#: [m]: before the first sample at which some motion's face is this near the ball's plane, no
#: crossing is looked for (:func:`evaluate_near`).
MARGIN = 0.1
_EMPTY = np.empty(0)


@njit(cache=True, nogil=True, error_model="numpy")
def _planar_track(P, tip, bases, ball, q_nom, dq, s, margin, d_ref, lip, a, d, ang):
    """The ball in the bat frame of a planar chain (table P, tip) whose bat normal and face are
    ``bases`` (2, 2) turned by the sum of the joint angles; ``ball`` (2, 2): the ball's centre and
    the hitting direction u.

    Along the motions q_nom (K, n) + s_j dq (K, n), j < J = s.size (dq of size 0: the
    configurations q_nom themselves, J = 1): the offset a (J, K) along the face, the normal
    distance d (J, K) and, if ``ang`` is not empty, the normal's signed angle to u (J, K). Each
    motion stops after its first crossing of the ball's plane (d > 0, then <= 0) with an end within
    ``margin`` [m] of it (a negative margin: never); after it d is -inf and a NaN.

    With ``d_ref`` (K,) the normal distance along q_nom and ``lip`` (n,) bounds of |dd/dq_i| [m/rad]
    (not empty), the samples before the first one at which a motion may come within ``margin`` of
    the plane (``d_ref - |s_j| lip . |dq_k|`` not above it) are not evaluated: d is +inf, a NaN
    there (neither near nor a crossing, as the true values, more than ``margin`` in front).
    """
    K, n = q_nom.shape
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    q = np.empty(n)
    moving = dq.shape[0] > 0
    angle = ang.shape[0] > 0
    skip = moving and d_ref.shape[0] > 0
    for j in range(s.shape[0]):
        stop = K
        start = 0
        if skip:  # the first sample whose distance may be within margin (+ 1e-9 m for rounding)
            sj = abs(s[j])
            while start < K:
                bound = 0.0
                for i in range(n):
                    bound += lip[i] * abs(dq[start, i])
                if not d_ref[start] - sj * bound > margin + 1e-9:
                    break
                start += 1
            start = max(start - 1, 0)  # from the sample before it (far in front: no crossing there)
            for k in range(start):
                a[j, k] = np.nan
                d[j, k] = np.inf
        for k in range(start, K):
            for i in range(n):
                q[i] = s[j] * dq[k, i] + q_nom[k, i] if moving else q_nom[k, i]
            kin(P, tip, q, Org, E)
            total = q[0]
            for i in range(1, n):
                total += q[i]
            c, sn = math.cos(total), math.sin(total)
            nx = c * bases[0, 0] - sn * bases[0, 1]
            ny = sn * bases[0, 0] + c * bases[0, 1]
            fx = c * bases[1, 0] - sn * bases[1, 1]
            fy = sn * bases[1, 0] + c * bases[1, 1]
            rx = ball[0, 0] - Org[n, 0]
            ry = ball[0, 1] - Org[n, 1]
            a[j, k] = rx * fx + ry * fy
            d[j, k] = rx * nx + ry * ny
            if angle:
                ang[j, k] = math.atan2(ball[1, 0] * ny - ball[1, 1] * nx, nx * ball[1, 0] + ny * ball[1, 1])
            if (k > 0 and d[j, k - 1] > 0 and d[j, k] <= 0
                    and (abs(d[j, k - 1]) < margin or abs(d[j, k]) < margin)):
                stop = k + 1
                break
        for k in range(stop, K):
            a[j, k] = np.nan
            d[j, k] = -np.inf


@dataclass(frozen=True, eq=False)
class BatView:
    """The bat-and-ball geometry of one arm, ready for batches (build with :meth:`of`).

    Attributes
    ----------
    dyn
        The arm's fast evaluator (**not thread-safe**: it holds a ``pinocchio.Data``).
    geometry
        The bat and ball.
    bases
        (2, 2): the bat normal and face at q = 0 for the compiled planar path, else ``None``.
    pair
        3-D: two fixed axes (2, 3) orthogonal to the hitting direction, else ``None``.
    """

    dyn: Dynamics
    geometry: BatBall
    bases: Array | None
    pair: Array | None

    @classmethod
    def of(cls, dyn: Dynamics, geometry: BatBall) -> BatView:
        bases = _plane_bases(dyn.arm, geometry) if dyn.planar is not None else None
        pair = _orthogonal_pair(geometry.direction) if geometry.dim == 3 else None
        return cls(dyn=dyn, geometry=geometry, bases=bases, pair=pair)

    @property
    def arm(self) -> Arm:
        return self.dyn.arm

    def local(self, q: Array, *, angle: bool = True) -> tuple[Array, Array, Array | None]:
        """(lateral offset, normal distance d, direction error) of the ball in the bat frame at q (..., n).

        Planar: the offset a along the face (...,) and the bat normal's signed angle to u_t (...,).
        3-D: the offset (a, b) on the (face, side) axes (..., 2) and the normal's components (..., 2)
        on two fixed axes orthogonal to u_t (their norm is the sine of the normal's angle to u_t).
        The direction error is ``None`` without ``angle``.
        """
        arm, geometry = self.arm, self.geometry
        shape = q.shape[:-1]
        flat = np.ascontiguousarray(q.reshape(-1, arm.n), dtype=float)
        if self.bases is not None:
            N = len(flat)
            a, d, ang = np.empty((1, N)), np.empty((1, N)), np.empty((1, N) if angle else (0, 0))
            self._compiled(flat, np.empty((0, arm.n)), np.zeros(1), -1.0, a, d, ang)
            return a.reshape(shape), d.reshape(shape), ang.reshape(shape) if angle else None
        pos = self.dyn.position(flat)
        normal, face = bat_frames(arm, geometry, flat)
        rel = geometry.target[None, :] - pos
        a = np.sum(rel * face, axis=1)
        d = np.sum(rel * normal, axis=1)
        u = geometry.direction
        if geometry.dim == 3:
            b = np.sum(rel * np.cross(normal, face), axis=1)
            e = (normal @ self.pair.T).reshape(*shape, 2) if angle else None
            return np.stack([a, b], axis=-1).reshape(*shape, 2), d.reshape(shape), e
        if not angle:
            return a.reshape(shape), d.reshape(shape), None
        ang = np.arctan2(u[0] * normal[:, 1] - u[1] * normal[:, 0], normal @ u)
        return a.reshape(shape), d.reshape(shape), ang.reshape(shape)

    def track(self, q_nom: Array, dq: Array, s: Array, d_nom: Array | None = None) -> tuple[Array, Array]:
        """(a, d) of :meth:`local` (J, K) each along the motions ``q_nom + s_j dq`` (q_nom, dq (K, n),
        s (J,)), enough of them for :func:`evaluate_near` to give what it gives on the whole grid.

        The compiled planar path stops each motion after its first crossing of the ball's plane
        with an end within :data:`MARGIN` of it: such a crossing is at or after the samples evaluate_near
        starts from, so nothing after it can matter; there d is -inf (never near, no crossing). It
        also starts each motion only where a bound on the distance's change from ``d_nom`` (K,), the
        normal distance along q_nom (computed if not given), allows it to be near; before, d is
        +inf (never near, no crossing).
        """
        if self.bases is None:
            q = s[:, None, None] * dq  # (J, K, n): q_nom + s_j dq_k
            q += q_nom
            a, d, _ = self.local(q, angle=False)
            return a, d
        a, d = np.empty((s.size, q_nom.shape[0])), np.empty((s.size, q_nom.shape[0]))
        if d_nom is None:
            _, d_nom, _ = self.local(q_nom, angle=False)
        self._compiled(q_nom, dq, s, MARGIN, a, d, np.empty((0, 0)), d_nom)
        return a, d

    def _compiled(self, q_nom: Array, dq: Array, s: Array, margin: float, a: Array, d: Array,
                  ang: Array, d_ref: Array | None = None) -> None:
        chain = self.dyn.planar
        ball = np.array([self.geometry.target, self.geometry.direction], dtype=float)  # one argument type
        lip = _EMPTY if d_ref is None else self._lipschitz(chain, ball[0])
        _planar_track(chain.table, chain.tip, self.bases, ball, np.ascontiguousarray(q_nom, dtype=float),
                      np.ascontiguousarray(dq, dtype=float), np.ascontiguousarray(s, dtype=float),
                      float(margin), _EMPTY if d_ref is None else np.ascontiguousarray(d_ref, dtype=float),
                      lip, a, d, ang)

    def _lipschitz(self, chain: object, ball: Array) -> Array:
        """Bounds (n,) of |dd/dq_i| [m/rad] over all q for the planar path: d = (ball - p) . nrm with
        the normal turned by every joint, so |dd/dq_i| <= |nrm| (|p - o_i| + |ball - p|), and
        |p - o_i| <= R_i, the links' and the tip's lengths from joint i on."""
        P, tip = chain.table, chain.tip
        n, tj = P.shape[1], int(tip[0])
        links = np.hypot(P[1], P[2])
        reach = np.array([links[i:tj].sum() + np.hypot(tip[1], tip[2]) if i <= tj else 0.0
                          for i in range(n)])
        far = np.hypot(ball[0] - P[8, 0], ball[1] - P[9, 0]) + reach[0]
        return (1.0 + 1e-9) * np.hypot(*self.bases[0]) * (reach + far)

    def gradients(self, q: Array) -> tuple[Array, Array, Array]:
        """d(lateral, d, direction)/dq at configurations q (J, n) by central differences: (J, n) each,
        (J, n, 2) for the lateral offset and the direction error of a 3-D task."""
        n = self.arm.n
        steps = _FD_STEP * np.eye(n)
        both = np.concatenate([q[:, None, :] + steps[None], q[:, None, :] - steps[None]])
        a, d, g = self.local(both)
        J = q.shape[0]
        return ((a[:J] - a[J:]) / (2 * _FD_STEP), (d[:J] - d[J:]) / (2 * _FD_STEP),
                (g[:J] - g[J:]) / (2 * _FD_STEP))


def _orthogonal_pair(u: Array) -> Array:
    """Two orthonormal axes (2, 3) orthogonal to the unit vector u (3,), a fixed function of u."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(u, e1)])


@dataclass(frozen=True)
class Pass:
    """Where each trial's bat front face reaches the ball's plane: offset along the face [m] (B,)
    (3-D: (B, 2) on the paddle's face and side axes) and time [s] (B,), NaN if it never does (the
    crossing part of a HitOutcome)."""

    lateral_offset: Array
    pass_time: Array


def evaluate_near(t: Array, a: Array, d: Array, margin: float = MARGIN) -> Pass:
    """The crossing of :func:`~dynshape.analysis.hitting.evaluate_hits` (same arithmetic, same
    numbers; the contact search, which the prediction does not use, is skipped) from the offsets
    a (B, K) (3-D: (B, K, 2)) and normal distances d (B, K) of :meth:`BatView.local` at the samples
    t (K,) [s], on the samples from the first at which any trial's bat face is within ``margin``
    [m] of the ball's plane (one sample earlier): before it no trial can touch the ball or cross
    its plane."""
    near = (np.abs(d) < margin).any(axis=0)
    first = int(np.argmax(near)) if near.any() else d.shape[1] - 2
    k0 = max(0, min(first - 1, d.shape[1] - 2))
    ta = np.asarray(t[k0:], dtype=float)
    a, dn = a[:, k0:], d[:, k0:]
    d0, d1 = dn[:, :-1], dn[:, 1:]
    crossing = (d0 > 0) & (d1 <= 0)
    passed = crossing.any(axis=1)
    k_pass = np.argmax(crossing, axis=1)
    rows = np.arange(d.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = d0[rows, k_pass] / (d0[rows, k_pass] - d1[rows, k_pass])
    frac = np.where(passed, frac, 0.0)
    dt = np.diff(ta)
    time = np.where(passed, ta[k_pass] + frac * dt[k_pass], np.nan)
    if a.ndim == 3:
        ab = (1 - frac[:, None]) * a[rows, k_pass] + frac[:, None] * a[rows, k_pass + 1]
        return Pass(lateral_offset=np.where(passed[:, None], ab, np.nan), pass_time=time)
    a_pass = (1 - frac) * a[rows, k_pass] + frac * a[rows, k_pass + 1]
    return Pass(lateral_offset=np.where(passed, a_pass, np.nan), pass_time=time)
