"""Straight-line code of one chain's forward dynamics, constants folded: the text that
:mod:`dynshape.dynamics.chain_gen` compiles for the Monte Carlo.

The algorithm is the one of :mod:`dynshape.dynamics.chain_lanes` (world-frame recursive Newton-Euler
for the bias torque, the composite-rigid-body algorithm for M; here M = U^T D U without square roots
where the lane kernels take Cholesky's), run here once in Python on
tracing values: a :class:`_Var` stands for a per-lane quantity and every operation on one emits a
line of code, while a model constant stays a float, so that products with the model's zeros and
ones, sums with its zeros and the base's frame (at rest, identity rotation) vanish from the text.
The result is one lane's whole forward dynamics as straight-line code: in a loop over the lanes it
keeps every intermediate in registers (the lane kernels store each joint's ~40 quantities to the
scratch and read them back), which is most of its gain; the folding removes about a fifth of the
operations of a chain like the UR5 (axes along the frames' axes, diagonal inertias).

Each joint's frame is first turned (a constant rotation Ra with Ra z = axis, :func:`turned_chain`)
so that its axis is its own z: the joint's rotation is Rz(q). Revolute joints only (a chain with a
prismatic joint keeps the lane kernels). Lengths in [m], angles in [rad].
"""

from __future__ import annotations

import numpy as np

__all__ = ["fd_lines", "turned_chain"]


