"""One RK4 step of a general serial chain for a block of lanes, all stage state in the chain's scratch.

Classical RK4 with the forward dynamics of :mod:`dynshape.dynamics.chain_lanes`: the stage
states, slopes and torques live in columns 71-81 of each joint's row of the flat scratch (one base
pointer, constant offsets), so every loop over the lanes vectorises. As MuJoCo's RK4 does it:
controls held over the step, the damper ``-clip(damping * qd, -limits, limits)`` re-evaluated at
every stage for the braking lanes (the brake's C_b, not the joint's own viscous friction, which
with the Coulomb term and the armature is part of the forward dynamics: the chain tuple's ``drive``,
:mod:`dynshape.dynamics.friction`). With the chain's own compiled step
(:mod:`dynshape.dynamics.chain_gen`: the whole step in one loop over the lanes; mc_parts measures it
against the lane kernels) the stages run there, else here on the lane kernels' forward dynamics. The
step in [s], torques in [N m].
"""

from __future__ import annotations

from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_gen import address as _address
from dynshape.dynamics.chain_lanes import NC, fd_core
from dynshape.dynamics.chain_lanes import PITCH as _P
from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import rk4_lane_increment as _increment

__all__ = ["rk4_chain"]

_Q, _QD, _B = 62, 63, 64  # the forward dynamics' inputs (q, qd, tau) and output (qdd)
_X, _V, _U = 71, 72, 73  # the state at the start of the step, the held torque
_KQ, _KV = 74, 78  # slopes of q (74-77) and qd (78-81) of the four stages
# the compiled step's own columns (dynshape.dynamics.chain_gen): the step's end, the braking flag, the
# damper's C_b and limit (lanes 0, 1), the task point of the start (row 1)
_XN, _VN, _BRK, _DL, _TIP = 78, 79, 80, 81, 65


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _stage(W, nl, i, st, h, brk, c, lim):
    """Joint i's inputs of stage st (0-3) from the previous stage's slopes; its torque with the damper."""
    R = W[(i + 1) * NC * _P:(i + 2) * NC * _P]
    a = 0.0 if st == 0 else (h if st == 3 else 0.5 * h)
    pq, pv = (_KQ + st - 1) * _P if st > 0 else _X * _P, (_KV + st - 1) * _P if st > 0 else _X * _P
    kq = (_KQ + st) * _P
    if st > 0:
        for ln in range(nl):
            R[(_KV + st - 1) * _P + ln] = R[_B * _P + ln]  # the previous stage's qdd
    for ln in range(nl):
        qs = R[_X * _P + ln] + a * R[pq + ln]
        vs = R[_V * _P + ln] + a * R[pv + ln]
        R[_Q * _P + ln] = qs
        R[_QD * _P + ln] = vs
        R[kq + ln] = vs
        R[_B * _P + ln] = R[_U * _P + ln] + brk[ln] * min(max(-c * vs, -lim), lim)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _tip_of_stage(W, tip, nl, out):
    """The task point (x, y, z) [m] of lanes [0, nl) into out (3, L) from the frames the first stage's
    forward dynamics left in the scratch (those of the step's start): tip = (joint, x, y, z), the point
    in that joint's frame, as :func:`~dynshape.dynamics.chain_lanes.chain_tip` computes it, without its
    second pass of the kinematics."""
    tj = int(tip[0])
    t0, t1, t2 = tip[1], tip[2], tip[3]
    Wb = W[(tj + 1) * NC * _P:(tj + 2) * NC * _P]
    for r in range(3):
        for ln in range(nl):
            out[r, ln] = (Wb[(9 + r) * _P + ln] + Wb[3 * r * _P + ln] * t0
                          + Wb[(3 * r + 1) * _P + ln] * t1 + Wb[(3 * r + 2) * _P + ln] * t2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST, forceinline=True)
