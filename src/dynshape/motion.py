"""The one sampled-motion record, :class:`SampledMotion`, and :func:`sample_motion` that fills it.

A motion sampled at the control period with its torque is what an open-loop controller sends; a
plan's swing, its braking and the comparison trajectories are all this record.

Every trajectory (a hitting plan, a comparison trajectory) is exported the same way, so the
simulator treats them all alike:

- ``tau`` (K, n): inverse dynamics at the samples ``t_k = t_0 + k * control_period``;
- ``tau_hold`` (K, n): the torque to hold over each period ``[t_k, t_k+1)`` — the period average of
  the nominal torque (Gauss-Legendre quadrature of inverse dynamics over the period). Held
  constant (zero-order hold), the average reproduces the trajectory's velocity change over each
  period to high order, which is what makes an open-loop replay land on the target. The last row,
  which has no period after it, repeats the last sample's torque.

Inverse dynamics runs batched through :class:`dynshape.dynamics.Dynamics` (compiled closed forms
for planar chains, Pinocchio's RNEA for other arms).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.dynamics import Dynamics
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.trajectory import JointTrajectory, sample_times
from dynshape.validation import as_positive

__all__ = ["COAST_WINDOW", "DEFAULT_CONTROL_PERIOD", "SampledMotion", "coast_after", "sample_motion"]

Array = NDArray[np.float64]

#: Default control period in [s] (1 kHz).
DEFAULT_CONTROL_PERIOD = 1e-3
#: Time recorded after the nominal hit [s]: the arm coasts (and is braked) in it.
COAST_WINDOW = 0.12
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


@dataclass(frozen=True)
class SampledMotion:
    """A trajectory sampled at the control period with its nominal torque.

    Attributes
    ----------
    t
        Sample times (K,) in [s], uniform with step ``control_period``.
    q, qd, qdd
        Joint positions [rad], velocities [rad/s], accelerations [rad/s^2] at the samples, (K, n).
    tau
        Inverse-dynamics torque at the samples (K, n) in [N m].
    tau_hold
        Torque to hold over each period [t_k, t_k+1) (K, n) in [N m].
    control_period
        In [s].
    tracked
        Samples 0 .. tracked - 1 carry a reference that a feedback controller tracks
        (:class:`~dynshape.control.Controller`); after them the controller sends nothing but the held
        torque (:func:`coast_after` sets it to the swing's samples: the coast is not tracked).
        ``None`` (default): every sample.
    """

    t: Array
    q: Array
    qd: Array
    qdd: Array
    tau: Array
    tau_hold: Array
    control_period: float
    tracked: int | None = None

    def __post_init__(self) -> None:
        if self.t.ndim != 1 or self.t.shape[0] < 1:
            raise InvalidInputError(f"`t` must be a non-empty vector of times, got shape {self.t.shape}")
        k = self.t.shape[0]
        n = self.q.shape[1] if self.q.ndim == 2 else -1
        for name in ("q", "qd", "qdd", "tau", "tau_hold"):
            arr = getattr(self, name)
            if arr.shape != (k, n):
                raise InvalidInputError(f"`{name}` must have shape ({k}, {n}), got {arr.shape}")
        if not np.allclose(np.diff(self.t), self.control_period, rtol=0, atol=1e-9):
            raise InvalidInputError("`t` must be uniform with step `control_period`")
        if self.tracked is not None and not (isinstance(self.tracked, (int, np.integer))
                                             and 0 <= self.tracked <= k):
            raise InvalidInputError(f"`tracked` must be a sample count in [0, {k}] or None, "
                                    f"got {self.tracked!r}")

    @property
    def tracked_samples(self) -> int:
        """The samples a feedback controller tracks (:attr:`tracked`, all when ``None``)."""
        return int(self.t.shape[0] if self.tracked is None else self.tracked)

    @property
    def tracked_periods(self) -> int:
        """The control periods k = 0 .. tracked_periods - 1 (from sample k to k + 1) over which a feedback
        controller acts: those between tracked samples."""
        return max(self.tracked_samples - 1, 0)

    @property
    def n_steps(self) -> int:
        """Number of control periods, K - 1."""
        return int(self.t.shape[0] - 1)

    @property
    def duration(self) -> float:
        """t[-1] - t[0] in [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    def window(self, start: int, stop: int | None = None) -> SampledMotion:
        """Samples ``start`` up to (not including) ``stop``, as Python slices them (negative indices
        count from the end; ``stop=None`` is the end), on the same grid and period.

        Raises
        ------
        InvalidInputError
            If an index is not an integer or the window holds no sample.
        """
        k = self.t.shape[0]
        for name, v in (("start", start), ("stop", stop)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))):
                raise InvalidInputError(f"`{name}` must be an integer sample index, got {v!r}")
        rows = range(k)[slice(start, stop)]
        if len(rows) == 0:
            raise InvalidInputError(
                f"the window [{start}, {stop}) of a motion of {k} samples holds no sample")
        cut = slice(rows.start, rows.stop)
        tracked = None if self.tracked is None else min(max(self.tracked - rows.start, 0), len(rows))
        return SampledMotion(t=self.t[cut], q=self.q[cut], qd=self.qd[cut], qdd=self.qdd[cut],
                             tau=self.tau[cut], tau_hold=self.tau_hold[cut],
                             control_period=self.control_period, tracked=tracked)

    @staticmethod
    def concatenate(first: SampledMotion, *rest: SampledMotion) -> SampledMotion:
        """The motions one after the other: each must start one control period after the previous
        one's last sample (within 1e-9 s), with the same period and number of joints.

        ``a.window(0, k)`` and ``a.window(k)`` concatenate to ``a`` again.

        Raises
        ------
        InvalidInputError
            Naming the first pair whose grids do not join, or whose period or joints differ.
        """
        parts = (first, *rest)
        if not isinstance(first, SampledMotion):
            raise InvalidInputError(f"motion 0 must be a SampledMotion, got {type(first).__name__}")
        for i, (a, b) in enumerate(itertools.pairwise(parts)):
            if not isinstance(b, SampledMotion):
                raise InvalidInputError(f"motion {i + 1} must be a SampledMotion, got {type(b).__name__}")
            if b.control_period != a.control_period:
                raise InvalidInputError(f"motion {i + 1} has control period {b.control_period:g} s, "
                                        f"motion {i} {a.control_period:g} s; they must be equal")
            if b.n != a.n:
                raise InvalidInputError(f"motion {i + 1} has {b.n} joints, motion {i} {a.n}")
            gap = float(b.t[0] - a.t[-1])
            if abs(gap - a.control_period) > 1e-9:
                raise InvalidInputError(
                    f"motion {i + 1} starts at t = {b.t[0]:.9g} s, {gap:.9g} s after motion {i} ends "
                    f"(t = {a.t[-1]:.9g} s); the grids join only one control period "
                    f"({a.control_period:g} s) apart")
        if len(parts) == 1:
            return first

        def cat(name: str) -> Array:
            return np.concatenate([getattr(p, name) for p in parts])

        tracked, offset = None, 0  # tracked up to the end of the first part's reference that stops
        for p in parts:
            if p.tracked is not None:
                tracked = offset + p.tracked
                break
            offset += p.t.size
        return SampledMotion(t=cat("t"), q=cat("q"), qd=cat("qd"), qdd=cat("qdd"), tau=cat("tau"),
                             tau_hold=cat("tau_hold"), control_period=first.control_period, tracked=tracked)


