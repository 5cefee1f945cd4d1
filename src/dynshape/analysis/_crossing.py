"""The ball seen from the bat along many motions, for the hit prediction (:mod:`.hit_prediction`).

:class:`BatView` gives, for configurations q (..., n), the ball's offset on the bat face, the face's
normal distance to the ball and the bat normal's direction error (:meth:`BatView.local`), and their
derivatives by central differences (:meth:`BatView.gradients`); :func:`evaluate_near` finds where
each motion's face crosses the ball's plane, with the arithmetic of
:func:`~dynshape.analysis.hitting.evaluate_hits`.

For a planar chain whose bat turns by the sum of the joint angles (the reference arm) the local
quantities run in one compiled loop over the batch (:func:`_planar_track`: the chain's
:func:`~dynshape.dynamics.planar.kin` and the closed-form frames of
:func:`~dynshape.analysis.bat.bat_frames`, the same operations in the same order, so the same
numbers to rounding); otherwise in NumPy over the batch through :func:`bat_frames`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape import ahead
from dynshape.analysis._near import MARGIN, Pass, evaluate_near
from dynshape.analysis._paddle import _chain
from dynshape.analysis._spatial_view import spatial_cross, spatial_local, spatial_nominal
from dynshape.analysis.bat import BatBall, _plane_bases, bat_frames
from dynshape.dynamics import Dynamics
from dynshape.dynamics.planar import kin
from dynshape.model import Arm

Array = NDArray[np.float64]
_FD_STEP = 1e-7  # [rad] for the crossing's sensitivities


@njit(cache=True, nogil=True, error_model="numpy")
def _bat(P, tip, bases, bx, by, q, Org, E):
    """(a, d, nx, ny) of :func:`_planar_track` at q (n,), the ball's centre at (bx, by): the offset
    along the face, the normal distance and the bat normal; leaves the joint origins and the task
    point in Org."""
    n = q.shape[0]
    kin(P, tip, q, Org, E)
    total = q[0]
    for i in range(1, n):
        total += q[i]
    c, sn = math.cos(total), math.sin(total)
    nx = c * bases[0, 0] - sn * bases[0, 1]
    ny = sn * bases[0, 0] + c * bases[0, 1]
    fx = c * bases[1, 0] - sn * bases[1, 1]
    fy = sn * bases[1, 0] + c * bases[1, 1]
    rx = bx - Org[n, 0]
    ry = by - Org[n, 1]
    return rx * fx + ry * fy, rx * nx + ry * ny, nx, ny


@njit(cache=True, nogil=True, error_model="numpy")
def _planar_track(P, tip, bases, ball, u, q_nom, dq, s, margin, curv, a, d, ang, lin_in):
    """The ball in the bat frame of a planar chain (table P, tip) whose bat normal and face are
    ``bases`` (2, 2) turned by the sum of the joint angles; ``ball`` (K, 2): the ball's centre at
    each sample (a moving ball moves; docs/design.md §8), ``u`` (2,) the hitting direction.

    Along the motions q_nom (K, n) + s_j dq (K, n), j < J = s.size (dq of size 0: the
    configurations q_nom themselves, J = 1): the offset a (J, K) along the face, the normal
    distance d (J, K) and, if ``ang`` is not empty, the normal's signed angle to u (J, K). Each
    motion stops after its first crossing of the ball's plane (d > 0, then <= 0) with an end within
    ``margin`` [m] of it (a negative margin: never); after it d is -inf and a NaN.

    With ``curv`` >= 0, a bound of |d^2 d / dq_i dq_l| [m/rad^2] over all q, a sample that a Taylor
    bound proves more than ``margin`` in front of the plane is not evaluated unless the next one may
    be nearer: d is +inf there, a NaN (neither near nor an end of a crossing, as the true values).
    The bounds expand d about the nominal, ``d_nom + s_j grad(d_nom) . dq - curv |s_j dq|_1^2 / 2``,
    and about the motion's last evaluated sample (its d and exact gradient). Once a motion has an
    evaluated sample within ``margin`` (its first: where :func:`evaluate_near` may start), a sample is
    skipped only where the bounds prove it (and the next) in front of the plane at all (margin 0):
    no crossing can involve it, and the first near sample of every motion, which sets where
    evaluate_near starts, is still found (the same crossings, far fewer samples evaluated).
    ``lin_in`` (K, 3): the nominal's (d, grad(d) . dq_k, |dq_k|_1)
    (:func:`~dynshape.analysis._planar_nodes.lin_table`) when the caller has them (else size 0:
    computed here).
    """
    K, n = q_nom.shape
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    q = np.empty(n)
    grad = np.empty(n)
    aq = np.empty(n)  # the anchor: the last evaluated configuration and its gradient
    ag = np.empty(n)
    moving = dq.shape[0] > 0
    angle = ang.shape[0] > 0
    skip = moving and curv >= 0.0
    given = skip and lin_in.shape[0] == K
    lin = lin_in if given else np.empty((K if skip else 0, 3))  # d, grad(d) . dq_k and |dq_k|_1 along q_nom
    for k in range(0 if given else lin.shape[0]):
        _, dk, nx, ny = _bat(P, tip, bases, ball[k, 0], ball[k, 1], q_nom[k], Org, E)
        _gradient(tip, ball[k, 0], ball[k, 1], Org, nx, ny, grad)
        gdq = 0.0
        size = 0.0
        for i in range(n):
            gdq += grad[i] * dq[k, i]
            size += abs(dq[k, i])
        lin[k, 0] = dk
        lin[k, 1] = gdq
        lin[k, 2] = size
    for j in range(s.shape[0]):
        stop = K
        sj = s[j]
        ad = np.nan  # no anchor yet
        mg = margin  # the bound's margin: 0 once the motion has come within margin (see below)
        far_next = skip and _far(lin, q_nom, dq, 0, sj, aq, ag, ad, curv, mg)
        for k in range(K):
            far = far_next  # (the anchor has not moved since it was found)
            far_next = far and k + 1 < K and _far(lin, q_nom, dq, k + 1, sj, aq, ag, ad, curv, mg)
            if far_next:
                a[j, k] = np.nan
                d[j, k] = np.inf
                continue
            for i in range(n):
                q[i] = s[j] * dq[k, i] + q_nom[k, i] if moving else q_nom[k, i]
            a[j, k], d[j, k], nx, ny = _bat(P, tip, bases, ball[k, 0], ball[k, 1], q, Org, E)
            if skip:
                _gradient(tip, ball[k, 0], ball[k, 1], Org, nx, ny, ag)
                for i in range(n):
                    aq[i] = q[i]
                ad = d[j, k]
                if abs(ad) < margin:  # its first sample near the plane is known (evaluate_near's start)
                    mg = 0.0
                far_next = k + 1 < K and _far(lin, q_nom, dq, k + 1, sj, aq, ag, ad, curv, mg)
            if angle:
                ang[j, k] = math.atan2(u[0] * ny - u[1] * nx, nx * u[0] + ny * u[1])
            if (k > 0 and d[j, k - 1] > 0 and d[j, k] <= 0
                    and (abs(d[j, k - 1]) < margin or abs(d[j, k]) < margin)):
                stop = k + 1
                break
        for k in range(stop, K):
            a[j, k] = np.nan
            d[j, k] = -np.inf


@njit(cache=True, nogil=True, error_model="numpy")
def _gradient(tip, bx, by, Org, nx, ny, g):
    """The gradient g (n,) [m/rad] of the normal distance at the configuration whose joint origins
    and task point :func:`_bat` left in Org, bat normal (nx, ny), the ball at (bx, by):
    -d(p)/dq_i . nrm, d(p)/dq_i = perp(p - o_i) up to the task frame's joint, plus
    (ball - p) . d(nrm)/dq_i, every joint turning the bat."""
    n = g.shape[0]
    rx = bx - Org[n, 0]
    ry = by - Org[n, 1]
    turn = ry * nx - rx * ny
    tj = int(tip[0])
    for i in range(n):
        gi = turn
        if i <= tj:
            gi -= (Org[n, 0] - Org[i, 0]) * ny - (Org[n, 1] - Org[i, 1]) * nx
        g[i] = gi


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _far(lin, q_nom, dq, k, s, aq, ag, ad, curv, margin):
    """Whether sample k of the motion at s is provably more than margin (+ 1e-9 m) in front: by the
    Taylor bound about the nominal (``lin``), or about the anchor (aq, its gradient ag and distance
    ad; NaN: none)."""
    step = s * lin[k, 2]
    if lin[k, 0] + s * lin[k, 1] - 0.5 * curv * (step * step) > margin + 1e-9:
        return True
    if not ad > margin:
        return False
    gd = 0.0
    size = 0.0
    for i in range(aq.shape[0]):
        delta = (s * dq[k, i] + q_nom[k, i]) - aq[i]
        gd += ag[i] * delta
        size += abs(delta)
    return ad + gd - 0.5 * curv * size * size > margin + 1e-9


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
    spatial
        3-D on a general serial chain that the chain kernel runs: the arguments of the compiled
        :func:`~dynshape.analysis._spatial_view.spatial_local` before the batch, else ``None``.
    reach
        With ``spatial`` on a chain whose joints up to the task frame's are all revolute: the bound
        R_i (n,) [m] of the task point's distance from joint i over all q (0 after the task frame's
        joint) and joint 0's origin (3,) on the task axes, for :meth:`cross`; else ``None``.
    """

    dyn: Dynamics
    geometry: BatBall
    bases: Array | None
    pair: Array | None
    spatial: tuple | None = None
    reach: tuple | None = None

    @classmethod
    def of(cls, dyn: Dynamics, geometry: BatBall) -> BatView:
        bases = _plane_bases(dyn.arm, geometry) if dyn.planar is not None else None
        pair = _orthogonal_pair(geometry.direction) if geometry.dim == 3 else None
        spatial = None
        chain = _chain(dyn.arm) if geometry.dim == 3 and dyn.chain_table is not None else None
        if chain is not None:
            revolute, rot, axis, tip_rot = chain
            start = np.stack([geometry.normal_local, geometry.axis_local]) @ tip_rot.T
            spatial = (dyn.chain_table, np.ascontiguousarray(revolute, dtype=np.bool_),
                       np.ascontiguousarray(rot, dtype=float), np.ascontiguousarray(axis, dtype=float),
                       np.ascontiguousarray(start, dtype=float),
                       np.array(dyn.arm.task_axes, dtype=np.int64), np.ascontiguousarray(pair, dtype=float))
        return cls(dyn=dyn, geometry=geometry, bases=bases, pair=pair, spatial=spatial,
                   reach=None if spatial is None else _reach(dyn.chain_table))

    @property
    def arm(self) -> Arm:
        return self.dyn.arm

    @functools.cached_property
    def ball_moves(self) -> bool:
        """The geometry's ``moving``, read once (the view's calls ask for it at every batch)."""
        return self.geometry.moving

    @functools.cached_property
    def _still_curvature(self) -> float:
        """:meth:`_curvature` of a ball at rest (the same at every call)."""
        return self._curvature(self.balls((1,), None))

    def balls(self, shape: tuple[int, ...], t: Array | float | None) -> Array:
        """The ball's centre (N, m) for configurations of batch ``shape`` (N = its product) at times
        ``t`` [s] broadcast to ``shape`` (``None``, or a ball at rest: the target; then one contiguous
        array per target and N, shared by every view and call: read it, never write it)."""
        geometry = self.geometry
        count = math.prod(shape)
        if t is None or not self.ball_moves:
            target = np.asarray(geometry.target, dtype=float)
            return _still_balls(target.tobytes(), target.size, count)
        times = np.broadcast_to(np.asarray(t, dtype=float), shape).reshape(-1)
        return geometry.ball_at(times)

    def local(self, q: Array, t: Array | float | None = None, *, angle: bool = True
              ) -> tuple[Array, Array, Array | None]:
        """(lateral offset, normal distance d, direction error) of the ball in the bat frame at q (..., n),
        the ball where it is at times ``t`` [s] (broadcast to q's batch shape; ``None``: at the target).

        Planar: the offset a along the face (...,) and the bat normal's signed angle to u_t (...,).
        3-D: the offset (a, b) on the (face, side) axes (..., 2) and the normal's components (..., 2)
        on two fixed axes orthogonal to u_t (their norm is the sine of the normal's angle to u_t).
        The direction error is ``None`` without ``angle``.
        """
        arm, geometry = self.arm, self.geometry
        shape = q.shape[:-1]
        flat = np.ascontiguousarray(q.reshape(-1, arm.n), dtype=float)
        balls = self.balls(shape, t)
        if self.bases is not None:
            N = len(flat)
            a, d, ang = np.empty((1, N)), np.empty((1, N)), np.empty((1, N) if angle else (0, 0))
            self._compiled(flat, np.empty((0, arm.n)), np.zeros(1), -1.0, a, d, ang, balls)
            return a.reshape(shape), d.reshape(shape), ang.reshape(shape) if angle else None
        if self.spatial is not None:  # 3-D, compiled (module docs of _spatial_view)
            N = len(flat)
            ab, d, e = np.empty((N, 2)), np.empty(N), np.empty((N, 2) if angle else (0, 2))
            T, revolute, rot, axis, start, axes, pair = self.spatial
            spatial_local(T, revolute, rot, axis, start, axes, flat, np.ascontiguousarray(balls, dtype=float),
                          pair, ab, d, e)
            return ab.reshape(*shape, 2), d.reshape(shape), e.reshape(*shape, 2) if angle else None
        pos = self.dyn.position(flat)
        normal, face = bat_frames(arm, geometry, flat)
        rel = balls - pos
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

    def track(self, q_nom: Array, dq: Array, s: Array, t: Array | None = None, *,
              lin: Array | None = None) -> tuple[Array, Array]:
        """(a, d) of :meth:`local` (J, K) each along the motions ``q_nom + s_j dq`` (q_nom, dq (K, n),
        s (J,)), the ball at the sample times ``t`` (K,) [s] (``None``: at the target), enough of them
        for :func:`evaluate_near` to give what it gives on the whole grid.

        The compiled planar path stops each motion after its first crossing of the ball's plane
        with an end within :data:`MARGIN` of it: such a crossing is at or after the samples evaluate_near
        starts from, so nothing after it can matter; there d is -inf (never near, no crossing). It
        also skips the samples a Taylor bound about q_nom proves far in front of the plane (and
        not followed by a nearer one); there d is +inf (never near, no crossing). ``lin``: that bound's
        table along q_nom (:func:`~dynshape.analysis._planar_nodes.lin_table`), when the caller has it.
        """
        if self.bases is None:
            q = s[:, None, None] * dq  # (J, K, n): q_nom + s_j dq_k
            q += q_nom
            a, d, _ = self.local(q, None if t is None else np.asarray(t)[None, :], angle=False)
            return a, d
        a, d = np.empty((s.size, q_nom.shape[0])), np.empty((s.size, q_nom.shape[0]))
        balls = self.balls((q_nom.shape[0],), t)
        curv = self._curvature(balls) if self.ball_moves and t is not None else self._still_curvature
        self._compiled(q_nom, dq, s, MARGIN, a, d, np.empty((0, 0)), balls, curv, lin)
        return a, d

    def nominal_table(self, q_nom: Array, t: Array) -> tuple[Array, Array, Array] | None:
        """(offset (K, 2), d (K,), table (K, 1 + n)) of a 3-D task on a revolute chain along the nominal
        q_nom (K, n), the ball where it is at the samples t (K,) [s]: :meth:`local`'s offset and d
        (the same numbers, without the direction error) and the table of d and dd/dq that
        :meth:`cross` bounds by (pass it as ``table`` to skip its own pass over the nominal);
        ``None`` where :meth:`cross` does not bound."""
        if self.spatial is None or self.reach is None:
            return None
        ahead.wait_for(ahead.CROSSING)
        T, revolute, rot, axis, start, axes, pair = self.spatial
        K, n = q_nom.shape
        times = np.ascontiguousarray(t, dtype=float)
        balls = np.ascontiguousarray(self.balls((K,), times), dtype=float)
        ab, table = np.empty((K, 2)), np.empty((K, 1 + n))
        d, grad = np.empty(K), np.empty((K, n))
        spatial_nominal(T, revolute, rot, axis, start, axes, np.ascontiguousarray(q_nom, dtype=float), balls,
                        pair, ab, d, grad)
        table[:, 0], table[:, 1:] = d, grad
        return ab, d, table

    def cross(self, q: Array, q_nom: Array, t: Array, *, table: Array | None = None) -> Pass:
        """``evaluate_near(t, *self.local(q, t[None], angle=False)[:2])`` for the motions q (P, K, n) near
        the nominal q_nom (K, n) of a 3-D task, the ball where it is at the samples t (K,) [s]: the
        same result, on a revolute chain without evaluating the samples a bound rules out
        (:func:`~dynshape.analysis._spatial_view.spatial_cross`).

        The bound: with r the ball's offset from the task point p and nrm the paddle normal, d = r . nrm;
        the second derivatives of p in the joints are at most 2 R_0 (|d^2 p/dq_i dq_l| <= 2 |p - o_l|,
        l the later joint), those of nrm 2 |nrm|, so |d^2 d/dq_i dq_l| <= (6 R_0 + 2 |ball - o_0|)
        |nrm| = C over all q (the farthest of the ball's centres), and d is its first-order Taylor
        expansion within C/2 (sum_i |dq_i|)^2. ``table``: :meth:`nominal_table`'s along q_nom and t,
        when the caller has it."""
        if self.spatial is None or self.reach is None:
            return evaluate_near(t, *self.local(q, t[None], angle=False)[:2])
        ahead.wait_for(ahead.CROSSING)
        T, revolute, rot, axis, start, axes, pair = self.spatial
        R, origin = self.reach
        times = np.ascontiguousarray(t, dtype=float)
        balls = np.ascontiguousarray(self.balls((times.size,), times), dtype=float)
        far = float(np.max(np.linalg.norm(balls - origin, axis=1)))
        curvature = (6.0 * float(R[0]) + 2.0 * far) * float(np.linalg.norm(start[0])) * (1.0 + 1e-9)
        P, n = q.shape[0], q.shape[-1]
        offset, time = np.empty((P, 2)), np.empty(P)
        dn, gn = (np.empty(0), np.empty((0, n))) if table is None else (
            np.array(table[:, 0], dtype=float), np.array(table[:, 1:], dtype=float, order="C"))
        spatial_cross(T, revolute, rot, axis, start, axes, np.ascontiguousarray(q, dtype=float),
                      np.ascontiguousarray(q_nom, dtype=float), curvature, balls, pair, times, MARGIN, offset,
                      time, dn, gn)
        return Pass(lateral_offset=offset, pass_time=time)

    def _compiled(self, q_nom: Array, dq: Array, s: Array, margin: float, a: Array, d: Array,
                  ang: Array, balls: Array, curv: float = -1.0, lin: Array | None = None) -> None:
        ahead.wait_for(ahead.CROSSING)  # a process compiling the kernels ahead (dynshape.ahead.build)
        chain = self.dyn.planar
        _planar_track(chain.table, chain.tip, self.bases, _writable(balls),
                      _writable(self.geometry.direction),
                      np.ascontiguousarray(q_nom, dtype=float),
                      np.ascontiguousarray(dq, dtype=float), np.array(s, dtype=float),
                      float(margin), float(curv), a, d, ang,
                      np.empty((0, 3)) if lin is None else np.ascontiguousarray(lin, dtype=float))

    def _curvature(self, balls: Array | None = None) -> float:
        """A bound [m/rad^2] of |d^2 d / dq_i dq_l| over all q for the planar path. With r = ball - p
        and the normal nrm turned by every joint: d^2 d/dq_i dq_l = -p_il . nrm - (p_i + p_l) . nrm'
        + r . nrm'', |p_i| <= R_i, the links' and the tip's lengths from joint i on, |p_il| <= R_0,
        |r| <= |ball - o_0| + R_0; so 4 R_0 + |ball - o_0| times |nrm|, with 1e-9 to spare."""
        P, tip = self.dyn.planar.table, self.dyn.planar.tip
        tj = int(tip[0])
        reach = float(np.hypot(P[1, :tj], P[2, :tj]).sum() + np.hypot(tip[1], tip[2]))
        balls = self.geometry.target[None] if balls is None else balls  # the farthest of the ball's centres
        far = float(np.max(np.hypot(balls[:, 0] - P[8, 0], balls[:, 1] - P[9, 0])))
        return (1.0 + 1e-9) * float(np.hypot(*self.bases[0])) * (4.0 * reach + far)

    def gradients(self, q: Array, t: Array | None = None) -> tuple[Array, Array, Array]:
        """d(lateral, d, direction)/dq at configurations q (J, n) by central differences, the ball held
        where it is at the times ``t`` (J,) [s] (``None``: at the target): (J, n) each, (J, n, 2) for
        the lateral offset and the direction error of a 3-D task."""
        n = self.arm.n
        steps = _FD_STEP * np.eye(n)
        both = np.concatenate([q[:, None, :] + steps[None], q[:, None, :] - steps[None]])
        times = None if t is None else np.concatenate([np.asarray(t, dtype=float)] * 2)[:, None]
        a, d, g = self.local(both, times)
        J = q.shape[0]
        return ((a[:J] - a[J:]) / (2 * _FD_STEP), (d[:J] - d[J:]) / (2 * _FD_STEP),
                (g[:J] - g[J:]) / (2 * _FD_STEP))


