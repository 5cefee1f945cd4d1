"""The steps both hit predictions share (the planar bat's and the 3-D paddle's): the linear flow of
the timing variable, the Gauss-Hermite nodes, the Gaussian mixture's moments, and the verdict with
its check of the linear flow against the real one. Private to :mod:`dynshape.analysis.hit_prediction`
and :mod:`dynshape.analysis._paddle_prediction`.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from dynshape.analysis._closed_linearise import closed_rollout_from
from dynshape.analysis._crossing import MARGIN, BatView, evaluate_near
from dynshape.analysis._planar_linear import flow_columns, scratch
from dynshape.analysis._planar_nodes import flow_gap_planar
from dynshape.analysis._planar_odds import planar_success_kernel
from dynshape.analysis.bat import BatBall, bat_frames
from dynshape.analysis.covariance import ErrorPrediction, rollout_from
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["CHECK_NODES", "EARLY_SIGMAS", "MAX_FLOW_GAP", "MAX_NO_CROSSING", "bat_gap", "early_touch",
           "flow_gap", "hermite", "mixture", "planar_success", "planar_success_numpy", "sample_flow",
           "side_touch", "verdict"]

Array = NDArray[np.float64]
#: The verdict's limits: joint-angle error std at the crossing [rad] beyond which the linear
#: covariance is not trusted, and the share of nodes' weight that may fail to reach the ball.
MAX_NO_CROSSING = 0.02
#: Where the linear flow is checked against the real one: the timing variable's +-2 sigma nodes, from
#: 10 samples before their crossing; a gap beyond this share of (w/2 + r) makes the verdict invalid.
CHECK_NODES = (-2.0, 2.0)
MAX_FLOW_GAP = 0.25
#: The verdict is invalid where the noise-free bat passes the ball, before its final approach, within
#: this many predicted standard deviations of the task point's error (an early touch the prediction
#: does not model; docs/design.md §8).
EARLY_SIGMAS = 3.0
#: Gauss-Legendre points per piece of the offset's range in :func:`planar_success`.
_OFFSET_POINTS = 24
#: Their nodes and weights on [-1, 1], computed once (read-only).
_LEGENDRE = np.polynomial.legendre.leggauss(_OFFSET_POINTS)
for _part in _LEGENDRE:
    _part.flags.writeable = False
_SD_FLOOR = 1e-12


def sample_flow(errors: ErrorPrediction, k_star: int, c: Array) -> Array:
    """m_k = cov(x_k, c^T x_{k*}) (K, 2n): the noise's linear flow after k*, its cross-covariance before
    (compiled: :func:`~dynshape.analysis._planar_linear.flow_columns`); under a model error plus the
    parameters' L_k L_k*^T c (a parameter is constant over the trial, :mod:`._model_error`). Under a
    feedback controller both run on the augmented closed loop (:mod:`._closed_loop`): the flow after k*
    and the cross-covariance before it are the same closed-loop dynamics as the covariance."""
    steps = errors.steps
    c = np.ascontiguousarray(c, dtype=float)
    L = errors.parameter_factor
    if errors.augmented_covariance is not None:
        aug = errors.augmented_covariance
        c_aug = np.zeros(aug.shape[1])
        c_aug[:c.size] = c
        full = np.empty(aug.shape[:2])
        flow_columns(np.ascontiguousarray(steps.loop.F), np.ascontiguousarray(aug), steps.steps_per_sample,
                     int(k_star), c_aug, full)
        out = np.ascontiguousarray(full[:, :c.size])
    else:
        out = np.empty(errors.state.shape)
        sigma = errors.state_covariance
        if L is not None:
            sigma = sigma - errors.parameter_covariance
        flow_columns(np.ascontiguousarray(steps.F), np.ascontiguousarray(sigma), steps.steps_per_sample,
                     int(k_star), c, out)
    if L is not None:
        out += L @ (L[k_star].T @ c)
    return out


@functools.lru_cache(maxsize=8)
def hermite(count: int) -> tuple[Array, Array]:
    """Gauss-Hermite nodes (probabilists') and weights summing to 1, read-only (cached)."""
    s, w = np.polynomial.hermite_e.hermegauss(count)
    w = w / w.sum()
    s.flags.writeable = False
    w.flags.writeable = False
    return s, w


def mixture(w: Array, mean: Array, var: Array) -> tuple[float, float]:
    """Mean and std of the mixture sum_j w_j N(mean_j, var_j) (weights need not sum to 1)."""
    total = float(np.sum(w))
    if total <= 0:
        return float("nan"), float("nan")
    mu = float(np.sum(w * mean) / total)
    second = float(np.sum(w * (var + mean**2)) / total)
    return mu, float(np.sqrt(max(second - mu * mu, 0.0)))


def verdict(flags: list[str], arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
             geometry: BatBall, m: Array, k_star: int, no_cross: float, var_d: float, rate_d: float,
             t_std: float, reach: float, *, nominal_local: tuple[Array, Array] | None = None,
             lin: Array | None = None) -> None:
    """Append the verdict's flags: misses by no crossing, a nonlinear crossing time, a nonlinear flow, and
    the linearisation's own (a torque-rate limit within reach, :attr:`ErrorPrediction.flags`).
    ``nominal_local``: the noise-free swing's offset and normal distance (:meth:`BatView.local`), and
    ``lin`` the crossing bounds' table along it (:meth:`BatView.track`; 3-D: :meth:`BatView.nominal_table`'s),
    when the caller has them."""
    flags.extend(errors.flags)
    if no_cross > MAX_NO_CROSSING:
        flags.append(f"{100 * no_cross:.1f} % of the trials never reach the ball's plane within the window "
                     "(counted as misses; such arrivals go far from the linearised motion)")
    lin_t = np.sqrt(var_d) / max(abs(rate_d), 1e-12)
    if t_std > 1.5 * lin_t or t_std < lin_t / 1.5:
        flags.append(f"the timing spread ({1e3 * t_std:.1f} ms) is far from its linear value "
                     f"({1e3 * lin_t:.1f} ms): strongly nonlinear crossing")
    early_touch(flags, view, errors, k_star, nominal_local=nominal_local)
    side_touch(flags, view, errors, k_star)
    gap = flow_gap(arm, view, errors, nominal, geometry, m, k_star, lin=lin)
    if not gap <= MAX_FLOW_GAP * reach:
        miss = f"by {1e3 * gap:.1f} mm" if np.isfinite(gap) else "entirely (one of them never crosses)"
        flags.append(f"at 2 sigma of the timing the linear flow misses the real one's crossing {miss}: "
                     "the dynamics are nonlinear over the timing spread")


def flow_gap(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion, geometry: BatBall,
              m: Array, k_star: int, *, lin: Array | None = None) -> float:
    """Largest gap [m] between the crossing offsets of the linear and the real (RK4) motion at the
    timing nodes :data:`CHECK_NODES` (inf where one of them does not cross); ``lin``: as in
    :meth:`BatView.track` (planar), :meth:`BatView.nominal_table`'s table (3-D)."""
    n, K = arm.n, errors.t.size
    worst = 0.0
    q_nom = errors.state[:, :n]
    a_lin = d_lin = None
    lin_table = lin  # the general chain's: BatView.nominal_table's (or None)
    if view.bases is not None:  # the planar track (the general chain's: view.cross per node, below)
        a_lin, d_lin = view.track(q_nom, m[:, :n], np.array(CHECK_NODES), errors.t, lin=lin)
    chain = view.dyn.planar
    if view.bases is not None and errors.steps.loop is None:  # compiled (module docs of _planar_nodes)
        steps = errors.steps
        return float(flow_gap_planar(chain.table, chain.gravity, chain.tip, view.bases, errors.t,
                                     errors.state, np.ascontiguousarray(m), int(k_star),
                                     np.ascontiguousarray(nominal.tau_hold, dtype=float), steps.timestep,
                                     steps.steps_per_sample,
                                     np.ascontiguousarray(view.balls((K,), errors.t), dtype=float),
                                     np.array(CHECK_NODES), a_lin, d_lin, MARGIN, *scratch(n)))
    for j, s in enumerate(CHECK_NODES):
        lin = errors.state + s * m
        if a_lin is None:  # evaluate_near over this node's linear motion, the samples a bound decides skipped
            out = view.cross(lin[None, :, :n], q_nom, errors.t, table=lin_table)
        else:
            out = evaluate_near(errors.t, a_lin[j:j + 1], d_lin[j:j + 1])
        t_lin = out.pass_time[0]
        if not np.isfinite(t_lin):
            return float("inf")
        k_lin = int(np.floor((t_lin - errors.t[0]) / (errors.t[1] - errors.t[0])))
        k0 = max(0, min(k_lin, k_star) - 10)
        k_end = min(K - 1, max(k_lin, k_star) + 40)
        if errors.steps.loop is None:
            real = rollout_from(arm, nominal, k0, lin[k0], errors.steps, k_end)
        else:  # the controller measured the linear motion up to k0
            real = closed_rollout_from(arm, k0, lin, errors.steps, k_end)
        ref = evaluate_near(errors.t[k0:k_end + 1],
                            *view.local(real[None, :, :n], errors.t[None, k0:k_end + 1], angle=False)[:2])
        gap = float(np.linalg.norm(np.atleast_1d(ref.lateral_offset[0] - out.lateral_offset[0])))
        worst = max(worst, gap if np.isfinite(gap) else float("inf"))
    return worst


def bat_gap(view: BatView, q: Array, t: Array, local: tuple[Array, Array] | None = None) -> Array:
    """The gap [m] (K,) between the ball (where it is at the times t (K,)) and the bat at q (K, n): the
    distance from the ball's centre to the plate (or paddle) minus the ball's radius (<= 0: touching;
    the evaluator's shape, :mod:`~dynshape.analysis.hitting`). ``local``: the offset and normal
    distance of :meth:`BatView.local` at (q, t), when the caller has them."""
    geometry = view.geometry
    a, d = view.local(q, t, angle=False)[:2] if local is None else local
    w, th = geometry.bat_width / 2, geometry.bat_thickness
    c = np.concatenate([a.reshape(len(d), -1), d[:, None]], axis=1)  # (K, 2) or (K, 3)
    lo, hi = np.full(c.shape[1], -w), np.full(c.shape[1], w)  # the face's, then the plate's thickness
    lo[-1], hi[-1] = -th, 0.0
    return np.linalg.norm(c - np.clip(c, lo, hi), axis=1) - geometry.ball_radius


def early_touch(flags: list[str], view: BatView, errors: ErrorPrediction, k_star: int, *,
                nominal_local: tuple[Array, Array] | None = None) -> None:
    """Flag what the prediction cannot judge (docs/design.md §8): it integrates the crossing near the
    nominal one (sample ``k_star``) and does not model a touch before it. The noise-free swing's gap to
    the ball (:func:`bat_gap`) is followed back from the nominal contact (the first sample on the ball
    after the last clear one up to ``k_star``) while it falls (the final approach); a start on the
    ball, or a sample before the final approach within :data:`EARLY_SIGMAS` predicted standard
    deviations of the task point's error (the root of the trace of its covariance) of the ball, is
    flagged."""
    n = view.arm.n
    gap = bat_gap(view, errors.state[:, :n], errors.t, nominal_local)
    clear = np.flatnonzero(gap[: k_star + 1] > 0)
    if gap[0] <= 0 or clear.size == 0:
        flags.append("the swing starts on the ball: every trial touches it at the start, which is a foul "
                     "the prediction does not model")
        return
    k_a = int(clear[-1])  # back while the gap falls towards k_a (the first sample that does not)
    rise = np.flatnonzero(~(gap[:k_a] > gap[1:k_a + 1]))
    k_a = int(rise[-1]) + 1 if rise.size else 0
    if k_a == 0:
        return
    sigma = np.sqrt(np.maximum(np.trace(errors.task_covariance[:k_a], axis1=1, axis2=2), 0.0))
    near = gap[:k_a] <= EARLY_SIGMAS * sigma
    if near.any():
        k = int(np.flatnonzero(near)[np.argmin((gap[:k_a] - EARLY_SIGMAS * sigma)[near])])
        flags.append(f"the noise-free swing passes {1e3 * max(gap[k], 0.0):.1f} mm from the ball at "
                     f"t = {errors.t[k]:.3f} s, within {EARLY_SIGMAS:g} predicted standard deviations "
                     f"({1e3 * sigma[k]:.1f} mm) before its final approach: an early touch the prediction "
                     "does not model")


def side_touch(flags: list[str], view: BatView, errors: ErrorPrediction, k_star: int) -> None:
    """Flag a moving ball that crosses the bat's face faster than the bat closes on it at the nominal
    crossing (sample ``k_star``; the task point's velocity, the bat's turn left out): it may first
    touch the bat's side, a foul the prediction does not model (docs/design.md §8)."""
    geometry = view.geometry
    if not geometry.moving:
        return
    n = view.arm.n
    q, qd = errors.state[k_star, :n], errors.state[k_star, n:]
    normal, _ = bat_frames(view.arm, geometry, q[None])
    rel = geometry.ball_velocity - view.arm.jacobian(q) @ qd
    closing = -float(rel @ normal[0])
    across = float(np.linalg.norm(rel + closing * normal[0]))
    if across > closing:
        flags.append(f"the ball crosses the bat's face at {across:.2f} m/s while the bat closes on it at "
                     f"{closing:.2f} m/s: it may touch the bat's side first, a foul the prediction does "
                     "not model")


def planar_success(offset: Array, var_a: Array, angle: Array, var_ang: Array, cov: Array, half: float,
                   radius: float, tolerance: float) -> Array:
    """P(contact and the ball within ``tolerance`` [rad]) (J,) of the nodes' Gaussians: the offset
    a ~ N(offset, var_a) [m] at the crossing and the bat normal's signed angle phi ~ N(angle, var_ang)
    [rad] to u_t, with covariance ``cov`` [m rad]. A contact is |a| <= half + radius; on the face
    (|a| <= half) the ball leaves along the normal, on the rounded edge deflected by
    asin((|a| - half) / radius) towards the edge (the evaluator's contact normal for a straight
    approach): success is |phi + sign(a) asin(...)| <= tolerance. Integrated over a by Gauss-Legendre
    on the face and each edge (within 8 standard deviations), phi given a in closed form."""
    sa, sp, rho, cond = _node_spreads(var_a, var_ang, cov)
    out = np.empty(np.shape(offset))
    planar_success_kernel(np.ascontiguousarray(offset, dtype=float), sa,
                          np.ascontiguousarray(angle, dtype=float), rho, sp, cond, float(half), float(radius),
                          float(tolerance), *_LEGENDRE, out)  # compiled (module docs of _planar_odds)
    return out


def _node_spreads(var_a: Array, var_ang: Array, cov: Array) -> tuple[Array, Array, Array, Array]:
    """(sd of the offset, sd of the angle, their correlation, the angle's sd given the offset) (J,) each."""
    sa = np.sqrt(np.maximum(var_a, _SD_FLOOR**2))
    sp = np.sqrt(np.maximum(var_ang, _SD_FLOOR**2))
    rho = np.clip(cov / (sa * sp), -1.0, 1.0)
    cond = np.maximum(sp * np.sqrt(np.maximum(1 - rho**2, 0.0)), _SD_FLOOR)
    return sa, sp, rho, cond


def planar_success_numpy(offset: Array, var_a: Array, angle: Array, var_ang: Array, cov: Array, half: float,
                         radius: float, tolerance: float) -> Array:
    """:func:`planar_success` in NumPy over the nodes (the compiled loop's reference, to rounding)."""
    reach = half + radius
    sa, sp, rho, cond = _node_spreads(var_a, var_ang, cov)
    x, wx = _LEGENDRE
    total = np.zeros(np.shape(offset))
    for lo, hi in ((-reach, -half), (-half, half), (half, reach)):
        a0 = np.clip(offset - 8 * sa, lo, hi)
        a1 = np.clip(offset + 8 * sa, lo, hi)
        span = (a1 - a0)[:, None] / 2
        a = a0[:, None] + span * (x[None] + 1)  # (J, P)
        z = (a - offset[:, None]) / sa[:, None]
        density = np.exp(-0.5 * z**2) / (np.sqrt(2 * np.pi) * sa[:, None])
        tilt = np.sign(a) * np.arcsin(np.clip((np.abs(a) - half) / radius, 0.0, 1.0))
        mean = angle[:, None] + rho[:, None] * sp[:, None] * z
        inside = (ndtr((tolerance - tilt - mean) / cond[:, None])
                  - ndtr((-tolerance - tilt - mean) / cond[:, None]))
        total += np.sum(span * wx[None] * density * inside, axis=1)
    return np.clip(total, 0.0, 1.0)
