"""Phase 2 (paper III-B): the reference path, traced backwards from the hitting configuration.

A virtual force along u_max pushes the task point away from the target,
``f = -k_s sgn(u_max . (p_h - p)) u_max`` (eq. (4)), through the torque
``tau = -C_p q' + J^T f`` (eq. (5)); the arm starts at rest at the hitting configuration and the
motion is integrated (RK45, tight tolerances) until ``|p_h - p| > max_distance`` or a joint
reaches its limit. At the start ``p = p_h`` and sgn(0) is broken so that the path leaves p_h
along ``-u_t``. Because the force follows u_max, u_max is (nearly) tangent to the path.

The path is returned sampled uniformly in arc length; q between samples is the cubic Hermite
interpolant of (q, q'), used by phase 3 to place the via configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from dynshape.analysis import axis_angle
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.planning._kernel import Kernel
from dynshape.validation import as_array, as_count, as_nonnegative, as_positive, as_vector

__all__ = ["ReferencePath", "reference_path"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReferencePath:
    """The phase-2 path from the hitting configuration (first row) outwards (last row).

    Attributes
    ----------
    t
        Integration time (K,) [s] (the path's own clock; phase 3 retimes it).
    s
        Arc length of the task point from p_h (K,) [m], uniform; ``s[-1]`` is the length L.
    q, qd
        Configurations [rad] and joint velocities [rad/s] (K, n).
    p
        Task points (K, m) [m].
    u_max
        Unit u_max (K, m), sign continuous along the path.
    alignment
        Angle [rad] between u_max and the path tangent (K,); NaN where the arm is at rest.
    stop_reason
        ``'distance'`` or ``'joint limit <name>'``.
    """

    t: Array
    s: Array
    q: Array
    qd: Array
    p: Array
    u_max: Array
    alignment: Array
    stop_reason: str

    def __post_init__(self) -> None:
        k = self.t.shape[0]
        if k < 2 or self.s.shape != (k,) or self.alignment.shape != (k,):
            raise InvalidInputError(f"a reference path needs >= 2 samples with t, s, alignment ({k},)")
        for name in ("q", "qd", "p", "u_max"):
            if getattr(self, name).ndim != 2 or getattr(self, name).shape[0] != k:
                raise InvalidInputError(f"`{name}` must have shape ({k}, ...)")

    @property
    def length(self) -> float:
        """Arc length L of the path in [m]."""
        return float(self.s[-1])

    @property
    def mean_alignment(self) -> float:
        """Mean angle [rad] between u_max and the tangent, over the moving samples."""
        return float(np.nanmean(self.alignment))

    def configuration_at(self, distance: ArrayLike) -> Array:
        """Configurations (K, n) [rad] at arc lengths ``distance`` (K,) [m] from p_h along the path."""
        d = np.clip(np.atleast_1d(np.asarray(distance, float)), 0.0, self.length)
        t = np.interp(d, self.s, self.t)
        return CubicHermiteSpline(self.t, self.q, self.qd)(t)


def reference_path(
    arm: Arm,
    q_hit: ArrayLike,
    direction: ArrayLike,
    *,
    gain: float = 0.2,
    damping: ArrayLike = (0.0, 0.0, 0.2),
    max_distance: float = 0.42,
    max_time: float = 60.0,
    samples: int = 400,
    rtol: float = 1e-9,
) -> ReferencePath:
    """Integrate eqs. (4)-(5) from rest at ``q_hit`` (n,) [rad]; ``direction`` (m,) is ṗ_h or u_t.

    Parameters
    ----------
    gain
        k_s in [N].
    damping
        Diagonal of C_p (n,) in [N m s/rad].
    max_distance
        Stop when the task point is farther than this from p_h, in [m].
    max_time
        Give up after this integration time [s] (the arm stalled).
    samples
        Number of samples K, uniform in arc length.
    rtol
        Relative tolerance of the integrator (absolute 1e-12).

    Raises
    ------
    InfeasibleError
        If the path ends (joint limit, stall) before it has any length.
    """
    kern = Kernel(arm)
    q0 = arm.check_q(q_hit, "q_hit")
    d = as_vector("direction", direction, arm.m)
    if np.linalg.norm(d) == 0:
        raise InvalidInputError("`direction` must be non-zero")
    u_t = d / np.linalg.norm(d)
    k_s = as_positive("gain", gain)
    c_p = as_array("damping", damping, shape=(arm.n,))
    for name, v in (("damping", c_p.min()),):
        as_nonnegative(name, v)
    r_max = as_positive("max_distance", max_distance)
    n = arm.n
    p_h = kern.position(q0)
    lo, hi = arm.lower_limits, arm.upper_limits

    def rhs(_t: float, y: Array) -> Array:
        q, qd = y[:n], y[n:]
        u, _ = kern.u_max(q)
        off = p_h - kern.position(q)
        x = float(u @ off) if np.linalg.norm(off) > 1e-9 else float(u @ u_t)
        f = -k_s * (1.0 if x >= 0 else -1.0) * u
        tau = -c_p * qd + kern.jacobian(q).T @ f
        return np.concatenate([qd, kern.forward_dynamics(q, qd, tau)])

    def far(_t: float, y: Array) -> float:
        return float(np.linalg.norm(kern.position(y[:n]) - p_h) - r_max)

    events = [far]
    for j in range(n):
        events.append(lambda _t, y, j=j: float(hi[j] - y[j]))
        events.append(lambda _t, y, j=j: float(y[j] - lo[j]))
    for ev in events:
        ev.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, as_positive("max_time", max_time)), np.concatenate([q0, np.zeros(n)]),
                    method="RK45", rtol=rtol, atol=1e-12, events=events, dense_output=True)
    hit = [i for i, te in enumerate(sol.t_events) if len(te)]
    if not hit:
        reason = "time"
    elif hit[0] == 0:
        reason = "distance"
    else:
        reason = f"joint limit {arm.joint_names[(hit[0] - 1) // 2]}"
    t_end = float(sol.t[-1])
    fine = np.linspace(0.0, t_end, 4000)
    y = sol.sol(fine)
    pts = np.array([kern.position(q) for q in y[:n].T])
    s_fine = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s_fine[-1] < 1e-6:
        raise InfeasibleError(f"phase 2 made no path from q_hit (it stopped at once: {reason})")
    s = np.linspace(0.0, s_fine[-1], as_count("samples", samples, minimum=2))
    t = np.interp(s, s_fine, fine)
    ys = sol.sol(t)
    q, qd = ys[:n].T.copy(), ys[n:].T.copy()
    q[0], qd[0] = q0, 0.0
    p = np.array([kern.position(row) for row in q])
    u = kern.u_max_batch(q)
    vel = kern.task_velocity_batch(q, qd)
    speed = np.linalg.norm(vel, axis=1)
    align = np.where(speed > 1e-9, axis_angle(u, vel), np.nan)
    return ReferencePath(t=t, s=s, q=q, qd=qd, p=p, u_max=u, alignment=align, stop_reason=reason)