def coast_after(swing: SampledMotion, *, window: float = COAST_WINDOW) -> SampledMotion:
    """``swing`` (its last sample the hit), then ``window`` [s] in which the controller sends nothing
    (a feedback controller neither: the coast is not :attr:`~SampledMotion.tracked`).

    What the experiment sends: the arm coasts after the nominal hit while the motors' noise goes
    on. The joint samples after the hit are the constant-velocity continuation of the hitting state
    (indicative only: the zero-torque coast is what is simulated); ``tau`` and ``tau_hold`` are zero
    from the hit on.
    """
    dt, n = swing.control_period, swing.q.shape[1]
    extra = round(as_positive("window", window) / dt)
    if extra < 1:
        raise InvalidInputError(f"`window` must be at least one control period, got {window:g} s")
    k = swing.t.size
    t = swing.t[0] + dt * np.arange(k + extra)
    s = (t[k:] - swing.t[-1])[:, None]
    zeros = np.zeros((extra, n))
    return SampledMotion(
        t=t, q=np.vstack([swing.q, swing.q[-1] + s * swing.qd[-1]]),
        qd=np.vstack([swing.qd, np.repeat(swing.qd[-1:], extra, axis=0)]),
        qdd=np.vstack([swing.qdd, zeros]), tau=np.vstack([swing.tau[:-1], np.zeros((extra + 1, n))]),
        tau_hold=np.vstack([swing.tau_hold[:-1], np.zeros((extra + 1, n))]), control_period=dt,
        tracked=swing.tracked_samples,
    )


