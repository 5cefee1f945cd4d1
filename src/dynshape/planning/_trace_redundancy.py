"""How :mod:`dynshape.planning.trace` chooses the redundancy coordinate r(sigma) along a path: the
candidate configurations on a grid of r at stations along the path, their costs (the u_max-tangent
angle or the manipulability), the dynamic programme (Viterbi) that picks one smooth chain, the refinement
of each station, minimum-norm IK integrated along the path, and the start and free-joint choices.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import axis_angle
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError
from dynshape.model import Arm
from dynshape.path import PathRequest
from dynshape.planning.ik import NumericalIK, default_ik
from dynshape.planning.self_motion import sampling_box

Array = NDArray[np.float64]


def stations(arm: Arm, dyn: Dynamics, path: PathRequest, sigma: Array, free: int, grid: int
              ) -> tuple[Array, Array, Array]:
    """Candidate configurations (S, B, G, n) on a grid of r (G,) per station and branch (NaN where
    unreachable or outside the limits), and the tangents (S, m)."""
    lo, hi = sampling_box(arm)
    rs = np.linspace(lo[free], hi[free], grid)
    pts, tangents = path.at_length(sigma)
    out = []
    for p in pts:
        ik = default_ik(arm, p) if free == 0 else NumericalIK(arm, p, free_joint=free)
        rows = np.array([ik.solve_sweep(rs, b) for b in range(ik.n_branches)])
        ok = np.all(np.isfinite(rows), axis=-1)
        ok &= np.all((rows >= arm.lower_limits - 1e-12) & (rows <= arm.upper_limits + 1e-12), axis=-1)
        rows[~ok] = np.nan
        out.append(rows)
    return np.array(out), tangents, rs


def node_costs(dyn: Dynamics, Q: Array, tangents: Array, method: str) -> Array:
    """Station cost (S, B, G): sin^2 of the u_max-tangent angle, or -log manipulability."""
    S, B, G, n = Q.shape
    flat = Q.reshape(-1, n)
    ok = np.all(np.isfinite(flat), axis=1)
    cost = np.full(flat.shape[0], np.inf)
    if method == "shaped":
        u, _ = dyn.u_max(flat[ok])
        tang = np.repeat(tangents, B * G, axis=0)[ok]
        cost[ok] = np.sin(axis_angle(u, tang)) ** 2
    else:
        J = dyn.jacobian(flat[ok])
        w = np.sqrt(np.maximum(np.linalg.det(J @ np.swapaxes(J, 1, 2)), 1e-300))
        cost[ok] = -np.log(w)
    return cost.reshape(S, B, G)


def viterbi(Q: Array, cost: Array, smoothness: float, window: int) -> tuple[int, Array]:
    """The branch and grid index per station (S,) of least total cost (module docs)."""
    S, B, G, _ = Q.shape
    best_total, best = np.inf, (0, np.zeros(S, dtype=int))
    for b in range(B):
        acc = cost[0, b].copy()
        back = np.zeros((S, G), dtype=int)
        for k in range(1, S):
            new = np.full(G, np.inf)
            arg = np.zeros(G, dtype=int)
            for d in range(-window, window + 1):
                src = np.arange(G) - d
                valid = (src >= 0) & (src < G)
                cand = np.full(G, np.inf)
                jump = np.sum((Q[k, b, valid] - Q[k - 1, b, src[valid]]) ** 2, axis=-1)
                cand[valid] = acc[src[valid]] + smoothness * (S - 1) * np.where(np.isnan(jump), np.inf, jump)
                better = cand < new
                new[better], arg[better] = cand[better], src[better]
            acc = new + cost[k, b]
            back[k] = arg
        end = int(np.argmin(acc))
        if acc[end] < best_total:
            idx = np.zeros(S, dtype=int)
            idx[-1] = end
            for k in range(S - 1, 0, -1):
                idx[k - 1] = back[k, idx[k]]
            best_total, best = float(acc[end]), (b, idx)
    if not np.isfinite(best_total):
        raise InfeasibleError("no continuous motion of the arm follows the whole path inside its joint "
                              "limits (a point out of reach on every branch, or a limit in the way)")
    return best


def refine(arm: Arm, dyn: Dynamics, path: PathRequest, sigma: Array, tangents: Array, r0: Array,
            step: float, method: str, free: int, branch: int) -> Array:
    """Each station's r (S,) moved to the zero of the angle (shaped) or the manipulability maximum
    within one grid step of the programme's choice."""
    out = r0.copy()
    pts, _ = path.at_length(sigma)
    local = np.linspace(-step, step, 41)
    for k, (p, r) in enumerate(zip(pts, r0)):
        ik = default_ik(arm, p) if free == 0 else NumericalIK(arm, p, free_joint=free)
        rs = r + local
        rows = ik.solve_sweep(rs, branch)
        inside = (rows >= arm.lower_limits) & (rows <= arm.upper_limits)
        ok = np.all(np.isfinite(rows), axis=1) & np.all(inside, axis=1)
        if not ok[20]:
            continue
        if method == "shaped":
            u, _ = dyn.u_max(np.where(ok[:, None], rows, rows[20]))
            tg = tangents[k]
            u = u * np.where(u @ tg < 0, -1.0, 1.0)[:, None]
            e = u[:, 0] * tg[1] - u[:, 1] * tg[0] if tg.size == 2 else np.linalg.norm(np.cross(u, tg), axis=1)
            e = np.where(ok, e, np.nan)
            if tg.size == 2:
                flips = np.flatnonzero((np.sign(e[1:]) != np.sign(e[:-1])) & np.isfinite(e[1:] + e[:-1]))
                if flips.size:
                    i = flips[np.argmin(np.abs(flips - 20))]
                    out[k] = rs[i] - e[i] * (rs[i + 1] - rs[i]) / (e[i + 1] - e[i])
                    continue
            out[k] = rs[int(np.nanargmin(np.abs(e)))]
        else:
            J = dyn.jacobian(np.where(ok[:, None], rows, rows[20]))
            w = np.where(ok, np.linalg.det(J @ np.swapaxes(J, 1, 2)), -np.inf)
            out[k] = rs[int(np.argmax(w))]
    return out


