"""Phase 2's and the braking's RK4 for planar chains, the dynamics written out in their loops.

:mod:`dynshape.planning._integrators` keeps the same kernels through the helpers of
:mod:`dynshape.dynamics.planar` (``kin``, ``mass``, ``newton_euler``, ``chol``, ...), as the tests'
reference: these take the same steps with the same arithmetic, bit for bit (tested). Why: a call of a
numba function, even one LLVM inlines (``forceinline``), takes and drops a reference to each array it
is passed (numba's atomic ``NRT_incref``/``NRT_decref``); with some twenty array arguments per
derivative that was half of each kernel's time (perf: the braking 3.6 against 1.7 ms, phase 2's path
2.7 against 1.5 ms on the reference arm). Inlining the helpers in numba's IR instead was slower still.
Inputs are trusted float64 arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.friction import friction_resistance
from dynshape.dynamics.lane_math import rk4_increment
from dynshape.planning._events import first_event, hermite

__all__ = ["brake_rk4", "path_rk4"]

_OPT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_OPT)
def path_rk4(P, tip, g, q0, p_h, u_t, k_s, c_p, r_max, lo, hi, h, max_steps, Y, F):
    """Integrate phase 2 from rest at q0 with step h [s] for at most max_steps steps.

    Fills Y, F (max_steps + 1, 2n) with the states and their derivatives on the grid; returns
    (number of grid rows used, end time [s], index of the event that stopped it, -1 for time).
    The last row is the state at the event.
    :func:`~dynshape.planning._integrators.path_rk4_reference`'s steps bit for bit, the derivative
    (``_path_rhs``: kinematics, u_max, Newton-Euler, the solve) and the event values written out once
    in the loop over the stages.
    """
    n = q0.shape[0]
    ns = 2 * n
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    J = np.empty((2, n))
    M = np.empty((n, n))
    X = np.empty((2, n))
    W = np.empty((3, n))
    u = np.empty(2)
    acc = np.empty(n)
    y0 = np.empty(ns)
    f0 = np.empty(ns)
    y1 = np.empty(ns)
    f1 = np.empty(ns)
    K = np.empty((4, ns))  # the stages' slopes: f0, k2, k3, k4
    tmp = np.empty(ns)
    ev0 = np.empty(1 + 2 * n)
    ev1 = np.empty(1 + 2 * n)
    evm = np.empty(1 + 2 * n)
    tj = int(tip[0])
    for i in range(n):
        y0[i] = q0[i]
        y0[n + i] = 0.0
    k = 0
    start = True
    while k < max_steps:
        # st: -1 the start's derivative (the first step only), 0..2 the RK4 stages, 3 the step's end,
        # 4 the event's point (only where an event fell inside the step)
        event = -1
        s_event = 0.0
        for st in range(-1, 5):
            if st == -1:
                if not start:
                    continue
                for i in range(ns):
                    tmp[i] = y0[i]
            elif st < 3:
                c = h if st == 2 else 0.5 * h
                for i in range(ns):
                    tmp[i] = y0[i] + c * K[st, i]
            elif st == 3:
                for i in range(ns):
                    y1[i] = y0[i] + rk4_increment(h, K[0, i], K[1, i], K[2, i], K[3, i])
                    tmp[i] = y1[i]
            else:
                if event < 0:
                    break
                hermite(y0, f0, y1, f1, h, s_event, tmp)
            # -- the derivative at tmp (_path_rhs written out) -----------------------------------
            ang = 0.0
            ox = 0.0
            oy = 0.0
            px = 0.0
            py = 0.0
            cc = 1.0
            ss = 0.0
            for i in range(n):
                lx = P[8, 0] if i == 0 else P[1, i - 1]
                ly = P[9, 0] if i == 0 else P[2, i - 1]
                ox += cc * lx - ss * ly
                oy += ss * lx + cc * ly
                ang += P[0, i] + tmp[i]
                Org[i, 0] = ox
                Org[i, 1] = oy
                cc, ss = math.cos(ang), math.sin(ang)
                E[i, 0] = cc * P[3, i] - ss * P[4, i]
                E[i, 1] = ss * P[3, i] + cc * P[4, i]
                if i == tj:
                    px = ox + cc * tip[1] - ss * tip[2]
                    py = oy + ss * tip[1] + cc * tip[2]
            Org[n, 0] = px
            Org[n, 1] = py
            for kk in range(n):
                if kk <= tj:
                    J[0, kk] = -(Org[n, 1] - Org[kk, 1])
                    J[1, kk] = Org[n, 0] - Org[kk, 0]
                else:
                    J[0, kk] = 0.0
                    J[1, kk] = 0.0
            for kk in range(n):
                for j in range(kk, n):
                    a_ = 0.0
                    for b in range(j, n):
                        cx = Org[b, 0] + E[b, 0]
                        cy = Org[b, 1] + E[b, 1]
                        a_ += P[5, b] * ((cx - Org[kk, 0]) * (cx - Org[j, 0])
                                         + (cy - Org[kk, 1]) * (cy - Org[j, 1]))
                        a_ += P[10, b]
                    if j == kk:
                        a_ += P[11, kk]
                    M[kk, j] = a_
                    M[j, kk] = a_
            for j in range(n):
                d = M[j, j]
                for kk in range(j):
                    d -= M[j, kk] * M[j, kk]
                d = math.sqrt(d)
                M[j, j] = d
                for i in range(j + 1, n):
                    s2 = M[i, j]
                    for kk in range(j):
                        s2 -= M[i, kk] * M[j, kk]
                    M[i, j] = s2 / d
            for r in range(2):
                for i in range(n):
                    X[r, i] = J[r, i]
                for i in range(n):
                    s2 = X[r, i]
                    for kk in range(i):
                        s2 -= M[i, kk] * X[r, kk]
                    X[r, i] = s2 / M[i, i]
                for i in range(n - 1, -1, -1):
                    s2 = X[r, i]
                    for kk in range(i + 1, n):
                        s2 -= M[kk, i] * X[r, kk]
                    X[r, i] = s2 / M[i, i]
            sa = 0.0
            sb = 0.0
            sc = 0.0
            for i in range(n):
                sa += X[0, i] * X[0, i]
                sb += X[0, i] * X[1, i]
                sc += X[1, i] * X[1, i]
            psi = 0.5 * math.atan2(2.0 * sb, sa - sc)
            u[0] = math.cos(psi)
            u[1] = math.sin(psi)
            if abs(u[1]) > abs(u[0]) and u[1] < 0.0:
                u[0] = -u[0]
                u[1] = -u[1]
            offx = p_h[0] - Org[n, 0]
            offy = p_h[1] - Org[n, 1]
            if math.sqrt(offx * offx + offy * offy) > 1e-9:
                x = u[0] * offx + u[1] * offy
            else:
                x = u[0] * u_t[0] + u[1] * u_t[1]
            fs = -k_s if x >= 0.0 else k_s
            # h(q, qd) by Newton-Euler (velocities, no accelerations)
            w = 0.0
            al = 0.0
            ax = -g[0]
            ay = -g[1]
            for i in range(n):
                if i > 0:
                    dx = Org[i, 0] - Org[i - 1, 0]
                    dy = Org[i, 1] - Org[i - 1, 1]
                    ax += -al * dy - w * w * dx
                    ay += al * dx - w * w * dy
                w += tmp[n + i]
                al += 0.0
                W[2, i] = al
                m = P[5, i]
                W[0, i] = m * (ax - al * E[i, 1] - w * w * E[i, 0])
                W[1, i] = m * (ay + al * E[i, 0] - w * w * E[i, 1])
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
                t = mom
                if P[11, i] != 0.0:
                    t += P[11, i] * 0.0
                if P[12, i] != 0.0 or P[13, i] != 0.0:
                    t += friction_resistance(tmp[n + i], P[12, i], P[13, i], P[14, i])
                acc[i] = t
            for i in range(n):
                acc[i] = -c_p[i] * tmp[n + i] + (J[0, i] * u[0] + J[1, i] * u[1]) * fs - acc[i]
            for i in range(n):
                s2 = acc[i]
                for kk in range(i):
                    s2 -= M[i, kk] * acc[kk]
                acc[i] = s2 / M[i, i]
            for i in range(n - 1, -1, -1):
                s2 = acc[i]
                for kk in range(i + 1, n):
                    s2 -= M[kk, i] * acc[kk]
                acc[i] = s2 / M[i, i]
            # -- the derivative's destination, the event values -------------------------------------
            if st == -1 or st == 4:
                dst = f0 if st == -1 else f1
                for i in range(n):
                    dst[i] = tmp[n + i]
                    dst[n + i] = acc[i]
            elif st < 3:
                for i in range(n):
                    K[st + 1, i] = tmp[n + i]
                    K[st + 1, n + i] = acc[i]
            else:
                for i in range(n):
                    f1[i] = tmp[n + i]
                    f1[n + i] = acc[i]
            if st == 4:
                for i in range(ns):
                    Y[k + 1, i] = tmp[i]
                    F[k + 1, i] = f1[i]
                return k + 2, (k + s_event) * h, event
            if st == -1 or st == 3:  # planar_events written out, at q of y0 or y1
                src = y0 if st == -1 else y1
                ev = ev0 if st == -1 else ev1
                ang = 0.0
                ox = 0.0
                oy = 0.0
                px = 0.0
                py = 0.0
                cc = 1.0
                ss = 0.0
                for i in range(n):
                    lx = P[8, 0] if i == 0 else P[1, i - 1]
                    ly = P[9, 0] if i == 0 else P[2, i - 1]
                    ox += cc * lx - ss * ly
                    oy += ss * lx + cc * ly
                    ang += P[0, i] + src[i]
                    cc, ss = math.cos(ang), math.sin(ang)
                    if i == tj:
                        px = ox + cc * tip[1] - ss * tip[2]
                        py = oy + ss * tip[1] + cc * tip[2]
                dx = px - p_h[0]
                dy = py - p_h[1]
                ev[0] = math.sqrt(dx * dx + dy * dy) - r_max
                for j in range(n):
                    ev[1 + 2 * j] = hi[j] - src[j]
                    ev[2 + 2 * j] = src[j] - lo[j]
            if st == -1:
                for i in range(ns):
                    Y[0, i] = y0[i]
                    F[0, i] = f0[i]
                    K[0, i] = f0[i]
                start = False
            if st == 3:
                change = False
                for e in range(ev0.shape[0]):
                    a_, b_ = ev0[e], ev1[e]
                    if (a_ >= 0.0 and b_ <= 0.0) or (a_ <= 0.0 and b_ >= 0.0):
                        change = True
                if change:
                    seg = (P, tip, p_h, r_max, lo, hi, Org, E, y0, f0, y1, f1, h)
                    event, s_event = first_event(ev0, ev1, False, seg, None, tmp, evm)
        for i in range(ns):
            Y[k + 1, i] = y1[i]
            F[k + 1, i] = f1[i]
            y0[i] = y1[i]
            f0[i] = f1[i]
            K[0, i] = f1[i]
        for e in range(ev0.shape[0]):
            ev0[e] = ev1[e]
        k += 1
    return max_steps + 1, max_steps * h, -1


@njit(**_OPT)
def brake_rk4(P, tip, g, comp, q0, qd0, c_b, limits, dt, n_sub, speed_tol, max_periods, Y, hold):
    """Brake from (q0, qd0) until the task speed at a grid sample is below speed_tol [m/s].

    The brake torque compensates gravity when ``comp`` (:func:`brake_torque`).
    Y (max_periods + 1, 2n) receives the grid states, hold (max_periods, n) the period averages
    of the brake torque; RK4 with n_sub sub-steps per period dt [s]. Returns the number of grid
    samples (the last one slow enough), or -1 if the arm is still moving after max_periods.

    :func:`brake_rk4_reference`'s steps bit for bit, with the planar dynamics (``kin``, ``newton_euler``,
    ``mass``, ``chol``, ``chol_subst`` of :mod:`dynshape.dynamics.planar`) written out in the loop: a
    call of those helpers, even inlined by LLVM, takes and drops a reference to each array argument
    (numba's atomic ``NRT_incref``/``NRT_decref``, some twenty per derivative), which was half of the
    braking's time (measured: 3.6 against 1.7 ms for the reference arm's braking).
    """
    n = q0.shape[0]
    Org = np.empty((n + 1, 2))
    E = np.empty((n, 2))
    M = np.empty((n, n))
    W = np.empty((3, n))
    q, qd, held = np.empty(n), np.empty(n), np.empty(n)
    qs, vs = np.empty(n), np.empty(n)
    v = np.empty((4, n))
    a = np.empty((4, n))
    tau = np.empty((4, n))
    t1, a1 = np.empty(n), np.empty(n)
    h = dt / n_sub
    for i in range(n):
        Y[0, i] = q0[i]
        Y[0, n + i] = qd0[i]
    for k in range(max_periods + 1):
        # the task speed at Y[k] (kinematics with the task point, Jacobian J q')
        ang = 0.0
        ox = 0.0
        oy = 0.0
        tj = int(tip[0])
        px = 0.0
        py = 0.0
        c = 1.0
        s = 0.0
        for i in range(n):
            lx = P[8, 0] if i == 0 else P[1, i - 1]
            ly = P[9, 0] if i == 0 else P[2, i - 1]
            ox += c * lx - s * ly
            oy += s * lx + c * ly
            ang += P[0, i] + Y[k, i]
            Org[i, 0] = ox
            Org[i, 1] = oy
            c, s = math.cos(ang), math.sin(ang)
            if i == tj:
                px = ox + c * tip[1] - s * tip[2]
                py = oy + s * tip[1] + c * tip[2]
        vx = 0.0
        vy = 0.0
        for i in range(n):
            if i <= tj:
                vx += -(py - Org[i, 1]) * Y[k, n + i]
                vy += (px - Org[i, 0]) * Y[k, n + i]
        if math.sqrt(vx * vx + vy * vy) < speed_tol:
            return k + 1
        if k == max_periods:
            break
        for i in range(n):
            q[i] = Y[k, i]
            qd[i] = Y[k, n + i]
            held[i] = 0.0
        for _ in range(n_sub):
            for i in range(n):
                qs[i] = q[i]
                vs[i] = qd[i]
            for st in range(4):
                for i in range(n):
                    v[st, i] = vs[i]
                # kinematics (no task point)
                ang = 0.0
                ox = 0.0
                oy = 0.0
                c = 1.0
                s = 0.0
                for i in range(n):
                    lx = P[8, 0] if i == 0 else P[1, i - 1]
                    ly = P[9, 0] if i == 0 else P[2, i - 1]
                    ox += c * lx - s * ly
                    oy += s * lx + c * ly
                    ang += P[0, i] + qs[i]
                    Org[i, 0] = ox
                    Org[i, 1] = oy
                    c, s = math.cos(ang), math.sin(ang)
                    E[i, 0] = c * P[3, i] - s * P[4, i]
                    E[i, 1] = s * P[3, i] + c * P[4, i]
                # two Newton-Euler passes: g(q) (comp) into t1, then h(q, qd) into a1
                for pas in range(2):
                    vel = pas == 1
                    if not vel and not comp:
                        continue
                    w = 0.0
                    al = 0.0
                    ax = -g[0]
                    ay = -g[1]
                    for i in range(n):
                        if i > 0:
                            dx = Org[i, 0] - Org[i - 1, 0]
                            dy = Org[i, 1] - Org[i - 1, 1]
                            ax += -al * dy - w * w * dx
                            ay += al * dx - w * w * dy
                        w += vs[i] if vel else 0.0
                        al += 0.0
                        W[2, i] = al
                        m = P[5, i]
                        W[0, i] = m * (ax - al * E[i, 1] - w * w * E[i, 0])
                        W[1, i] = m * (ay + al * E[i, 0] - w * w * E[i, 1])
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
                        t = mom
                        if P[11, i] != 0.0:
                            t += P[11, i] * 0.0
                        if P[12, i] != 0.0 or P[13, i] != 0.0:
                            t += friction_resistance(vs[i] if vel else 0.0, P[12, i], P[13, i],
                                                     P[14, i])
                        if vel:
                            a1[i] = t
                        else:
                            t1[i] = t
                for i in range(n):  # the brake torque, saturated
                    tt = t1[i] - c_b[i] * vs[i] if comp else -c_b[i] * vs[i]
                    t1[i] = min(max(tt, -limits[i]), limits[i])
                for i in range(n):
                    a1[i] = t1[i] - a1[i]
                # M by composite sums, its Cholesky factor, the solve
                for kk in range(n):
                    for j in range(kk, n):
                        acc = 0.0
                        for b in range(j, n):
                            cx = Org[b, 0] + E[b, 0]
                            cy = Org[b, 1] + E[b, 1]
                            acc += P[5, b] * ((cx - Org[kk, 0]) * (cx - Org[j, 0])
                                             + (cy - Org[kk, 1]) * (cy - Org[j, 1]))
                            acc += P[10, b]
                        if j == kk:
                            acc += P[11, kk]
                        M[kk, j] = acc
                        M[j, kk] = acc
                for j in range(n):
                    d = M[j, j]
                    for kk in range(j):
                        d -= M[j, kk] * M[j, kk]
                    d = math.sqrt(d)
                    M[j, j] = d
                    for i in range(j + 1, n):
                        s2 = M[i, j]
                        for kk in range(j):
                            s2 -= M[i, kk] * M[j, kk]
                        M[i, j] = s2 / d
                for i in range(n):
                    s2 = a1[i]
                    for kk in range(i):
                        s2 -= M[i, kk] * a1[kk]
                    a1[i] = s2 / M[i, i]
                for i in range(n - 1, -1, -1):
                    s2 = a1[i]
                    for kk in range(i + 1, n):
                        s2 -= M[kk, i] * a1[kk]
                    a1[i] = s2 / M[i, i]
                for i in range(n):
                    a[st, i] = a1[i]
                    tau[st, i] = t1[i]
                if st < 3:
                    cc = h if st == 2 else 0.5 * h
                    for i in range(n):
                        qs[i] = q[i] + cc * v[st, i]
                        vs[i] = qd[i] + cc * a[st, i]
            for i in range(n):
                q[i] += rk4_increment(h, v[0, i], v[1, i], v[2, i], v[3, i])
                qd[i] += rk4_increment(h, a[0, i], a[1, i], a[2, i], a[3, i])
                held[i] += rk4_increment(h, tau[0, i], tau[1, i], tau[2, i], tau[3, i])
        for i in range(n):
            Y[k + 1, i] = q[i]
            Y[k + 1, n + i] = qd[i]
            hold[k, i] = held[i] / dt
    return -1