def sample_motion(
    arm: Arm, trajectory: JointTrajectory, *, control_period: float = DEFAULT_CONTROL_PERIOD,
    dyn: Dynamics | None = None,
) -> SampledMotion:
    """Sample ``trajectory`` every ``control_period`` [s] and compute its nominal torque.

    The trajectory's duration should be a whole number of control periods; otherwise the grid
    stops at the last whole period before ``t_end``.

    Raises
    ------
    InvalidInputError
        If the trajectory's joints do not match the arm's or it leaves the joint limits.

    ``dyn``: the arm's :class:`~dynshape.dynamics.Dynamics` where the caller has one (else one is made).
    """
    dt = as_positive("control_period", control_period)
    if trajectory.n != arm.n:
        raise InvalidInputError(
            f"the trajectory has {trajectory.n} joints, the arm has {arm.n} ({', '.join(arm.joint_names)})"
        )
    t = sample_times(trajectory.t_start, trajectory.t_end, dt)
    if len(t) > 2 and not np.isclose(t[-1] - t[-2], dt, rtol=0, atol=1e-9):
        t = t[:-1]  # keep the grid uniform
    smp = trajectory.evaluate(t)
    if not all(np.all(np.isfinite(a)) for a in (smp.q, smp.qd, smp.qdd)):
        raise InvalidInputError("the trajectory is not finite (NaN or inf) on the sample grid")
    if not arm.within_limits(smp.q, tol=1e-6):
        k, j = np.unravel_index(
            np.argmax(np.maximum(smp.q - arm.upper_limits, arm.lower_limits - smp.q)), smp.q.shape
        )
        raise InvalidInputError(
            f"the trajectory leaves the joint limits: {arm.joint_names[j]} reaches "
            f"{np.rad2deg(smp.q[k, j]):.2f} deg at t = {t[k]:.4f} s; allowed "
            f"[{np.rad2deg(arm.lower_limits[j]):.1f}, {np.rad2deg(arm.upper_limits[j]):.1f}] deg"
        )
    dyn = Dynamics(arm) if dyn is None else dyn
    tau = dyn.inverse_dynamics(smp.q, smp.qd, smp.qdd)
    # Period averages by 4-point Gauss-Legendre quadrature on each [t_k, t_k+1).
    mids = 0.5 * (t[:-1] + t[1:])
    nodes = (mids[:, None] + 0.5 * dt * _GL_NODES[None, :]).ravel()
    sub = trajectory.evaluate(np.clip(nodes, trajectory.t_start, trajectory.t_end))
    tau_nodes = dyn.inverse_dynamics(sub.q, sub.qd, sub.qdd).reshape(len(mids), 4, arm.n)
    hold = 0.5 * np.einsum("g,kgn->kn", _GL_WEIGHTS, tau_nodes)
    tau_hold = np.vstack([hold, tau[-1:]])
    return SampledMotion(
        t=t, q=smp.q, qd=smp.qd, qdd=smp.qdd, tau=tau, tau_hold=tau_hold, control_period=dt
    )
