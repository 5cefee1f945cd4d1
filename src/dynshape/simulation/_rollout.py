"""The compiled rollout of :mod:`dynshape.simulation.numba_engine`: batched RK4 of a serial chain.

Trials are processed in blocks of ``LANES``: every per-trial quantity is an array (..., LANES) with
the trial innermost, and each arithmetic statement is a loop over the lanes, so LLVM turns it into
SIMD code. Two forward-dynamics paths share the block loop:

- ``planar``: a planar chain of three joints (every joint revolute about its own z axis, every
  placement a rotation about z: the reference arm), whose whole RK4 step is unrolled on scalars in
  one loop over the lanes (:mod:`dynshape.simulation._planar3_rk4`), sin/cos from
  :func:`dynshape.dynamics.lane_math.sincos`, a branch-free polynomial that vectorises (libm's does not).
- ``general``: any serial chain of revolute or prismatic joints (axes, placements and inertias of
  the Pinocchio model; :mod:`dynshape.dynamics.chain_lanes`): world-frame recursive Newton-Euler for h,
  the composite-rigid-body algorithm for M, Cholesky, vectorised over the lanes, with the whole RK4
  step in one flat scratch (:mod:`dynshape.simulation._chain_rk4`). Planar chains of other lengths
  take it too.

Both paths read the joint friction and armature from the chain's own arrays (the planar table's
rows 11-14, the chain tuple's ``drive``; :mod:`dynshape.dynamics.friction`): they belong to the
forward dynamics, not to the recorded torque, which is the actuators' (nominal plus noise, or the
brake's damper).

A block keeps what its steps record in a lane-major record of ``ROWS`` steps (:mod:`._slots`) and
writes it out to the trial-major results once per ``ROWS`` steps; the 3-joint step fills its slot
(torque, task point, limit check) in the same loop over the lanes as the step itself.

A feedback controller (the ``ctl`` argument, :mod:`._feedback_lanes`) measures and commands at each control
sample in the block loop and reaches the steps through their noise row; ``None`` (open loop) drops it.

All angles in [rad], lengths in [m], torques in [N m]. Compiled with ``cache=True``; one signature
per function and path (:func:`rollout_chunk`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_lanes import chain_scratch, chain_tip
from dynshape.dynamics.lane_math import FAST as _FAST
from dynshape.dynamics.lane_math import LANES
from dynshape.simulation._chain_rk4 import rk4_chain
from dynshape.simulation._feedback_lanes import command as _command
from dynshape.simulation._feedback_lanes import measure as _measure
from dynshape.simulation._feedback_lanes import scaled_rows as _scaled_rows
from dynshape.simulation._planar3_rk4 import brake_step_planar3 as _brake_step_planar3
from dynshape.simulation._planar3_rk4 import step_planar3 as _step_planar3
from dynshape.simulation._planar3_rk4 import tip_planar3 as _tip_planar3
from dynshape.simulation._rng import fill_lanes as _fill_lanes
from dynshape.simulation._rng import seed_lane as _seed_lane
from dynshape.simulation._rng import seed_stream as _seed_stream
from dynshape.simulation._slots import flat as _flat
from dynshape.simulation._slots import nonfinite as _nonfinite
from dynshape.simulation._slots import slot_rows
from dynshape.simulation._slots import store_fence as _store_fence
from dynshape.simulation._slots import stream_store as _stream

#: Plant steps whose records a block of lanes gathers before writing them out (:mod:`._slots`).
ROWS = 8


# -- the integrator --------------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _stage_torque(base, brk, damping, limits, qd, out, nl):
    n = base.shape[0]
    for i in range(n):
        c, lim = damping[i], limits[i]
        for ln in range(nl):
            out[i, ln] = base[i, ln] + brk[ln] * min(max(-c * qd[i, ln], -lim), lim)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _plant_step(chain, dt, hsub, sub, braking, x, v, base, brk, damping, limits, nl, S, Mm, xa, va, x0, v0,
                lanes=None, tip=None, pos=None, gen=None):
    """One plant step of dt [s] of lanes [0, nl) of x, v (n, L) of the general chain (``lanes``: each lane's
    own plant, or ``None``); ``braking`` lanes have brk = 1. With ``pos`` (3, L), the task point ``tip``
    of the start state too (from the first RK4 call's first stage, which starts there). ``gen``: the
    chain's compiled RK4 step (:func:`~._chain_rk4.rk4_chain`) or ``None``.

    With none braking, one RK4 step; else ``sub`` substeps of hsub [s] for the braking lanes, while the
    others (when the block is mixed) keep their single step. xa, va, x0, v0 (n, L) scratch.
    """
    n = x.shape[0]
    if braking == 0:
        rk4_chain(chain, dt, x, v, base, brk, damping, limits, nl, S, Mm, lanes, tip, pos, gen)
        return
    mixed = braking < nl
    if mixed:
        for i in range(n):
            for ln in range(nl):
                x0[i, ln] = x[i, ln]
                v0[i, ln] = v[i, ln]
        rk4_chain(chain, dt, x, v, base, brk, damping, limits, nl, S, Mm, lanes, tip, pos, gen)
        for i in range(n):
            for ln in range(nl):
                xa[i, ln] = x[i, ln]
                va[i, ln] = v[i, ln]
                x[i, ln] = x0[i, ln]
                v[i, ln] = v0[i, ln]
    if not mixed:  # the first substep starts at the step's start
        rk4_chain(chain, hsub, x, v, base, brk, damping, limits, nl, S, Mm, lanes, tip, pos, gen)
    for _ in range(sub - 1 if not mixed else sub):
        rk4_chain(chain, hsub, x, v, base, brk, damping, limits, nl, S, Mm, lanes, None, None, gen)
    if mixed:
        for i in range(n):
            for ln in range(nl):
                if brk[ln] == 0.0:
                    x[i, ln] = xa[i, ln]
                    v[i, ln] = va[i, ln]


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _chain_step(chain, dt, sub, braking, cur, nxt, rows, hold, damping, limits, lower, upper, tip, record, nl,
                work, lanes=None):
    """One plant step of the general chain from slot ``cur`` of the lane record into slot ``nxt``: the
    damped torque, the task point when ``record``, the step (:func:`_plant_step`; ``braking`` lanes
    have the damper flag), the limit check. work = (states (7, n, L), S, Mm) scratch of the step and
    the chain's compiled RK4 step or ``None`` (``gen`` of :func:`rollout_chunk`)."""
    n = hold.shape[0]
    X, S, Mm, gen = work
    x, v, base, xa, va, x0, v0 = X[0], X[1], X[2], X[3], X[4], X[5], X[6]
    brk = cur[rows.brk]
    for i in range(n):
        for ln in range(nl):
            x[i, ln] = cur[rows.q + i, ln]
            v[i, ln] = cur[rows.qd + i, ln]
            base[i, ln] = cur[rows.noise + i, ln] + (1.0 - brk[ln]) * hold[i]
    _stage_torque(base, brk, damping, limits, v, cur[rows.tau:rows.tau + n], nl)
    hsub = dt / sub
    if record:  # the task point of x, read off the step's first stage
        _plant_step(chain, dt, hsub, sub, braking, x, v, base, brk, damping, limits, nl, S, Mm, xa, va, x0,
                    v0, lanes, tip, cur[rows.pos:rows.pos + 3], gen)
    else:
        _plant_step(chain, dt, hsub, sub, braking, x, v, base, brk, damping, limits, nl, S, Mm, xa, va, x0,
                    v0, lanes, None, None, gen)
    for i in range(n):
        for ln in range(nl):
            nxt[rows.q + i, ln] = x[i, ln]
            nxt[rows.qd + i, ln] = v[i, ln]
    crossed = nxt[rows.crossed]
    for ln in range(nl):
        crossed[ln] = cur[rows.crossed, ln]
    _mark_crossing(x, lower, upper, nl, crossed)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _set_brake(start, b0, nl, s, period, brk):
    """brk[ln] = 1.0 for the lanes [0, nl) of the block from trial b0 braking in step s (from control
    sample start[b0 + ln] on), else 0.0; the number of braking lanes."""
    braking = 0
    for ln in range(nl):
        on = 1.0 if s >= start[b0 + ln] * period else 0.0
        brk[ln] = on
        braking += int(on)
    return braking


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _tip(P3, chain, tip, x, nl, W, S, out):
    """The task point (x, y, z) of lanes [0, nl) of the joint positions x (n, L) into out (3, L) [m]."""
    if P3 is not None:
        _tip_planar3(P3, tip, x, nl, W, out)
    if chain is not None:
        chain_tip(chain, tip, x, nl, S, out)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _flush_tau(Y, rows, s0, count, b0, nl, out_tau):
    """out_tau[b0 + ln, s0 + t] = the torques of slot t < count of the lane record Y (T + 1, C, L)."""
    _, steps, n = out_tau.shape
    flat = _flat(out_tau)
    for ln in range(nl):
        o = ((b0 + ln) * steps + s0) * n
        for t in range(count):
            for j in range(n):
                _stream(flat, o + t * n + j, Y[t, rows.tau + j, ln])


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _flush_state(Y, rows, s0, count, period, axes, b0, nl, out_q, out_qd, out_pos, bad):
    """q, qd and the task point's coordinates ``axes`` of the slots t < count of Y (T + 1, C, L) whose
    step s0 + t starts a control sample, into row (s0 + t) / period of out_q, out_qd, out_pos; bad[ln]
    (L,) int64 becomes non-zero where lane ln's q or qd is not finite (the divergence check).

    The check is a pass of its own over the slots' rows, lane-contiguous (it vectorises), and the
    writes of each trial's rows a second pass without it: checked in the writing loop, each value's
    test was a read-modify-write of bad[ln] in memory: about 11 against 7 ns per trial-step for the
    flush alone on the reference arm's record."""
    _, K, n = out_q.shape
    m = axes.size
    fq, fqd, fpos = _flat(out_q), _flat(out_qd), _flat(out_pos)
    first, count_k = -1, 0  # the first sample slot and the number of samples
    for t in range(count):
        if (s0 + t) % period == 0:
            if first < 0:
                first = t
            count_k += 1
            for r in range(rows.q, rows.qd + n):
                for ln in range(nl):
                    bad[ln] |= _nonfinite(Y[t, r, ln])
    if count_k == 0:
        return
    k0 = (s0 + first) // period
    for ln in range(nl):
        row = (b0 + ln) * K + k0
        for i in range(count_k):
            t, k = first + i * period, row + i
            for j in range(n):
                _stream(fq, k * n + j, Y[t, rows.q + j, ln])
                _stream(fqd, k * n + j, Y[t, rows.qd + j, ln])
            for a in range(m):
                _stream(fpos, k * m + a, Y[t, rows.pos + axes[a], ln])


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _mark_crossing(x, lower, upper, nl, crossed):
    """crossed[ln] becomes > 0 once a joint of lane ln is outside [lower, upper] (the largest excess
    so far); branch-free so that the loop over the lanes vectorises. Finite bounds only: the kernel
    assumes no infinities."""
    n = x.shape[0]
    for i in range(n):
        lo, hi = lower[i], upper[i]
        for ln in range(nl):
            xi = x[i, ln]
            crossed[ln] = max(crossed[ln], max(lo - xi, xi - hi))


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def rollout_chunk(P3, g2, chain, grav, tip, axes, hold, noise, period, q0, qd0, start,
                  damping, limits, sub, dt, words, first, scale, spread, gain, lower, upper, out_q, out_qd,
                  out_pos, out_tau, out_crossed, plants=None, lanes=None, ctl=None, gen=None):
    """Roll out trials (B,) of ``hold`` (K, n) plus noise, S = (K - 1) * period plant steps.

    The path is the one of ``P3`` (the planar table of a 3-joint planar chain: the unrolled step) and
    ``chain`` (the general chain's arrays) that is not None: numba drops the branches of a None
    argument when it compiles (``if arg is not None`` on an argument typed None), so a run compiles
    only the path it uses, one signature per path.

    The noise is ``noise`` (B, S, n) [N m], or, when ``words`` is not empty, drawn here from trial b's
    ``rng = trial_generator(seed, first + b)`` (``words`` the seed's 32-bit words,
    :mod:`dynshape.simulation._rng`; ``noise`` is then unused), in the order of
    :meth:`dynshape.noise.NoiseModel.sample_parts`: first, when ``spread`` (n,) is not empty, the gain
    error ``delta = spread * rng.standard_normal(n)``; then per plant step s of control period k
    ``scale[r] * rng.standard_normal(n)``, r = k for a table ``scale`` (K - 1, n) of the held torque's
    standard deviations (signal-dependent noise), r = 0 for one row (white noise), nothing drawn for
    none (0, n). Not drawn here, the gain error is ``gain[b]`` when ``gain`` (B, n) has rows. The gain
    error scales the nominal command before the brake trigger: the step's noise gains
    ``(1 - brk) delta * hold[k]``.
    Trial b brakes from control sample ``start[b]`` (K - 1 = never): the nominal torque is replaced
    by the damper ``-clip(damping * qd, -limits, limits)`` and each plant step of ``dt`` [s] is
    split into ``sub`` RK4 substeps. Writes q, qd (B, K, n), the task point (B, K, m), the
    torque at the start of every plant step (B, S, n) (``out_tau`` (0, S, n): not recorded) and, in
    ``out_crossed`` (B,) uint8, bit 1 for a trial with a joint outside ``[lower, upper]`` (n,) [rad] or
    [m] (finite) after any plant step, bit 2 for one whose recorded q or qd is not finite.

    ``plants``: each trial's own plant (a model-error ensemble, docs/design.md §8), or ``None``: trial b
    simulates ``plants[b]``, on the planar path its planar table (B, PLANAR_ROWS, 3) (the dynamics'
    rows; the kinematics stay ``P3``'s), on the general one its bodies and joint dynamics (B, n,
    :data:`~dynshape.dynamics.chain_lanes.LANE_ROWS`); copied at the start of each block into ``lanes``,
    the block's lane-wise table (PLANAR_ROWS * 3 + 1, LANES) (its last row: whether a lane has joint
    dynamics) or (n, LANE_ROWS, LANES), given with it.

    ``ctl``: the feedback controller (:mod:`._feedback_lanes`, the law of
    :mod:`dynshape.control.controller`), or ``None`` (open loop, today's path): a tuple (gains (R, n,
    2n) K_k (R = 1: one for all samples), desired (K, 2n) x_d, mstd (2n,) the measurement's standard
    deviations, res (n,) the encoder resolution, rate (n,) the largest change of the command per
    control sample [N m], meas (B, K - 1, 2n) explicit standard-normal measurement draws (used in mode
    1), mwords (w,) uint64 the seed's words and mstream the stream's (mode 2: trial b draws from
    ``measurement_seed(seed, mfirst + b)``), ints (delay d, tracked periods, mfirst, rate limited,
    mode: 0 exact measurements, 1 explicit, 2 drawn)). At each control sample k < tracked the block
    measures and commands c_k; the steps of period k add ``(1 - brk) ((c_k - hold[k]) + delta c_k)`` to
    their noise row (the gain error then acts on the command), so the recorded torque is the applied one.

    ``gen``: the general chain's own compiled RK4 step, the 1-tuple of
    :func:`dynshape.dynamics.chain_gen.compiled` (used for the trials without a plant of their own), or
    ``None``: the lane kernels of :mod:`dynshape.dynamics.chain_lanes`.
    """
    batch, n = out_q.shape[0], out_q.shape[2]
    steps = out_tau.shape[1]
    keep_tau = out_tau.shape[0] > 0  # (0, S, n): the torque not recorded
    draw = words.size > 0
    srows = scale.shape[0]
    gdraw = draw and spread.size > 0
    has_gain = gdraw or (not draw and gain.shape[0] > 0)
    delta = np.zeros((n, LANES))  # the block's gain errors, lane ln in column ln
    rng = np.empty((4, LANES), dtype=np.uint64)  # lane ln's PCG64 state in column ln
    one = np.empty(4, dtype=np.uint64)
    pool = np.empty(4, dtype=np.uint64)
    ent = np.empty(words.size + 6, dtype=np.uint64)
    L, T = LANES, ROWS
    rows = slot_rows(n)
    Y = np.empty((T + 1, rows.size, L))  # the lane record of T steps and the state after them
    flat = _flat(Y)
    Z = np.empty(2 * rows.size * L)  # the 3-joint braking substeps' two slots
    S = np.empty((1, 1))
    Mm = np.empty((1, 1, 1))
    if chain is not None:
        S = chain_scratch(n, grav)
        Mm = np.empty((n, n, L))
    W = np.empty(L)  # the 3-joint task point's scratch
    bad = np.zeros(L, dtype=np.int64)  # the block's lanes with a state not finite
    work = (np.empty((7, n, L)), S, Mm, gen)
    if ctl is not None:  # the feedback's scratch: the block's commands, measurements and their ring
        gains, desired, mstd, res, rate, meas, mwords, mstream, ints = ctl
        delay, tracked, mfirst, limited, mode = ints[0], ints[1], ints[2], ints[3] != 0, ints[4]
        grows = gains.shape[0]
        cmd = np.empty((n, L))  # c_{k-1}, then c_k
        extra = np.zeros((n, L))  # (c_k - hold[k]) + delta c_k
        vbuf = np.zeros((2 * n, L))
        ring = np.empty((delay + 1, 2 * n, L))
        acc = np.empty(L)
        mrng = np.empty((4, L), dtype=np.uint64)
        ment = np.empty(mwords.size + mstream.size + 6, dtype=np.uint64)
    for b0 in range(0, batch, L):
        nl = min(L, batch - b0)
        if lanes is not None:  # the block's plants, lane-wise
            _, rp, cp = plants.shape
            for ln in range(nl):
                for r in range(rp):
                    for c in range(cp):
                        if P3 is not None:
                            lanes[r * cp + c, ln] = plants[b0 + ln, r, c]
                        if chain is not None:
                            lanes[r, c, ln] = plants[b0 + ln, r, c]
            if P3 is not None:  # whether any lane has joint dynamics (rows 11-13), once per block
                drive = 0.0
                for ln in range(nl):
                    for r in range(11, 14):
                        for c in range(cp):
                            drive = max(drive, abs(plants[b0 + ln, r, c]))
                lanes[rp * cp, 0] = drive
        for ln in range(nl):
            for i in range(n):
                Y[0, rows.q + i, ln] = q0[b0 + ln, i]
                Y[0, rows.qd + i, ln] = qd0[b0 + ln, i]
            Y[0, rows.crossed, ln] = 0.0
            if draw:
                _seed_lane(words, first + b0 + ln, one, pool, ent)
                for i in range(4):
                    rng[i, ln] = one[i]
            elif has_gain:
                for i in range(n):
                    delta[i, ln] = gain[b0 + ln, i]
        if gdraw:  # the gain error first, n draws per lane
            _fill_lanes(rng, spread, delta, nl)
        if ctl is not None:
            for ln in range(nl):
                if mode == 2:
                    _seed_stream(mwords, mfirst + b0 + ln, mstream, one, pool, ment)
                    for i in range(4):
                        mrng[i, ln] = one[i]
                for i in range(n):
                    cmd[i, ln] = hold[0, i]  # c_{-1}
        for s in range(steps):
            k = s // period
            t = s % T  # the slot of step s; slot 0 is step s0
            s0 = s - t
            cur, nxt = Y[t], Y[t + 1]
            brk = cur[rows.brk]
            braking = _set_brake(start, b0, nl, s, period, brk)
            if draw:
                if srows > 0:
                    _fill_lanes(rng, scale[k if srows > 1 else 0], cur[rows.noise:rows.noise + n], nl)
                else:
                    for i in range(n):
                        for ln in range(nl):
                            cur[rows.noise + i, ln] = 0.0
            else:
                for i in range(n):
                    for ln in range(nl):
                        cur[rows.noise + i, ln] = noise[b0 + ln, s, i]
            if ctl is not None:  # the command c_k, (1 + delta) on it, until the brake
                if s % period == 0:
                    if k < tracked:
                        if mode == 2:
                            _fill_lanes(mrng, mstd, vbuf, nl)
                        elif mode == 1:
                            _scaled_rows(meas, b0, k, mstd, vbuf, nl)
                        slot = k % (delay + 1)
                        _measure(cur, rows.q, rows.qd, vbuf, res, ring[slot], nl)
                        if k == 0:  # y_{j < 0} = y_0
                            for r in range(1, delay + 1):
                                ring[r] = ring[0]
                        _command(gains[k if grows > 1 else 0], desired[k], hold[k],
                                 ring[(k + 1) % (delay + 1)], rate, limited, cmd, acc, nl)
                    else:
                        for i in range(n):
                            for ln in range(nl):
                                cmd[i, ln] = hold[k, i]
                    for i in range(n):
                        hk = hold[k, i]
                        for ln in range(nl):
                            extra[i, ln] = (cmd[i, ln] - hk) + delta[i, ln] * cmd[i, ln]
                for i in range(n):
                    for ln in range(nl):
                        cur[rows.noise + i, ln] += (1.0 - brk[ln]) * extra[i, ln]
            elif has_gain:  # (1 + delta) on the nominal command, until the brake
                for i in range(n):
                    hk = hold[k, i]
                    for ln in range(nl):
                        cur[rows.noise + i, ln] += (1.0 - brk[ln]) * (delta[i, ln] * hk)
            if P3 is not None:
                Yt = flat[t * rows.size * L:]
                if braking == 0:
                    _step_planar3(P3, g2, dt, Yt, hold[k], damping, limits, lower, upper, tip, nl, lanes)
                else:
                    _brake_step_planar3(P3, g2, dt, sub, Yt, Z, hold[k], damping, limits, lower, upper, tip,
                                        nl, lanes)
            if chain is not None:
                _chain_step(chain, dt, sub, braking, cur, nxt, rows, hold[k], damping, limits, lower, upper,
                            tip, s % period == 0, nl, work, lanes)
            end = s == steps - 1
            if t == T - 1 or end:
                if end:  # the state after the last step is a sample too
                    _tip(P3, chain, tip, nxt[rows.q:rows.q + n], nl, W, S, nxt[rows.pos:rows.pos + 3])
                if keep_tau:
                    _flush_tau(Y, rows, s0, t + 1, b0, nl, out_tau)
                _flush_state(Y, rows, s0, t + 1 + int(end), period, axes, b0, nl, out_q, out_qd, out_pos, bad)
                for i in range(rows.size * L):  # the state after them starts the next T steps
                    flat[i] = flat[(t + 1) * rows.size * L + i]
        for ln in range(nl):
            out_crossed[b0 + ln] = (1 if Y[0, rows.crossed, ln] > 0.0 else 0) | (2 if bad[ln] != 0 else 0)
            bad[ln] = 0
    _store_fence()
