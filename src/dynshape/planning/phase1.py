"""Phase 1 (paper III-A): a hitting configuration whose u_max points along the hitting direction.

Two searches over the redundancy parameter ``r`` of a :class:`~dynshape.planning.ik.TargetIK`
(theta_1 on the reference arm), both keeping every configuration on the target:

- ``'random'`` — the paper's randomized search: start at a random ``r`` (and branch), move to the
  better neighbour ``r +- dr`` with ``dr = q / 25`` (q the deviation angle, the paper's
  "Delta theta_1 = q/25 deg"), restart at random when neither neighbour improves, stop below
  ``eps``. It keeps restarting after each success until ``runs`` searches have converged, so that
  it finds the solution families, not only one;
- ``'scan'`` — deterministic: the deviation on a grid of ``r`` on every branch, each local minimum
  refined by a bounded scalar minimisation; every minimum below ``eps`` is a solution family.

The deviation angle is sign-free: ``q = arccos |u_max . u_t|`` (computed by
:func:`~dynshape.analysis.axis_angle`, accurate for tiny angles). Every converged solution is
polished by the same refinement (so the result does not depend on where a search happened to
stop); the unpolished deviation is kept in the history. Choosing among families needs phase 2
and is done by the planner.

A third search covers any arm with r = n - m >= 1 redundancy coordinates:

- ``'manifold'`` — many seeded quasi-random configurations projected onto the target inside the
  joint limits (a sampling of the self-motion manifold), a Levenberg-Marquardt descent of the
  deviation from the best and most distinct of them in the null-space coordinates, and the
  converged configurations clustered into families (:mod:`dynshape.planning.self_motion`).

``'auto'`` (the default) is ``'scan'`` where the arm is the planar-3R closed-form case (or an
``ik`` is given) and ``'manifold'`` otherwise. A task with as many coordinates as the arm has
joints (r = 0) leaves nothing to search and is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from dynshape import paper
from dynshape.analysis import axis_angle
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.planning import _phase1_kernel as _kernel
from dynshape.planning import self_motion as sm
from dynshape.planning.ik import Planar2RIK, TargetIK, default_ik
from dynshape.validation import as_count, as_positive, as_vector

__all__ = [
    "METHODS",
    "HitFamily",
    "Phase1Result",
    "SearchHistory",
    "hitting_configurations",
]

Array = NDArray[np.float64]
METHODS = ("scan", "random", "manifold", "auto")
#: The paper's stopping threshold, 0.001 deg, in [rad].
DEFAULT_EPS = np.deg2rad(paper.EPS_DEG)


@dataclass(frozen=True)
class HitFamily:
    """One solution family: a configuration on the target with u_max along the hitting direction.

    Attributes: ``q`` (n,) [rad]; ``parameter`` r [rad] (NaN for the manifold search, which has
    no scalar parameter); ``branch`` (the family's index for the manifold search); ``deviation``
    [rad] between u_max and u_t; ``ratio`` sigma_1/sigma_2; ``within_limits``; ``found`` how many
    converged searches ended in this family (1 for the scan); ``spread`` the largest joint-space
    distance [rad] from ``q`` to another converged configuration of the family (0 when alone).
    """

    q: Array
    parameter: float
    branch: int
    deviation: float
    ratio: float
    within_limits: bool
    found: int = 1
    spread: float = 0.0

    def __post_init__(self) -> None:
        if self.q.ndim != 1:
            raise InvalidInputError(f"`q` must be a vector, got shape {self.q.shape}")


@dataclass(frozen=True)
class SearchHistory:
    """Every configuration a search visited, in order (for the paper's Fig. 5(a)).

    ``parameter`` (H,) [rad], ``branch`` (H,), ``q`` (H, n) [rad], ``deviation`` (H,) [rad],
    ``u_max`` (H, m), ``restart`` (H,) true where a new random start began.
    """

    parameter: Array
    branch: NDArray[np.int64]
    q: Array
    deviation: Array
    u_max: Array
    restart: NDArray[np.bool_]

    def __post_init__(self) -> None:
        h = self.parameter.shape[0]
        for name in ("branch", "q", "deviation", "u_max", "restart"):
            if getattr(self, name).shape[0] != h:
                raise InvalidInputError(f"`{name}` must have {h} rows")


@dataclass(frozen=True)
class Phase1Result:
    """Phase 1's answer: every family found, the search history, and the effort it took.

    ``method`` the search that ran (``'auto'`` resolved); ``families`` sorted by (branch,
    parameter), for the manifold search by ``q``; ``direction`` u_t (m,); ``iterations`` search
    steps (scan/random: each evaluates up to two configurations; manifold: descent steps);
    ``evaluations`` configurations whose u_max was evaluated; ``redundancy`` r = n - m.
    The manifold search's history holds every descent (``branch`` its index, ``parameter`` NaN,
    ``restart`` at each descent's start).
    """

    method: str
    target: Array
    direction: Array
    families: tuple[HitFamily, ...]
    history: SearchHistory
    iterations: int
    evaluations: int
    redundancy: int = 1


class _Objective:
    """Deviation of u_max from u_t at configurations on the target, counting evaluations."""

    def __init__(self, arm: Arm, ik: TargetIK, direction: Array, dyn: Dynamics | None = None) -> None:
        self.dyn = Dynamics(arm) if dyn is None else dyn
        self.ik, self.u_t, self.count = ik, direction, 0
        # the compiled refinement covers the planar closed form without in-plane gravity
        chain = self.dyn.planar_u_max
        self._compiled = None if chain is None or type(ik) is not Planar2RIK else (
            chain.table, chain.tip, ik.geometry, np.ascontiguousarray(ik.target, dtype=float),
            np.ascontiguousarray(direction, dtype=float))

    def at(self, r: float, branch: int, near: Array | None = None) -> tuple[Array, float, Array]:
        self.count += 1
        q = self.ik.solve(r, branch, near=near)
        if not np.all(np.isfinite(q)):
            return q, np.inf, np.full(len(self.u_t), np.nan)
        u, _ = self.dyn.u_max(q)
        return q, float(axis_angle(u, self.u_t)), u

    def sweep(self, rs: Array, branch: int) -> tuple[Array, Array, Array]:
        """(q (K, n), deviation (K,), u_max (K, m)) along the parameters ``rs`` (K,) on ``branch``."""
        self.count += rs.size
        q = self.ik.solve_sweep(rs, branch)
        ok = np.all(np.isfinite(q), axis=1)
        u = np.full((rs.size, len(self.u_t)), np.nan)
        dev = np.full(rs.size, np.inf)
        if np.any(ok):
            u[ok] = self.dyn.u_max(q[ok])[0]
            dev[ok] = axis_angle(u[ok], self.u_t)
        return q, dev, u

    def refine(self, lo: float, hi: float, branch: int, near: Array) -> tuple[float, Array, float]:
        """Minimise 1 - (u_max . u_t)^2 (smooth where the deviation is zero) over r in [lo, hi].

        SciPy's bounded minimiser to ``xatol`` 1e-12 (500 evaluations at most); compiled for the
        planar closed form (:mod:`dynshape.planning._phase1_kernel`, the same steps to rounding).
        """
        if self._compiled is not None:
            q = np.empty(3)
            r, dev, evaluations = _kernel.refine(*self._compiled, int(branch), float(lo), float(hi),
                                                 1e-12, 500, q)
            self.count += evaluations
            return float(r), q, float(dev)

        def f(r: float) -> float:
            _, dev, _ = self.at(r, branch, near)
            return np.sin(dev) ** 2 if np.isfinite(dev) else 4.0

        res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
        q, dev, _ = self.at(float(res.x), branch, near)
        return float(res.x), q, dev


def hitting_configurations(
    arm: Arm,
    target: ArrayLike,
    direction: ArrayLike,
    *,
    method: str = "auto",
    ik: TargetIK | None = None,
    eps: float = DEFAULT_EPS,
    step_ratio: float = 1.0 / 25.0,
    max_iterations: int = 20_000,
    runs: int = 8,
    grid_step: float = np.deg2rad(0.5),
    seed: int | np.random.Generator = 0,
    samples: int = 128,
    starts: int = 8,
    family_radius: float = 0.5,
) -> Phase1Result:
    """Find the hitting configurations of ``arm`` at ``target`` (m,) [m] for ``direction`` (m,).

    Parameters
    ----------
    method
        ``'scan'``, ``'random'``, ``'manifold'`` or ``'auto'`` (see the module docs).
    ik
        The redundancy parametrisation; default :func:`~dynshape.planning.ik.default_ik`.
    eps
        Stop threshold on the deviation angle in [rad] (default 0.001 deg).
    step_ratio
        Random search: neighbour step ``dr = step_ratio * q`` (the paper's 1/25).
    max_iterations
        Random search: cap on search steps, restarts included (the paper's i_max).
    runs
        Random search: converged searches to collect before stopping.
    grid_step
        Scan: grid spacing of ``r`` in [rad]; both methods polish a solution within this
        distance of where the search stopped.
    seed
        Random and manifold search: seed or ``np.random.Generator``.
    samples
        Manifold search: quasi-random configurations projected onto the target.
    starts
        Manifold search: descents, from the best-aligned samples at least ``family_radius``
        apart.
    family_radius
        Manifold search: configurations closer than this [rad] in joint space (continuous
        joints modulo 2 pi) belong to one family (single linkage).

    Raises
    ------
    InvalidInputError
        Unknown ``method`` or bad numbers.
    InfeasibleError
        No redundancy (n == m); no configuration within ``eps`` (within the iteration cap for the
        random search); no configuration on the target within the joint limits (manifold).
    """
    p_h = as_vector("target", target, arm.m)
    d = as_vector("direction", direction, arm.m)
    if np.linalg.norm(d) == 0:
        raise InvalidInputError("`direction` must be non-zero")
    return _hitting_configurations(
        arm, p_h, d / np.linalg.norm(d), method=method, ik=ik, eps=eps, step_ratio=step_ratio,
        max_iterations=max_iterations, runs=runs, grid_step=grid_step, seed=seed, samples=samples,
        starts=starts, family_radius=family_radius)


def _hitting_configurations(
    arm: Arm, p_h: Array, u_t: Array, *, method: str = "auto", ik: TargetIK | None = None,
    eps: float = DEFAULT_EPS, step_ratio: float = 1.0 / 25.0, max_iterations: int = 20_000, runs: int = 8,
    grid_step: float = np.deg2rad(0.5), seed: int | np.random.Generator = 0, samples: int = 128,
    starts: int = 8, family_radius: float = 0.5, dyn: Dynamics | None = None,
) -> Phase1Result:
    """:func:`hitting_configurations` for a target ``p_h`` (m,) [m] and a unit direction ``u_t``
    (m,) already checked (a :class:`~dynshape.planning.request.HitRequest`'s); ``dyn`` the arm's
    :class:`~dynshape.dynamics.Dynamics` where the caller has one."""
    if method not in METHODS:
        raise InvalidInputError(f"unknown phase-1 method '{method}'; choose one of {', '.join(METHODS)}")
    eps = as_positive("eps", eps)
    if arm.n == arm.m:
        axes = "".join("xyz"[a] for a in arm.task_axes)
        fewer = (f"a task of fewer axes (`task_axes`, e.g. {tuple(arm.task_axes[: arm.m - 1])}) would "
                 f"leave {arm.n - arm.m + 1} redundancy coordinate(s)" if arm.m > 1
                 else "an arm with more joints would")
        raise InfeasibleError(
            f"the task of {arm.m} coordinates ({axes}) leaves no redundancy on a {arm.n}-joint arm: "
            "its configurations at the target are isolated, so phase 1 cannot turn u_max toward the "
            f"hitting direction; {fewer}"
        )
    if method == "auto":
        if ik is None and arm.n == 3 and arm.m == 2:  # default_ik's closed-form case, built once here
            ik = default_ik(arm, p_h)
            method = "scan" if isinstance(ik, Planar2RIK) else "manifold"
            ik = ik if method == "scan" else None
        else:
            method = "scan" if ik is not None else "manifold"
    if method == "manifold":
        if ik is not None:
            raise InvalidInputError("`ik` applies to the 'scan' and 'random' methods only")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        return _manifold(arm, p_h, u_t, eps, rng, as_count("samples", samples),
                         as_count("starts", starts), as_positive("family_radius", family_radius), dyn)
    obj = _Objective(arm, default_ik(arm, p_h) if ik is None else ik, u_t, dyn)
    if method == "scan":
        found, hist, iters = _scan(obj, as_positive("grid_step", grid_step), eps)
    else:
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        found, hist, iters = _random(
            obj, rng, eps, as_positive("step_ratio", step_ratio),
            as_count("max_iterations", max_iterations), as_count("runs", runs),
            as_positive("grid_step", grid_step),
        )
    families = _families(arm, obj, found)
    if not families:
        where = f"within {iters} iterations" if method == "random" else "on any branch"
        raise InfeasibleError(
            f"phase 1 found no configuration at target {np.round(p_h, 4).tolist()} m whose u_max "
            f"is within {np.rad2deg(eps):g} deg of the direction {np.round(u_t, 4).tolist()} "
            f"{where} (best deviation {np.rad2deg(np.min(hist.deviation, initial=np.inf)):.3g} deg)"
        )
    return Phase1Result(method, p_h, u_t, families, hist, iters, obj.count, arm.n - arm.m)


class _Recorder:
    """The configurations a search visits, collected block by block (a scan adds a branch at once)."""

    def __init__(self) -> None:
        self.blocks: list[tuple[Array, NDArray[np.int64], Array, Array, Array, NDArray[np.bool_]]] = []

    def add(self, r: float, b: int, q: Array, dev: float, u: Array, restart: bool) -> None:
        self.extend(np.array([r]), b, q[None], np.array([dev]), u[None], restart)

    def extend(self, r: Array, b: int, q: Array, dev: Array, u: Array, restart: bool) -> None:
        """Record parameters ``r`` (K,) on branch ``b`` with their q (K, n), deviation (K,), u (K, m)."""
        self.blocks.append((r, np.full(r.size, b, dtype=np.int64), q, dev, u, np.full(r.size, restart)))

    def history(self, n: int, m: int) -> SearchHistory:
        if not self.blocks:
            z = np.zeros(0)
            return SearchHistory(z, z.astype(np.int64), np.zeros((0, n)), z, np.zeros((0, m)),
                                 z.astype(bool))
        r, b, q, dev, u, rs = (np.concatenate(parts) for parts in zip(*self.blocks))
        return SearchHistory(r, b, q, dev, u, rs)


def _scan(obj: _Objective, step: float, eps: float) -> tuple[list, SearchHistory, int]:
    lo, hi = obj.ik.bounds
    grid = np.linspace(lo, hi, max(3, int(np.ceil((hi - lo) / step)) + 1))
    rec, found = _Recorder(), []
    for b in range(obj.ik.n_branches):
        qs, devs, us = obj.sweep(grid, b)
        finite = np.isfinite(devs)
        rec.extend(grid[finite], b, qs[finite], devs[finite], us[finite], False)
        beside = np.concatenate([[np.inf], devs, [np.inf]])  # the neighbours' deviations
        for i in np.flatnonzero(finite & (devs <= beside[:-2]) & (devs <= beside[2:])):
            r, q, dev = obj.refine(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)], b, qs[i])
            if dev < eps:
                found.append((r, b, q, dev))
    n, m = obj.ik.arm.n, obj.ik.arm.m
    return found, rec.history(n, m), grid.size * obj.ik.n_branches


def _random(
    obj: _Objective, rng: np.random.Generator, eps: float, ratio: float, cap: int, runs: int,
    polish: float,
) -> tuple[list, SearchHistory, int]:
    lo, hi = obj.ik.bounds
    rec, found, i = _Recorder(), [], 0
    state = None  # (r, branch, q, deviation)
    while i < cap and len(found) < runs:
        i += 1
        if state is None:  # step 1: a random start on the target
            r, b = float(rng.uniform(lo, hi)), int(rng.integers(obj.ik.n_branches))
            q, dev, u = obj.at(r, b)
            if np.isfinite(dev):
                state = (r, b, q, dev)
                rec.add(r, b, q, dev, u, True)
            continue
        r, b, q, dev = state
        dr = ratio * dev  # the paper's q/25 (angles in the same unit)
        best = None
        for cand in (r - dr, r + dr):  # step 2: both neighbours, staying on the family
            if lo <= cand <= hi:
                qc, dc, uc = obj.at(cand, b, q)
                if dc < dev and (best is None or dc < best[3]):
                    best = (cand, b, qc, dc, uc)
        if best is None:  # step 3: no improvement, restart
            state = None
            continue
        state = best[:4]
        rec.add(best[0], b, best[2], best[3], best[4], False)
        if best[3] < eps:  # step 4: converged; polish and start another search
            r1, q1, d1 = obj.refine(
                max(lo, best[0] - polish), min(hi, best[0] + polish), b, best[2]
            )
            found.append((r1, b, q1, d1) if d1 <= best[3] else best[:4])
            state = None
    n, m = obj.ik.arm.n, obj.ik.arm.m
    return found, rec.history(n, m), i


def _families(arm: Arm, obj: _Objective, found: list) -> tuple[HitFamily, ...]:
    out: list[HitFamily] = []
    for r, b, q, dev in sorted(found, key=lambda x: (x[1], x[0])):
        same = [k for k, f in enumerate(out) if np.max(np.abs(f.q - q)) < np.deg2rad(0.01)]
        if same:
            f = out[same[0]]
            out[same[0]] = HitFamily(f.q, f.parameter, f.branch, f.deviation, f.ratio,
                                     f.within_limits, f.found + 1)
            continue
        _, ratio = obj.dyn.u_max(q)
        out.append(HitFamily(q=q, parameter=float(r), branch=int(b), deviation=float(dev),
                             ratio=ratio, within_limits=arm.within_limits(q)))
    return tuple(out)


def _manifold(
    arm: Arm, p_h: Array, u_t: Array, eps: float, rng: np.random.Generator, samples: int,
    starts: int, radius: float, dyn: Dynamics | None = None,
) -> Phase1Result:
    """The ``'manifold'`` search (module docs); ``rng`` draws the Sobol scramble."""
    dyn = Dynamics(arm) if dyn is None else dyn
    dev = sm.Deviation(dyn, u_t)
    cont = sm.continuous_joints(arm)
    seeds = sm.sample_self_motion(arm, dyn, p_h, samples, rng)
    if seeds.shape[0] == 0:
        raise InfeasibleError(
            f"phase 1 found no configuration with the task point on {np.round(p_h, 4).tolist()} m "
            f"within the joint limits ({samples} seeds projected onto it)"
        )
    _, seed_dev, _ = dev(seeds)
    picked: list[int] = []
    for i in np.argsort(seed_dev, kind="stable"):
        if all(sm.joint_distance(seeds[i], seeds[j], cont) >= radius for j in picked):
            picked.append(int(i))
            if len(picked) == starts:
                break
    tol = 1e-3 * np.sin(eps)
    runs = [sm.descend(arm, dyn, dev, seeds[i], p_h, tol=tol, polish=False) for i in picked]
    # Gauss-Newton stalls above zero where the minimum is not a zero: polish those that eps
    # accepts (the others only bound the best deviation from above, for the error)
    for k in [k for k, r in enumerate(runs) if tol <= np.sin(r.deviation[-1]) and r.deviation[-1] < eps]:
        runs[k] = sm.polish_minimum(arm, dyn, dev, runs[k], p_h)
    ends = np.array([r.q[-1] for r in runs])
    ends = np.where(cont, (ends + np.pi) % (2.0 * np.pi) - np.pi, ends)
    end_dev = np.array([r.deviation[-1] for r in runs])
    hist = SearchHistory(
        parameter=np.full(sum(r.q.shape[0] for r in runs), np.nan),
        branch=np.concatenate([np.full(r.q.shape[0], k, dtype=np.int64) for k, r in enumerate(runs)]),
        q=np.vstack([r.q for r in runs]), deviation=np.concatenate([r.deviation for r in runs]),
        u_max=np.vstack([r.u_max for r in runs]),
        restart=np.concatenate([np.arange(r.q.shape[0]) == 0 for r in runs]),
    )
    iters = int(sum(r.q.shape[0] - 1 for r in runs))
    good = np.flatnonzero(end_dev < eps)
    if good.size == 0:
        best = int(np.argmin(end_dev))
        raise InfeasibleError(
            f"phase 1 found no configuration at target {np.round(p_h, 4).tolist()} m whose u_max is "
            f"within {np.rad2deg(eps):g} deg of the direction {np.round(u_t, 4).tolist()} on the "
            f"{arm.n - arm.m}-dimensional self-motion manifold ({len(runs)} descents from {samples} "
            f"samples); the best descent ended at a deviation of {np.rad2deg(end_dev[best]):.3g} deg at "
            f"q = {np.round(np.rad2deg(ends[best]), 2).tolist()} deg (a larger `eps` would accept it)"
        )
    labels = sm.cluster(ends[good], radius, cont)
    families = []
    for lab in range(int(labels.max()) + 1):
        members = good[labels == lab]
        rep = int(members[np.argmin(end_dev[members])])
        spread = float(np.max(sm.joint_distance(ends[members], ends[rep], cont)))
        _, ratio = dyn.u_max(ends[rep])
        families.append((ends[rep], float(end_dev[rep]), float(ratio), members.size, spread))
    families.sort(key=lambda f: tuple(f[0]))
    out = tuple(
        HitFamily(q=q, parameter=float("nan"), branch=k, deviation=d, ratio=ratio,
                  within_limits=arm.within_limits(q), found=int(count), spread=spread)
        for k, (q, d, ratio, count, spread) in enumerate(families)
    )
    return Phase1Result("manifold", p_h, u_t, out, hist, iters, dev.count, arm.n - arm.m)

