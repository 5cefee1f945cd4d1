"""The steps both hit predictions share (the planar bat's and the 3-D paddle's): the linear flow of
the timing variable, the Gauss-Hermite nodes, the Gaussian mixture's moments, and the verdict with
its check of the linear flow against the real one. Private to :mod:`dynshape.analysis.hit_prediction`
and :mod:`dynshape.analysis._paddle_prediction`.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis._crossing import BatView, evaluate_near
from dynshape.analysis._planar_linear import flow_columns
from dynshape.analysis.bat import BatBall
from dynshape.analysis.covariance import ErrorPrediction, rollout_from
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["CHECK_NODES", "MAX_FLOW_GAP", "MAX_NO_CROSSING", "flow_gap", "hermite", "mixture", "sample_flow",
           "verdict"]

Array = NDArray[np.float64]
#: The verdict's limits: joint-angle error std at the crossing [rad] beyond which the linear
#: covariance is not trusted, and the share of nodes' weight that may fail to reach the ball.
MAX_NO_CROSSING = 0.02
#: Where the linear flow is checked against the real one: the timing variable's +-2 sigma nodes, from
#: 10 samples before their crossing; a gap beyond this share of (w/2 + r) makes the verdict invalid.
CHECK_NODES = (-2.0, 2.0)
MAX_FLOW_GAP = 0.25


def sample_flow(errors: ErrorPrediction, k_star: int, c: Array) -> Array:
    """m_k = cov(x_k, c^T x_{k*}) (K, 2n): the linear flow after k*, the cross-covariance before
    (compiled: :func:`~dynshape.analysis._planar_linear.flow_columns`)."""
    steps = errors.steps
    out = np.empty(errors.state.shape)
    flow_columns(np.ascontiguousarray(steps.F), np.ascontiguousarray(errors.state_covariance),
                 steps.steps_per_sample, int(k_star), np.ascontiguousarray(c, dtype=float), out)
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
             t_std: float, reach: float) -> None:
    """Append the verdict's flags: misses by no crossing, a nonlinear crossing time, a nonlinear flow."""
    if no_cross > MAX_NO_CROSSING:
        flags.append(f"{100 * no_cross:.1f} % of the trials never reach the ball's plane within the window "
                     "(counted as misses; such arrivals go far from the linearised motion)")
    lin_t = np.sqrt(var_d) / max(abs(rate_d), 1e-12)
    if t_std > 1.5 * lin_t or t_std < lin_t / 1.5:
        flags.append(f"the timing spread ({1e3 * t_std:.1f} ms) is far from its linear value "
                     f"({1e3 * lin_t:.1f} ms): strongly nonlinear crossing")
    gap = flow_gap(arm, view, errors, nominal, geometry, m, k_star)
    if not gap <= MAX_FLOW_GAP * reach:
        miss = f"by {1e3 * gap:.1f} mm" if np.isfinite(gap) else "entirely (one of them never crosses)"
        flags.append(f"at 2 sigma of the timing the linear flow misses the real one's crossing {miss}: "
                     "the dynamics are nonlinear over the timing spread")


def flow_gap(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion, geometry: BatBall,
              m: Array, k_star: int) -> float:
    """Largest gap [m] between the crossing offsets of the linear and the real (RK4) motion at the
    timing nodes :data:`CHECK_NODES` (inf where one of them does not cross)."""
    n, K = arm.n, errors.t.size
    worst = 0.0
    a_lin, d_lin = view.track(errors.state[:, :n], m[:, :n], np.array(CHECK_NODES))  # state + s m
    for j, s in enumerate(CHECK_NODES):
        lin = errors.state + s * m
        out = evaluate_near(errors.t, a_lin[j:j + 1], d_lin[j:j + 1])
        t_lin = out.pass_time[0]
        if not np.isfinite(t_lin):
            return float("inf")
        k_lin = int(np.floor((t_lin - errors.t[0]) / (errors.t[1] - errors.t[0])))
        k0 = max(0, min(k_lin, k_star) - 10)
        k_end = min(K - 1, max(k_lin, k_star) + 40)
        real = rollout_from(arm, nominal, k0, lin[k0], errors.steps, k_end)
        ref = evaluate_near(errors.t[k0:k_end + 1], *view.local(real[None, :, :n], angle=False)[:2])
        gap = float(np.linalg.norm(np.atleast_1d(ref.lateral_offset[0] - out.lateral_offset[0])))
        worst = max(worst, gap if np.isfinite(gap) else float("inf"))
    return worst
