"""The closed-loop linearisation: the feedback law's noise-free rollout and the augmented deviation dynamics.

Private to :mod:`dynshape.analysis.covariance` and the hit prediction (docs/design.md §8, "Closed
loop"; docs/guide/closed-loop-prediction.md). The law is :mod:`dynshape.control.controller`'s.

**The linearisation's x** is the noise-free closed-loop rollout: at each control sample k the command
``c_k = tau_hold[k] + K_k (x_d,k - x_{max(k - d, 0)})`` (k < T = ``nominal.tracked_periods``; else
``tau_hold[k]``), limited in rate from ``c_{-1} = tau_hold[0]`` as the engines limit it (k < T), held over
the p plant steps of the period: the feedback acts on the discretisation error and the delay too. The
encoder's rounding is left out of it (it is noise, below).

**The deviation dynamics** about it, per plant step s of period k, ``x_{s+1} = F_s x_s + G_s (u_k + w_s)``,
with the command's deviation

    u_k = a_k (-K_k (x_{k-d} + v_{k-d})) + (1 - a_k) u_{k-1}   (k < T; u_k = 0 after)

a_k (per joint) 1 where the nominal's change is inside the rate limit, 0 where the limit clips it (the
clipped command follows the previous one): the exact derivative of the clip away from its kink. v is
the measurement noise, cov R = diag(sq^2 + res^2 / 12, sqd^2): the encoder's rounding is modelled as
uniform noise of variance res^2 / 12 on q, independent between samples (an approximation: right when
the motion and the noise move q by many resolutions between samples, as a swing does; at rest the
rounding error is a constant bias instead).

**The augmented state** at plant step s of period k is ``z = [x, y_k, y_{k-1}, ..., y_{k-d}, u_k]``
(N = 2n + 2n (d + 1) + n): the state, the d + 1 newest measurements' deviations (the first samples
hold y_0, as the law does: y_{j < 0} = y_0) and the held command. One plant step is
``z <- Ft_s z + Gt_s w_s`` with ``Ft_s`` the plant's F_s and G_s on (x, u) and the identity elsewhere;
after the last step of a period the sample k + 1 shifts the measurements in (``y_{k+1} = x_{k+1} +
v_{k+1}``) and updates u, folded into that step's Ft and Gt, its measurement noise entering through
``entry[k + 1]`` (N, 2n). The state covariance, a gain error's sensitivity and the hit prediction's
timing flow all run on these same (Ft, Gt), so the flows after the crossing and the covariances before
it are the same closed-loop dynamics. With p = 1 and d = 0 the x-rows reduce to ``F - G K`` (the
measurement entering as ``-G K v``): the familiar A - BK.

The torque-rate limit is the law's one nonlinearity: :func:`rate_flags` flags a prediction whose
nominal's command change comes within :data:`RATE_SIGMAS` predicted standard deviations of the limit
(there some trials are clipped and others not, which the linearisation does not model).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis._planar_linear import propagate_white
from dynshape.control import Controller
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["RATE_SIGMAS", "ClosedLoopSteps", "FeedbackLaw", "augment", "closed_gain_sensitivity",
           "closed_propagate", "closed_roll", "rate_flags", "same_controller"]

Array = NDArray[np.float64]
#: A nominal command change within this many predicted standard deviations of the torque-rate limit
#: flags the prediction.
RATE_SIGMAS = 3.0
#: Advance one control period: ``advance(k, x, c)`` writes x[k + 1] from x[k] under the held command c
#: (n,) and returns whether it is finite.
Advance = Callable[[int, Array, Array], bool]


@dataclass(frozen=True, eq=False)
class FeedbackLaw:
    """The controller's law along one nominal (:mod:`dynshape.control.controller`), noise-free.

    Attributes
    ----------
    controller
        The controller.
    gains
        K_k (R, n, 2n) [N m/rad, N m s/rad]: one row (PD) or one per sample (computed torque).
    desired
        x_d (K, 2n): the nominal's states.
    hold
        tau_hold (K, n) [N m].
    tracked
        T: the control periods with feedback.
    delay
        d [control samples].
    rate
        The largest command change per control period (n,) [N m] (inf: none).
    measurement
        R (2n, 2n): the measurement noise's covariance, the encoder's rounding as res^2 / 12 on q.
    limited
        Whether any joint's rate is limited.
    """

    controller: Controller
    gains: Array
    desired: Array
    hold: Array
    tracked: int
    delay: int
    rate: Array
    measurement: Array
    limited: bool = False

    @classmethod
    def of(cls, arm: Arm, nominal: SampledMotion, controller: Controller) -> FeedbackLaw:
        gains = controller.gain_table(arm, nominal.q)
        std = controller.measurement_std
        var = np.concatenate([std[0] ** 2 + controller.resolution**2 / 12.0, std[1] ** 2])
        desired = np.concatenate([nominal.q, nominal.qd], axis=1)
        rate = controller.rate_step(nominal.control_period)
        return cls(controller=controller, gains=gains, desired=desired,
                   hold=np.asarray(nominal.tau_hold, dtype=np.float64), tracked=nominal.tracked_periods,
                   delay=int(controller.delay), rate=rate, measurement=np.diag(var),
                   limited=bool(np.any(np.isfinite(rate))))

    @property
    def n(self) -> int:
        return int(self.hold.shape[1])

    def gain(self, k: int) -> Array:
        """K_k (n, 2n)."""
        return self.gains[k if self.gains.shape[0] > 1 else 0]

    def command(self, k: int, states: Array, previous: Array) -> tuple[Array, Array, Array]:
        """(c_k (n,) [N m], whether each joint's change is inside the rate limit (n,), the change before the
        limit (n,) [N m]) from the noise-free measured ``states`` (rows up to k) and c_{k-1}."""
        hold = self.hold[k]
        if k >= self.tracked:
            return hold.copy(), np.ones(self.n, dtype=bool), hold - previous
        c = hold + self.gain(k) @ (self.desired[k] - states[max(k - self.delay, 0)])
        change = c - previous
        free = np.abs(change) <= self.rate
        if self.limited:
            c = np.where(free, c, previous + np.clip(change, -self.rate, self.rate))
        return c, free, change


@dataclass(frozen=True, eq=False)
class ClosedLoopSteps:
    """The closed loop of a linearisation (:attr:`~dynshape.analysis.LinearSteps.loop`; module docs).

    Attributes
    ----------
    law
        The feedback law along the nominal.
    command
        The noise-free closed-loop command c_k (K, n) [N m] (the last row repeats the one before).
    free
        (K, n): whether the nominal's command change at k is inside the rate limit (a_k).
    change
        (K, n): the nominal's command change before the limit [N m].
    F, G
        The augmented step (S, N, N) and its torque-noise input (S, N, n).
    entry
        (K, N, 2n): how sample k's measurement noise enters the augmented state (zero for k >= T).
    start
        (N, N): the augmented covariance at sample 0 (y_0's noise in every measurement slot, and in u).
    """

    law: FeedbackLaw
    command: Array
    free: Array
    change: Array
    F: Array
    G: Array
    entry: Array
    start: Array

    @property
    def size(self) -> int:
        """N, the augmented state's size."""
        return int(self.F.shape[1])

    def slot(self, j: int) -> slice:
        """The rows of measurement slot j (y_{k-j}) in the augmented state."""
        n2 = 2 * self.law.n
        return slice(n2 + n2 * j, n2 + n2 * (j + 1))

    @property
    def u(self) -> slice:
        """The rows of the held command's deviation."""
        return slice(self.size - self.law.n, self.size)


def same_controller(a: Controller, b: Controller) -> bool:
    """Whether two controllers are the same value (their arrays compared element by element)."""
    if a is b:
        return True
    return (a.kind == b.kind and a.gain_scale == b.gain_scale and a.delay == b.delay
            and all(np.array_equal(getattr(a, f), getattr(b, f))
                    for f in ("kp", "kd", "measurement_std", "resolution", "torque_rate")))


def closed_roll(law: FeedbackLaw, advance: Advance, x: Array, k0: int, k_end: int,
                previous: Array) -> tuple[Array, Array, Array, int]:
    """Roll the noise-free closed loop from sample k0 to k_end: x (K, 2n) holds the states up to k0 (the
    measured history) and gets the rest; ``previous`` is c_{k0 - 1}. Returns the commands, the rate masks
    and changes (k_end - k0, n) each, and -1 or the first period whose end is not finite."""
    count = k_end - k0
    n = law.n
    cmd, free, change = np.empty((count, n)), np.ones((count, n), dtype=bool), np.zeros((count, n))
    for k in range(k0, k_end):
        c, f, ch = law.command(k, x, previous)
        cmd[k - k0], free[k - k0], change[k - k0] = c, f, ch
        if not advance(k, x, c):
            return cmd, free, change, k
        previous = c
    return cmd, free, change, -1


def augment(law: FeedbackLaw, F: Array, G: Array, p: int, command: Array, free: Array,
            change: Array) -> ClosedLoopSteps:
    """The augmented (Ft, Gt) of the plant's F (S, 2n, 2n), G (S, 2n, n), p steps per period, along the
    closed loop's ``command``, ``free`` and ``change`` (K, n) (module docs)."""
    S, n2, n = G.shape
    K = S // p + 1
    d, T = law.delay, law.tracked
    N = n2 + n2 * (d + 1) + n
    u = slice(N - n, N)
    Ft = np.broadcast_to(np.eye(N), (S, N, N)).copy()
    Ft[:, :n2, :n2] = F
    Ft[:, :n2, u] = G
    Gt = np.zeros((S, N, n))
    Gt[:, :n2] = G
    shift = np.eye(N)  # the sample: y_{k+1} <- x, the older measurements one slot on
    shift[n2:n2 + n2 * (d + 1)] = 0.0
    shift[n2:2 * n2, :n2] = np.eye(n2)
    for j in range(1, d + 1):
        shift[n2 + n2 * j:n2 + n2 * (j + 1), n2 + n2 * (j - 1):n2 + n2 * j] = np.eye(n2)
    last = slice(n2 + n2 * d, n2 + n2 * (d + 1))  # y_{k-d}
    update = np.broadcast_to(np.eye(N), (K, N, N)).copy()  # u <- a (-K y_{k-d}) + (1 - a) u; 0 after T
    update[:, u, :] = 0.0
    Tk = min(T, K)
    a = free[:Tk].astype(float)
    gains = law.gains if law.gains.shape[0] == 1 else law.gains[:Tk]
    update[:Tk, u, last] = -a[:, :, None] * gains
    update[:Tk, u, u] = (1.0 - a)[:, :, None] * np.eye(n)
    entry = np.zeros((K, N, n2))
    e0 = np.zeros((N, n2))
    e0[n2:2 * n2] = np.eye(n2)
    tracked = np.arange(K) < T
    entry[tracked] = update[tracked] @ e0
    ends = np.arange(p - 1, S, p)  # the last step of every period
    sample = update[ends // p + 1] @ shift
    Ft[ends] = sample @ Ft[ends]
    Gt[ends] = sample @ Gt[ends]
    fill = np.zeros((N, n2))  # sample 0: y_0 = v_0 in every slot, y_{j < 0} = y_0
    fill[n2:n2 + n2 * (d + 1)] = np.tile(np.eye(n2), (d + 1, 1))
    if T > 0:
        fill = update[0] @ fill
        start = fill @ law.measurement @ fill.T
    else:
        start = np.zeros((N, N))
    return ClosedLoopSteps(law=law, command=command, free=free, change=change, F=Ft, G=Gt, entry=entry,
                           start=start)


def closed_propagate(loop: ClosedLoopSteps, p: int, W: Array, hold: int = 1) -> Array:
    """The augmented covariance (K, N, N) at every control sample under torque noise of covariance ``W``
    ((n, n) or (S, n, n) per plant step, held ``hold`` steps) and the measurement noise (module docs)."""
    F, G = loop.F, loop.G
    S, N, _ = F.shape
    K = S // p + 1
    R = loop.law.measurement
    gw = G @ W
    meas = np.zeros((S, N, N))
    ends = np.arange(p - 1, S, p)
    ent = loop.entry[ends // p + 1]
    meas[ends] = ent @ R @ np.swapaxes(ent, 1, 2)
    out = np.zeros((K, N, N))
    if hold == 1:
        added = gw @ np.swapaxes(G, 1, 2) + meas
        added[0] += F[0] @ loop.start @ F[0].T  # propagate_white starts from zero
        propagate_white(np.ascontiguousarray(F), np.ascontiguousarray(added), p, out)
        out[0] = loop.start
    else:
        sigma = loop.start.copy()
        out[0] = sigma
        cross = np.zeros((N, G.shape[2]))
        for s in range(S):
            Fs, Gs = F[s], G[s]
            if s % hold == 0:
                cross = np.zeros_like(cross)
            fc = Fs @ cross
            sigma = Fs @ sigma @ Fs.T + fc @ Gs.T + Gs @ fc.T + gw[s] @ Gs.T + meas[s]
            cross = fc + gw[s]
            if (s + 1) % p == 0:
                out[(s + 1) // p] = sigma
    return 0.5 * (out + np.swapaxes(out, 1, 2))


def closed_gain_sensitivity(loop: ClosedLoopSteps, p: int) -> Array:
    """D_k (K, 2n, n): the state's sensitivity to a gain error delta through the closed loop, the torque
    perturbation ``delta * c_k`` of the closed loop's own command, ``D_{s+1} = Ft D + Gt diag(c_k)``."""
    F, G = loop.F, loop.G
    S, N, n = G.shape
    out = np.zeros((S // p + 1, 2 * n, n))
    torque = np.repeat(loop.command[:-1], p, axis=0)
    gt = G * torque[:, None, :]
    D = np.zeros((N, n))
    for s in range(S):
        D = F[s] @ D + gt[s]
        if (s + 1) % p == 0:
            out[(s + 1) // p] = D[:2 * n]
    return out


def rate_flags(loop: ClosedLoopSteps, sigma: Array, t: Array) -> list[str]:
    """The verdict's flag of a torque-rate limit within reach (module docs), from the augmented covariance
    ``sigma`` (K, N, N) at the samples t (K,) [s]: the spread of the change u_k - u_{k-1} is bounded by the
    sum of the two standard deviations (a conservative flag)."""
    law = loop.law
    if not law.limited or law.tracked == 0:
        return []
    last = loop.slot(law.delay)
    worst, where = np.inf, None
    for k in range(min(law.tracked, sigma.shape[0])):
        Kk = law.gain(k)
        cand = np.sqrt(np.maximum(np.einsum("ij,jl,il->i", Kk, sigma[k][last, last], Kk), 0.0))
        prev = np.sqrt(np.maximum(np.diag(sigma[k - 1][loop.u, loop.u]), 0.0)) if k > 0 else 0.0
        sd = cand + prev
        with np.errstate(invalid="ignore", divide="ignore"):
            margin = np.abs(np.abs(loop.change[k]) - law.rate) / sd
        margin = np.where(np.isfinite(law.rate), margin, np.inf)
        i = int(np.argmin(margin))
        if margin[i] < worst:
            worst, where = float(margin[i]), (k, i, float(sd[i]))
    if where is None or not worst <= RATE_SIGMAS:
        return []
    k, i, sd = where
    return [f"the torque-rate limit is within reach: at t = {t[k]:.3f} s joint {i}'s nominal command change "
            f"{loop.change[k, i]:.3g} N m is within {RATE_SIGMAS:g} predicted standard deviations "
            f"({sd:.3g} N m) of its limit {law.rate[i]:.3g} N m per period; the linearisation holds each "
            "side of the limit fixed and does not model trials that cross it"]


def check_loop(law: FeedbackLaw, arm: Arm) -> None:
    """Refuse a law that cannot run along its nominal."""
    if law.gains.shape[0] not in (1, law.hold.shape[0]):
        raise InvalidInputError("the controller's gain table does not match the nominal's samples")
    law.controller.check_arm(arm)