def min_norm(arm: Arm, dyn: Dynamics, path: PathRequest, q0: Array, steps: int) -> tuple[Array, Array]:
    """Minimum-norm IK along the path from ``q0``: (sigma (steps+1,), q (steps+1, n))."""
    sigma = np.linspace(0.0, path.length, steps + 1)
    h = sigma[1] - sigma[0]

    def f(q: Array, s: float) -> Array:
        _, tg = path.at_length(s)
        return np.linalg.pinv(dyn.jacobian(q)) @ tg[0]

    qs = [q0.copy()]
    q = q0.copy()
    for s in sigma[:-1]:
        k1 = f(q, s)
        k2 = f(q + 0.5 * h * k1, s + 0.5 * h)
        k3 = f(q + 0.5 * h * k2, s + 0.5 * h)
        k4 = f(q + h * k3, s + h)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        p, _ = path.at_length(s + h)
        for _ in range(3):  # back onto the path, minimum-norm
            q = q + np.linalg.pinv(dyn.jacobian(q)) @ (p[0] - dyn.position(q))
        qs.append(q.copy())
    return sigma, np.array(qs)


def start_of_greatest_manipulability(arm: Arm, dyn: Dynamics, path: PathRequest, free: int,
                                      grid: int = 361) -> Array:
    """The configuration of greatest manipulability on the path's first point (r on a grid)."""
    Q, _, _ = stations(arm, dyn, path, np.zeros(1), free, grid)
    cost = node_costs(dyn, Q, np.zeros((1, arm.m)), "manipulability")
    if not np.any(np.isfinite(cost)):
        raise InfeasibleError(f"no configuration inside the joint limits reaches the path's first point "
                              f"{np.round(path.at_length(0.0)[0][0], 4).tolist()} m with "
                              f"{arm.joint_names[free]} as the redundancy coordinate (try another free "
                              "joint)")
    b, g = np.unravel_index(int(np.argmin(cost[0])), cost[0].shape)
    return Q[0, b, g]


def choose_free_joint(arm: Arm, dyn: Dynamics, path: PathRequest) -> int:
    """The first joint whose angle, as the redundancy coordinate, reaches the path's first point."""
    for j in range(arm.n):
        try:
            start_of_greatest_manipulability(arm, dyn, path, j, grid=37)
        except InfeasibleError:
            continue
        return j
    raise InfeasibleError("no configuration inside the joint limits reaches the path's first point "
                          f"{np.round(path.at_length(0.0)[0][0], 4).tolist()} m")