@functools.lru_cache(maxsize=64)
def _still_balls(target: bytes, dim: int, count: int) -> Array:
    """A ball at rest at ``target`` (float64 bytes of its dim coordinates) for a batch of ``count``:
    (count, dim) C-ordered, writable (the kernels' one argument type) but shared: read only."""
    return np.array(np.broadcast_to(np.frombuffer(target, dtype=float), (count, dim)), dtype=float, order="C")


def _writable(x: Array) -> Array:
    """x as a writable C-contiguous float64 array (the kernels' one argument type), copied only if not."""
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, dtype=float)


def _reach(T: Array) -> tuple[Array, Array] | None:
    """:attr:`BatView.reach` from the chain kernel's table T, or ``None`` with a prismatic joint up to the
    task frame's (its reach is not bounded)."""
    n = T.shape[0] - 1
    tj = int(T[n, 3])
    if np.any(T[: tj + 1, 0] != 0.0):
        return None
    R = np.zeros(n)
    links = np.linalg.norm(T[1: tj + 1, 10:13], axis=1)  # joint i's origin from joint i - 1's
    tip = float(np.linalg.norm(T[n, 4:7]))
    for i in range(tj + 1):
        R[i] = (float(links[i:].sum()) + tip) * (1.0 + 1e-12) + 1e-12
    axes = T[n, 8:8 + int(T[n, 7])].astype(int)
    return R, np.ascontiguousarray(T[0, 10:13][axes], dtype=float)


def _orthogonal_pair(u: Array) -> Array:
    """Two orthonormal axes (2, 3) orthogonal to the unit vector u (3,), a fixed function of u."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(u, e1)])