def _fd_stage(chain, W, M, nl, n, lanes, st, tip, pos):
    """The lane kernels' forward dynamics of stage st, and the task point after the first."""
    fd_core(chain, W, M, nl, n, lanes)
    if st == 0 and pos is not None:
        _tip_of_stage(W, tip, nl, pos)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def rk4_chain(chain, h, x, v, base, brk, damping, limits, nl, S, Mm, lanes=None, tip=None, pos=None,
              gen=None):
    """One RK4 step of length h [s] in place on lanes [0, nl) of x, v (n, L); base (n, L) held torque,
    brk (L,) 1.0 for braking lanes. S from :func:`~dynshape.dynamics.chain_lanes.chain_scratch`,
    Mm (n, n, L); ``lanes``: each lane's own plant (:data:`~dynshape.dynamics.chain_lanes.LANE_ROWS`)
    or ``None``. With ``pos`` (3, L), the task point ``tip`` (joint, x, y, z) of the start state x
    [m] too, read off the first stage's kinematics (:func:`_tip_of_stage`). ``gen``: the chain's own
    compiled step, a 1-tuple (:func:`dynshape.dynamics.chain_gen.compiled`), used in place of the
    lane kernels when ``lanes`` is None, or ``None``."""
    n = x.shape[0]
    W = S.reshape(S.size)
    M = Mm.reshape(Mm.size)
    if gen is not None:
        if lanes is None:
            _gen_step(gen, h, x, v, base, brk, damping, limits, nl, W, pos)
            return
    for i in range(n):
        R = W[(i + 1) * NC * _P:(i + 2) * NC * _P]
        for ln in range(nl):
            R[_X * _P + ln] = x[i, ln]
            R[_V * _P + ln] = v[i, ln]
            R[_U * _P + ln] = base[i, ln]
    for st in range(4):
        for i in range(n):
            _stage(W, nl, i, st, h, brk, damping[i], limits[i])
        _fd_stage(chain, W, M, nl, n, lanes, st, tip, pos)
    for i in range(n):
        R = W[(i + 1) * NC * _P:(i + 2) * NC * _P]
        for ln in range(nl):
            R[(_KV + 3) * _P + ln] = R[_B * _P + ln]
        for ln in range(nl):
            R[_X * _P + ln] += _increment(h, R[_KQ * _P + ln], R[(_KQ + 1) * _P + ln], R[(_KQ + 2) * _P + ln],
                                          R[(_KQ + 3) * _P + ln])
            R[_V * _P + ln] += _increment(h, R[_KV * _P + ln], R[(_KV + 1) * _P + ln], R[(_KV + 2) * _P + ln],
                                          R[(_KV + 3) * _P + ln])
        for ln in range(nl):
            x[i, ln] = R[_X * _P + ln]
            v[i, ln] = R[_V * _P + ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _gen_step(gen, h, x, v, base, brk, damping, limits, nl, W, pos):
    """The RK4 step on the chain's own compiled step (:func:`dynshape.dynamics.chain_gen.source`: the stages,
    the forward dynamics, the weighed slopes and the task point of the start in one loop over the lanes):
    its inputs into the scratch's columns, the step's end (and the task point into pos) out of them."""
    n = x.shape[0]
    for i in range(n):
        R = W[(i + 1) * NC * _P:(i + 2) * NC * _P]
        R[_DL * _P] = damping[i]
        R[_DL * _P + 1] = limits[i]
        for ln in range(nl):
            R[_X * _P + ln] = x[i, ln]
            R[_V * _P + ln] = v[i, ln]
            R[_U * _P + ln] = base[i, ln]
    R1 = W[NC * _P:2 * NC * _P]
    for ln in range(nl):
        R1[_BRK * _P + ln] = brk[ln]
    gen[0](_address(W), nl, h)
    for i in range(n):
        R = W[(i + 1) * NC * _P:(i + 2) * NC * _P]
        for ln in range(nl):
            x[i, ln] = R[_XN * _P + ln]
            v[i, ln] = R[_VN * _P + ln]
    if pos is not None:
        for r in range(3):
            for ln in range(nl):
                pos[r, ln] = R1[(_TIP + r) * _P + ln]
