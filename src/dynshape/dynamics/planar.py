"""Closed-form kinematics and dynamics of a planar revolute chain, compiled and batched.

Many arms of interest (the reference arm among them) are **planar chains**: a serial chain whose
joints all turn about their own z axis, every joint placement a rotation about z, the task the
x-y coordinates of the task point. For them the recursions collapse to 2-D vector arithmetic:
the task point and its Jacobian, the joint-space inertia ``M(q)``, recursive Newton-Euler inverse
dynamics, forward dynamics (``M`` by composite sums, a Cholesky solve), and, without in-plane
gravity, u_max of eq. (2): the top eigenvector of the 2 x 2 matrix ``(J M^-1)(J M^-1)^T`` in
closed form. Here these run as compiled loops over a batch (numba, ``cache=True``), about two
orders of magnitude faster than a Python loop over Pinocchio calls.

:func:`planar_chain` reads the parameters from an :class:`~dynshape.model.Arm`'s Pinocchio model
(:meth:`~dynshape.dynamics.chain.ChainParameters.planar_table`, the one parameter layout of planar
chains, shared with the lane-vectorised kernels) and checks them against Pinocchio at a few
configurations; it returns ``None`` for any arm that is not a planar chain. Callers reach these
through :class:`dynshape.dynamics.Dynamics`. The compiled ``_``-prefixed functions take trusted
float64 arrays (they are the building blocks of the planner's integrators).

Units are SI: angles [rad], lengths [m], torques [N m].
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain import PLANAR_ROWS, chain_parameters
from dynshape.dynamics.friction import friction_resistance
from dynshape.dynamics.lane_math import chol, chol_subst
from dynshape.errors import InvalidInputError, ModelError
from dynshape.model import Arm

__all__ = ["PlanarChain", "planar_chain"]

Array = NDArray[np.float64]
_CHECK_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class PlanarChain:
    """The parameters of a planar revolute chain (see the module docs).

    Attributes
    ----------
    table
        (PLANAR_ROWS, n): the planar table of :meth:`~dynshape.dynamics.chain.ChainParameters.planar_table`.
    tip
        (4,): index of the joint the task frame moves with, the task point x, y [m] in that
        joint's frame, and its constant world z [m] (unused here).
    gravity
        In-plane gravity (2,) [m/s^2].
    """

    table: Array
    tip: Array
    gravity: Array

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.table.shape[1])

    @property
    def has_gravity(self) -> bool:
        """Whether gravity has an in-plane component (then u_max needs the gravity terms)."""
        return bool(np.any(self.gravity != 0.0))

    # -- batched evaluations (batch axis first, inputs trusted float64) -------------------------
    def position(self, q: Array) -> Array:
        """Task points (K, 2) [m] for configurations (K, n)."""
        out = np.empty((q.shape[0], 2))
        _position_batch(self.table, self.tip, np.ascontiguousarray(q), out)
        return out

    def jacobian(self, q: Array) -> Array:
        """Task Jacobians (K, 2, n) [m/rad]."""
        out = np.empty((q.shape[0], 2, self.n))
        _jacobian_batch(self.table, self.tip, np.ascontiguousarray(q), out)
        return out

    def mass_matrix(self, q: Array) -> Array:
        """M(q) (K, n, n) [kg m^2], symmetric."""
        out = np.empty((q.shape[0], self.n, self.n))
        _mass_batch(self.table, np.ascontiguousarray(q), out)
        return out

    def inverse_dynamics(self, q: Array, qd: Array, qdd: Array) -> Array:
        """tau = M qdd + h + g (K, n) [N m] for (K, n) inputs."""
        out = np.empty(q.shape)
        _rnea_batch(self.table, self.gravity, np.ascontiguousarray(q), np.ascontiguousarray(qd),
                    np.ascontiguousarray(qdd), out)
        return out

    def forward_dynamics(self, q: Array, qd: Array, tau: Array) -> Array:
        """qdd (K, n) [rad/s^2] for (K, n) inputs."""
        out = np.empty(q.shape)
        _fd_batch(self.table, self.gravity, np.ascontiguousarray(q), np.ascontiguousarray(qd),
                  np.ascontiguousarray(tau), out)
        return out

    def u_max(self, q: Array) -> tuple[Array, Array]:
        """(u_max (K, 2), sigma_1 / sigma_2 (K,)) of J M^-1, without in-plane gravity.

        Each u_max in the canonical sign (its largest-magnitude component positive).
        """
        if self.has_gravity:
            raise InvalidInputError(
                "the closed-form u_max needs an arm without in-plane gravity; "
                "use dynshape.dynamics.Dynamics(arm).u_max, which takes eq. (2) with gravity"
            )
        u = np.empty((q.shape[0], 2))
        ratio = np.empty(q.shape[0])
        _u_max_batch(self.table, self.tip, np.ascontiguousarray(q), u, ratio)
        return u, ratio


_CACHE: weakref.WeakKeyDictionary[Arm, PlanarChain | None] = weakref.WeakKeyDictionary()


def planar_chain(arm: Arm) -> PlanarChain | None:
    """The :class:`PlanarChain` of ``arm``, or ``None`` if it is not a planar chain (cached per arm).

    Besides the structure (serial chain, revolute joints about z, placements rotating about z,
    task axes (0, 1)), the closed forms are checked against Pinocchio at a few configurations.
    """
    if arm in _CACHE:
        return _CACHE[arm]
    chain = _read(arm)
    if chain is not None and not _agrees_with_pinocchio(arm, chain):
        chain = None
    _CACHE[arm] = chain
    return chain


def _read(arm: Arm) -> PlanarChain | None:
    if tuple(arm.task_axes) != (0, 1):
        return None
    try:
        chain = chain_parameters(arm)
    except ModelError:
        return None
    if not chain.planar:
        return None
    table = chain.planar_table()
    assert table.shape[0] == PLANAR_ROWS
    return PlanarChain(table=table, tip=chain.planar_tip(), gravity=arm.gravity[:2].copy())


def _agrees_with_pinocchio(arm: Arm, chain: PlanarChain) -> bool:
    rng = np.random.default_rng(20240601)
    q, qd, qdd = (rng.uniform(-2.0, 2.0, size=(3, arm.n)) for _ in range(3))
    model, data = arm.model, arm.model.createData()
    fid = model.getFrameId(arm.tip_frame)
    pos, jac, tau = chain.position(q), chain.jacobian(q), chain.inverse_dynamics(q, qd, qdd)
    friction = arm.friction_torque(qd)
    mass = chain.mass_matrix(q)
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[k])
        ref_j = pin.computeFrameJacobian(model, data, q[k], fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        ref_m = np.triu(pin.crba(model, data, q[k]))
        ref_m = ref_m + np.triu(ref_m, 1).T
        ok = (np.allclose(pos[k], data.oMf[fid].translation[:2], rtol=0, atol=_CHECK_TOL)
              and np.allclose(jac[k], ref_j[:2], rtol=0, atol=_CHECK_TOL)
              and np.allclose(mass[k], ref_m, rtol=_CHECK_TOL, atol=_CHECK_TOL)
              and np.allclose(tau[k], pin.rnea(model, data, q[k], qd[k], qdd[k]) - friction[k],
                              rtol=_CHECK_TOL, atol=_CHECK_TOL))
        if not ok:
            return False
    return True


# -- compiled kernels (one configuration) --------------------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def kin(P, tip, q, Org, E):
    """Joint origins Org (n + 1, 2) [m] (row n: the task point) and centre-of-mass offsets E (n, 2)."""
    n = q.shape[0]
    ang = 0.0
    ox = 0.0
    oy = 0.0
    tj = int(tip[0])
    px = 0.0
    py = 0.0
    c = 1.0  # cos and sin of the previous link's absolute angle (the world's for joint 0)
    s = 0.0
    for i in range(n):
        lx = P[8, 0] if i == 0 else P[1, i - 1]  # joint i's placement in the previous joint's frame
        ly = P[9, 0] if i == 0 else P[2, i - 1]
        ox += c * lx - s * ly
        oy += s * lx + c * ly
        ang += P[0, i] + q[i]
        Org[i, 0] = ox
        Org[i, 1] = oy
        c, s = math.cos(ang), math.sin(ang)
        E[i, 0] = c * P[3, i] - s * P[4, i]
        E[i, 1] = s * P[3, i] + c * P[4, i]
        if i == tj:
            px = ox + c * tip[1] - s * tip[2]
            py = oy + s * tip[1] + c * tip[2]
    Org[n, 0] = px
    Org[n, 1] = py


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def jac(tip, Org, J):
    """Task Jacobian J (2, n) from the origins of :func:`kin`."""
    n = J.shape[1]
    tj = int(tip[0])
    for k in range(n):
        if k <= tj:
            J[0, k] = -(Org[n, 1] - Org[k, 1])
            J[1, k] = Org[n, 0] - Org[k, 0]
        else:
            J[0, k] = 0.0
            J[1, k] = 0.0


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def mass(P, Org, E, M):
    """M (n, n): M_kl = sum over bodies b >= max(k, l) of m_b (c_b - o_k).(c_b - o_l) + I_b, plus the
    armature (row 11 of the table) on the diagonal."""
    n = M.shape[0]
    for k in range(n):
        for j in range(k, n):
            acc = 0.0
            for b in range(j, n):
                cx = Org[b, 0] + E[b, 0]
                cy = Org[b, 1] + E[b, 1]
                acc += P[5, b] * ((cx - Org[k, 0]) * (cx - Org[j, 0]) + (cy - Org[k, 1]) * (cy - Org[j, 1]))
                acc += P[10, b]
            if j == k:
                acc += P[11, k]  # the armature (0.0 leaves M as it was, bit for bit)
            M[k, j] = acc
            M[j, k] = acc


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def newton_euler(P, g, Org, E, qd, qdd, vel, acc, W, tau):
    """:func:`rnea`'s recursion; ``vel`` / ``acc`` False take qd / qdd as zeros without reading them
    (the bias h(q, qd) and g(q) without a zeros array); scratch W (3, n). tau may be qdd's array when
    ``acc`` is False (fd's form), never qd's or, with ``acc``, qdd's."""
    n = qd.shape[0]
    w = 0.0
    al = 0.0
    ax = -g[0]
    ay = -g[1]
    for i in range(n):
        if i > 0:  # acceleration of joint i's origin from joint i - 1's
            dx = Org[i, 0] - Org[i - 1, 0]
            dy = Org[i, 1] - Org[i - 1, 1]
            ax += -al * dy - w * w * dx
            ay += al * dx - w * w * dy
        w += qd[i] if vel else 0.0
        al += qdd[i] if acc else 0.0
        W[2, i] = al
        m = P[5, i]
        W[0, i] = m * (ax - al * E[i, 1] - w * w * E[i, 0])
        W[1, i] = m * (ay + al * E[i, 0] - w * w * E[i, 1])
    # backward: moment about o_i of the subtree's forces; net force of the subtree after i
    mom = 0.0
    sfx = 0.0
    sfy = 0.0
    for i in range(n - 1, -1, -1):
        mom += P[10, i] * W[2, i] + E[i, 0] * W[1, i] - E[i, 1] * W[0, i]
        if i < n - 1:
            dx = Org[i + 1, 0] - Org[i, 0]
            dy = Org[i + 1, 1] - Org[i, 1]
            mom += dx * sfy - dy * sfx
        sfx += W[0, i]
        sfy += W[1, i]
        # the joint dynamics, skipped where zero (the numbers without them, bit for bit); here, not in
        # a loop of their own after this one: that loop made the whole recursion 3 times as slow
        t = mom
        if P[11, i] != 0.0:
            t += P[11, i] * (qdd[i] if acc else 0.0)
        if P[12, i] != 0.0 or P[13, i] != 0.0:
            t += friction_resistance(qd[i] if vel else 0.0, P[12, i], P[13, i], P[14, i])
        tau[i] = t


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def rnea(P, g, Org, E, qd, qdd, W, tau):
    """Recursive Newton-Euler in the plane: tau (n,) = M qdd + h + g - tau_f(qd), M with the armature
    and tau_f the joint friction (rows 11-14 of the table: :mod:`dynshape.dynamics.friction`); scratch
    W (3, n). Each joint's friction and armature are added only where non-zero."""
    newton_euler(P, g, Org, E, qd, qdd, True, True, W, tau)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def subst_row(L, X, r):
    """:func:`~dynshape.dynamics.lane_math.chol_subst` on row r of X (R, n) in place, without a view."""
    n = L.shape[0]
    for i in range(n):
        s = X[r, i]
        for k in range(i):
            s -= L[i, k] * X[r, k]
        X[r, i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = X[r, i]
        for k in range(i + 1, n):
            s -= L[k, i] * X[r, k]
        X[r, i] = s / L[i, i]


@njit(cache=True, nogil=True, error_model="numpy")
def fd(P, g, Org, E, qd, tau, M, W, qdd):
    """qdd (n,) for torque tau (n,), the kinematics Org, E already computed; scratch M, W (3, n)."""
    n = qd.shape[0]
    newton_euler(P, g, Org, E, qd, qdd, True, False, W, qdd)  # h(q, qd): qdd not read
    for i in range(n):
        qdd[i] = tau[i] - qdd[i]
    mass(P, Org, E, M)
    chol(M)
    chol_subst(M, qdd)


@njit(cache=True, nogil=True, error_model="numpy")
def u_max(P, Org, E, J, M, X, u):
    """u_max (2,) of J M^-1 (no in-plane gravity); returns sigma_1 / sigma_2.

    Scratch M (left holding the Cholesky factor of M(q)) and X (2, n) (left holding J M^-1).
    """
    n = J.shape[1]
    mass(P, Org, E, M)
    chol(M)
    for r in range(2):
        for i in range(n):
            X[r, i] = J[r, i]
        subst_row(M, X, r)
    return u_of(X, u)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=False, forceinline=True)
def u_of(X, u):
    """Top left singular vector u (2,) of X (2, n) in closed form, canonical sign (largest-magnitude
    component positive); returns sigma_1 / sigma_2."""
    n = X.shape[1]
    a = 0.0
    b = 0.0
    c = 0.0
    for i in range(n):
        a += X[0, i] * X[0, i]
        b += X[0, i] * X[1, i]
        c += X[1, i] * X[1, i]
    psi = 0.5 * math.atan2(2.0 * b, a - c)
    u[0] = math.cos(psi)  # >= 0, as psi lies in [-pi/2, pi/2]
    u[1] = math.sin(psi)
    if abs(u[1]) > abs(u[0]) and u[1] < 0.0:
        u[0] = -u[0]
        u[1] = -u[1]
    half = 0.5 * (a - c)
    lam1 = 0.5 * (a + c) + math.sqrt(half * half + b * b)
    lam2 = (a * c - b * b) / lam1 if lam1 > 0.0 else 0.0
    if lam2 <= 0.0:
        return np.inf
    return math.sqrt(lam1 / lam2)


# -- compiled batch loops ------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy")
def _position_batch(P, tip, q, out):
    n = q.shape[1]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    for k in range(q.shape[0]):
        kin(P, tip, q[k], Org, E)
        out[k, 0] = Org[n, 0]
        out[k, 1] = Org[n, 1]


@njit(cache=True, nogil=True, error_model="numpy")
def _jacobian_batch(P, tip, q, out):
    n = q.shape[1]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    for k in range(q.shape[0]):
        kin(P, tip, q[k], Org, E)
        jac(tip, Org, out[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _mass_batch(P, q, out):
    n = q.shape[1]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    tip = np.zeros(3)
    for k in range(q.shape[0]):
        kin(P, tip, q[k], Org, E)
        mass(P, Org, E, out[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _rnea_batch(P, g, q, qd, qdd, out):
    n = q.shape[1]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    W = np.empty((4, n))
    tip = np.zeros(3)
    for k in range(q.shape[0]):
        kin(P, tip, q[k], Org, E)
        rnea(P, g, Org, E, qd[k], qdd[k], W, out[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _fd_batch(P, g, q, qd, tau, out):
    n = q.shape[1]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    M = np.empty((n, n))
    W = np.empty((4, n))
    tip = np.zeros(3)
    for k in range(q.shape[0]):
        kin(P, tip, q[k], Org, E)
        fd(P, g, Org, E, qd[k], tau[k], M, W, out[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _u_max_batch(P, tip, q, u, ratio):
    n = q.shape[1]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    J = np.empty((2, n))
    M = np.empty((n, n))
    X = np.empty((2, n))
    for k in range(q.shape[0]):
        kin(P, tip, q[k], Org, E)
        jac(tip, Org, J)
        ratio[k] = u_max(P, Org, E, J, M, X, u[k])