def _aligning(axis: np.ndarray) -> np.ndarray:
    """A rotation Ra (3, 3) with Ra z = axis (unit), exact zeros and ones for an axis along a coordinate
    axis: columns x' = e x axis / |e x axis| (e the coordinate axis least aligned with it), axis x x',
    axis."""
    z = np.asarray(axis, dtype=float)
    e = np.zeros(3)
    e[int(np.argmin(np.abs(z)))] = 1.0
    x = np.cross(e, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def turned_chain(chain: tuple, tip: np.ndarray) -> tuple | None:
    """(C (n, 3, 3) the rotation from the parent's turned frame to the joint's at q = 0, t (n, 3) the
    joint's origin in the parent's turned frame [m], com (n, 3) [m] and inertia (n, 3, 3) [kg m^2] in
    the turned frame, tip (4,): joint and the task point in its turned frame [m]) of the chain tuple
    (:meth:`~dynshape.dynamics.chain.ChainParameters.lanes`) and its task point (joint, x, y, z);
    ``None`` when a joint is prismatic."""
    kind, Rp, pp, axis, _, com, Ic, _ = chain
    if np.any(kind != 0):
        return None
    n = kind.size
    ra = [_aligning(axis[i]) for i in range(n)]
    C, t = np.empty((n, 3, 3)), np.empty((n, 3))
    c2, I2 = np.empty((n, 3)), np.empty((n, 3, 3))
    for i in range(n):
        prev = np.eye(3) if i == 0 else ra[i - 1]
        C[i] = prev.T @ Rp[i] @ ra[i]
        t[i] = prev.T @ pp[i]
        c2[i] = ra[i].T @ com[i]
        I2[i] = ra[i].T @ Ic[i] @ ra[i]
        I2[i] = 0.5 * (I2[i] + I2[i].T)
    tj = int(tip[0])
    return C, t, c2, I2, np.concatenate([[tip[0]], ra[tj].T @ np.asarray(tip[1:4], dtype=float)])


class _Var:
    """A per-lane value: the name of the line that computes it."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name


class _Tape:
    """The emitted lines and the arithmetic on floats (constants, folded) and :class:`_Var`."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def new(self, expr: str) -> _Var:
        name = f"t{len(self.lines)}"
        self.lines.append(f"{name} = {expr}")
        return _Var(name)

    @staticmethod
    def text(a) -> str:
        return a.name if isinstance(a, _Var) else repr(float(a))

    def add(self, a, b):
        if not isinstance(a, _Var) and not isinstance(b, _Var):
            return a + b
        if not isinstance(a, _Var) and a == 0.0:
            return b
        if not isinstance(b, _Var) and b == 0.0:
            return a
        return self.new(f"{self.text(a)} + {self.text(b)}")

    def sub(self, a, b):
        if not isinstance(a, _Var) and not isinstance(b, _Var):
            return a - b
        if a is b:  # x - x: exactly 0 for every finite x (a joint's offset from itself)
            return 0.0
        if not isinstance(b, _Var) and b == 0.0:
            return a
        if not isinstance(a, _Var) and a == 0.0:
            return self.new(f"-{b.name}")
        return self.new(f"{self.text(a)} - {self.text(b)}")

    def mul(self, a, b):
        if not isinstance(a, _Var) and not isinstance(b, _Var):
            return a * b
        for x, y in ((a, b), (b, a)):
            if not isinstance(x, _Var):
                if x == 0.0:
                    return 0.0
                if x == 1.0:
                    return y
                if x == -1.0:
                    return self.new(f"-{y.name}")
        return self.new(f"{self.text(a)} * {self.text(b)}")

    def dot(self, xs, ys):
        acc = 0.0
        for x, y in zip(xs, ys):
            acc = self.add(acc, self.mul(x, y))
        return acc

    def cross(self, a, b):
        return (self.sub(self.mul(a[1], b[2]), self.mul(a[2], b[1])),
                self.sub(self.mul(a[2], b[0]), self.mul(a[0], b[2])),
                self.sub(self.mul(a[0], b[1]), self.mul(a[1], b[0])))

    def vadd(self, a, b):
        return tuple(self.add(x, y) for x, y in zip(a, b))

    def vsub(self, a, b):
        return tuple(self.sub(x, y) for x, y in zip(a, b))

    def scale(self, s, a):
        return tuple(self.mul(s, x) for x in a)

    def matvec(self, M, v):
        return tuple(self.dot(M[r], v) for r in range(3))


def _frames(tp: _Tape, turned: tuple, q: list, upto: int):
    """World rotation R (3x3 nested), origin o and axis z of joints 0..upto, from the base at rest."""
    C, tt = turned[0], turned[1]
    R = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    o = (0.0, 0.0, 0.0)
    out = []
    for i in range(upto + 1):
        on = tp.vadd(o, tp.matvec(R, [float(x) for x in tt[i]]))
        A = tuple(tuple(tp.dot(R[r], [float(C[i, k, c]) for k in range(3)]) for c in range(3))
                  for r in range(3))
        sc = tp.new(f"_sincos({q[i].name})")
        s, c = tp.new(f"{sc.name}[0]"), tp.new(f"{sc.name}[1]")
        R = tuple((tp.add(tp.mul(A[r][0], c), tp.mul(A[r][1], s)),
                   tp.sub(tp.mul(A[r][1], c), tp.mul(A[r][0], s)), A[r][2]) for r in range(3))
        o = on
        out.append((R, o, (A[0][2], A[1][2], A[2][2])))
    return out


def fd_lines(chain: tuple, turned: tuple, grav: np.ndarray) -> tuple[list[str], list[str], list[str]]:
    """Lines computing qdd from ``q{i}``, ``v{i}`` (qd) and ``u{i}`` (the torque) of the chain's n joints,
    the n output expressions (armature on M's diagonal, the joint friction, as a call
    ``_res(v, b, f, v_s)``, off the torque; :mod:`dynshape.dynamics.friction`) and the three of the task
    point (turned[4]) [m], from the same frames."""
    mass, drive = chain[4], chain[7]
    com, Ic = turned[2], turned[3]
    n = mass.size
    tp = _Tape()
    q, qd, tau = ([_Var(f"{c}{i}") for i in range(n)] for c in "qvu")
    frames = _frames(tp, turned, q, n - 1)
    R, o, _ = frames[int(turned[4][0])]
    tip = tp.vadd(o, tp.matvec(R, [float(x) for x in turned[4][1:4]]))
    o, w, al, a = (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, tuple(-float(x) for x in grav)
    body = []
    for i in range(n):  # velocities, accelerations at qdd = 0, each body's force and moment
        R, on, z = frames[i]
        r = tp.vsub(on, o)
        ac = tp.vadd(a, tp.vadd(tp.cross(al, r), tp.cross(w, tp.cross(w, r))))
        al = tp.vadd(al, tp.scale(qd[i], tp.cross(w, z)))
        w = tp.vadd(w, tp.scale(qd[i], z))
        e = tp.matvec(R, [float(x) for x in com[i]])
        f = tp.scale(float(mass[i]), tp.vadd(ac, tp.vadd(tp.cross(al, e), tp.cross(w, tp.cross(w, e)))))
        B = [[tp.dot(R[r_], [float(Ic[i, k, c]) for k in range(3)]) for c in range(3)] for r_ in range(3)]
        Iw = [[None] * 3 for _ in range(3)]
        for r_ in range(3):
            for c in range(r_, 3):
                Iw[r_][c] = Iw[c][r_] = tp.dot(B[r_], R[c])
        nn = tp.vadd(tp.matvec(Iw, al), tp.cross(w, tp.matvec(Iw, w)))
        body.append((on, z, e, f, nn, Iw, float(mass[i])))
        o, a = on, ac
    F, N, h, mc = (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0
    Jc = [[0.0] * 3 for _ in range(3)]
    below = None
    rhs, p, L = [None] * n, [None] * n, [None] * n
    for i in range(n - 1, -1, -1):  # forces and the composite bodies, tip to base
        on, z, e, f, nn, Iw, m = body[i]
        d = tp.vsub(below, on) if below is not None else (0.0, 0.0, 0.0)
        N = tp.vadd(N, tp.vadd(nn, tp.vadd(tp.cross(e, f), tp.cross(d, F))))
        F = tp.vadd(F, f)
        rhs[i] = tp.sub(tau[i], tp.dot(z, N))
        dg = tp.add(tp.add(tp.mul(2.0, tp.dot(d, h)), tp.mul(mc, tp.dot(d, d))), tp.mul(m, tp.dot(e, e)))
        Jn = [[None] * 3 for _ in range(3)]
        for r_ in range(3):
            for c in range(r_, 3):
                x = tp.sub(dg if r_ == c else 0.0, tp.add(tp.mul(d[r_], h[c]), tp.mul(h[r_], d[c])))
                x = tp.sub(x, tp.mul(mc, tp.mul(d[r_], d[c])))
                x = tp.add(Jc[r_][c], tp.add(x, tp.sub(Iw[r_][c], tp.mul(m, tp.mul(e[r_], e[c])))))
                Jn[r_][c] = Jn[c][r_] = x
        Jc = Jn
        h = tuple(tp.add(tp.add(h[k], tp.mul(mc, d[k])), tp.mul(m, e[k])) for k in range(3))
        mc += m
        p[i], L[i] = tp.cross(z, h), tp.matvec(Jc, z)
        below = on
    # M[i][j] = z_i . (L_j + (o_j - o_i) x p_j) in Pluecker form: (z_i, o_i x z_i) . (L_j + o_j x p_j, p_j)
    M = [[None] * n for _ in range(n)]
    mom = [tp.cross(body[i][0], body[i][1]) for i in range(n - 1)]
    for j in range(n):
        M[j][j] = tp.dot(body[j][1], L[j])
        if j > 0:
            Nj = tp.vadd(L[j], tp.cross(body[j][0], p[j]))
            for i in range(j):
                M[i][j] = tp.add(tp.dot(body[i][1], Nj), tp.dot(mom[i], p[j]))
    for i in range(n):
        arm, b, fc, vs = (float(x) for x in drive[i])
        M[i][i] = tp.add(M[i][i], arm)
        if b != 0.0 or fc != 0.0:
            rhs[i] = tp.sub(rhs[i], tp.new(f"_res({qd[i].name}, {b!r}, {fc!r}, {vs!r})"))
    # M = U^T D U (U unit upper triangular), without square roots: T[k][i] = D_k U[k][i], 1 / D_j kept
    U, T, inv = [[None] * n for _ in range(n)], [[None] * n for _ in range(n)], [None] * n
    for j in range(n):
        x = M[j][j]
        for k in range(j):
            x = tp.sub(x, tp.mul(T[k][j], U[k][j]))
        inv[j] = tp.new(f"1.0 / {tp.text(x)}")
        for i in range(j + 1, n):
            x = M[j][i]
            for k in range(j):
                x = tp.sub(x, tp.mul(T[k][j], U[k][i]))
            T[j][i], U[j][i] = x, tp.mul(x, inv[j])
    y = [None] * n
    for j in range(n):
        x = rhs[j]
        for k in range(j):
            x = tp.sub(x, tp.mul(U[k][j], y[k]))
        y[j] = x
    out = [None] * n
    for j in range(n - 1, -1, -1):
        x = tp.mul(y[j], inv[j])
        for k in range(j + 1, n):
            x = tp.sub(x, tp.mul(U[j][k], out[k]))
        out[j] = x
    return tp.lines, [tp.text(x) for x in out], [tp.text(x) for x in tip]
