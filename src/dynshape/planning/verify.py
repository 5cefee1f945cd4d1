"""Checks that a :class:`~dynshape.planning.result.HittingPlan` recomputes from its own samples.

Every check is recomputed with the public :class:`~dynshape.model.Arm` and
:mod:`dynshape.analysis` (not :class:`dynshape.dynamics.Dynamics`), so it is an independent look at the
stored arrays. A failed check says what it measured and what is allowed
(:meth:`PlanCheck.failures`: ``"alignment_mean 5.4° > 5° allowed"``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import axis_angle, singular_directions, singular_directions_along
from dynshape.analysis.bat import BatBall, bat_frames, plan_bat
from dynshape.analysis.hitting import evaluate_hits
from dynshape.errors import InvalidInputError
from dynshape.model import Arm

__all__ = ["DEFAULT_TOLERANCES", "Check", "CheckablePlan", "PlanCheck", "clearance", "swing_clearance",
           "swing_clearances", "verify_plan"]

#: Default limits of :func:`verify_plan` (SI units, angles in [rad]).
DEFAULT_TOLERANCES = {
    "position": 1e-4,  # [m] task point at the hit vs target
    "velocity": 5e-3,  # relative error of the hitting velocity
    "torque": 1e-9,  # relative excess over the torque limits allowed
    "dynamics": 1e-8,  # [N m] stored tau vs inverse dynamics of stored q, qd, qdd
    "deviation": float(np.deg2rad(1e-3)),  # u_max at the hitting configuration vs u_t
    "alignment_mean": float(np.deg2rad(5.0)),
    "alignment_hit": float(np.deg2rad(1e-2)),
    "clearance": 0.0,  # [m] the bat's gap to the ball before the final approach must exceed this
}
#: Samples of the noise-free coast after the hit in which the clearance check looks for the first
#: contact (the ball's centre is at the target at the hit, so the front face has touched it by then).
_CLEARANCE_COAST = 20


@dataclass(frozen=True)
class Check:
    """One check: its ``name``, the measured ``value``, the ``limit`` and whether it ``passed``;
    ``above``: the value must exceed the limit (a lower bound, e.g. ``clearance``), not stay within it."""

    name: str
    value: float
    limit: float
    passed: bool
    unit: str
    above: bool = False

    def __str__(self) -> str:
        mark = "ok  " if self.passed else "FAIL"
        return f"{mark} {self.name:<20} {self.value:.4g} {self.unit} (limit {self.limit:.4g})"

    @property
    def verdict(self) -> str:
        """The check in one phrase with its value, limit and unit, e.g. ``"alignment_mean 5.4° >
        5° allowed"``, ``"hit_velocity 0.012 > 0.005 allowed (relative error)"`` (``<=`` where it
        passed); a lower bound: ``"clearance 0 m <= 0 m, the least allowed"``."""
        unit, tail = {"deg": ("°", ""), "(rel)": ("", " (relative error)"),
                      "x limit": ("", " (times the torque limit)")}.get(self.unit, (f" {self.unit}", ""))
        if self.above:
            sign = ">" if self.passed else "<="
            least = f"{self.limit:.3g}{unit}, the least allowed{tail}"
            return f"{self.name} {self.value:.3g}{unit} {sign} {least}"
        sign = "<=" if self.passed else ">"
        return f"{self.name} {self.value:.3g}{unit} {sign} {self.limit:.3g}{unit} allowed{tail}"


@dataclass(frozen=True)
class PlanCheck:
    """All checks of one plan; ``ok`` when every one passed."""

    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> tuple[str, ...]:
        """Names of the checks that failed."""
        return tuple(c.name for c in self.checks if not c.passed)

    def failures(self) -> list[str]:
        """Each failed check with its value, its limit and the unit (:attr:`Check.verdict`), e.g.
        ``["alignment_mean 5.4° > 5° allowed"]``; empty when every check passed."""
        return [c.verdict for c in self.checks if not c.passed]

    def __getitem__(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def __str__(self) -> str:
        return "\n".join(str(c) for c in self.checks)


class CheckablePlan(Protocol):
    """What :func:`verify_plan` reads of a plan (a :class:`~dynshape.planning.result.HittingPlan`
    is one): the asked target (m,) [m] and velocity (m,) [m/s], the samples (K, n), the hitting
    sample, and ``details`` (not ``None`` for a shaped plan)."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def target(self) -> NDArray[np.float64]: ...
    @property
    def hit_velocity(self) -> NDArray[np.float64]: ...
    @property
    def hit_index(self) -> int: ...
    @property
    def q(self) -> NDArray[np.float64]: ...
    @property
    def qd(self) -> NDArray[np.float64]: ...
    @property
    def qdd(self) -> NDArray[np.float64]: ...
    @property
    def tau(self) -> NDArray[np.float64]: ...
    @property
    def tau_hold(self) -> NDArray[np.float64]: ...
    @property
    def t(self) -> NDArray[np.float64]: ...
    @property
    def details(self) -> Any: ...


def verify_plan(plan: CheckablePlan, arm: Arm, **tolerances: float) -> PlanCheck:
    """Recompute a plan's checks on ``arm``; override any of :data:`DEFAULT_TOLERANCES` by name.

    Always: hit position, hitting velocity, torques within limits over the swing (samples and
    held torques), joint limits, stored ``tau`` equal to inverse dynamics, and the bat's clearance
    from the ball (:func:`clearance`; the plan's ``task``, when it has one, gives the bat's and
    ball's sizes and the ball's velocity, else the paper's sizes and a ball at rest). For a shaped plan
    (one with ``details``) also: the hitting configuration's deviation and the alignment of
    u_max with the swing (mean over moving samples, and at the hit).
    """
    unknown = set(tolerances) - set(DEFAULT_TOLERANCES)
    if unknown:
        raise InvalidInputError(
            f"unknown tolerance(s) {sorted(unknown)}; choose from {', '.join(DEFAULT_TOLERANCES)}"
        )
    tol = {**DEFAULT_TOLERANCES, **tolerances}
    if tuple(plan.joint_names) != arm.joint_names:
        raise InvalidInputError(f"the plan is for joints {plan.joint_names}, the arm has {arm.joint_names}")
    h = plan.hit_index
    q_h, qd_h = plan.q[h], plan.qd[h]
    checks = []
    pos_err = float(np.linalg.norm(arm.position(q_h) - plan.target))
    checks.append(Check("hit_position", pos_err, tol["position"], pos_err <= tol["position"], "m"))
    v = arm.jacobian(q_h) @ qd_h
    scale = max(float(np.linalg.norm(plan.hit_velocity)), 1e-3)
    v_err = float(np.linalg.norm(v - plan.hit_velocity)) / scale
    checks.append(Check("hit_velocity", v_err, tol["velocity"], v_err <= tol["velocity"], "(rel)"))
    swing_tau = np.vstack([plan.tau[:h], plan.tau_hold[:h]])  # row h is braking's
    ratio = float(np.max(np.abs(swing_tau) / arm.torque_limits))
    checks.append(Check("torque_limits", ratio, 1.0 + tol["torque"], ratio <= 1.0 + tol["torque"],
                        "x limit"))
    excess = float(np.max(np.maximum(plan.q - arm.upper_limits, arm.lower_limits - plan.q)))
    checks.append(Check("joint_limits", excess, 1e-9, excess <= 1e-9, "rad"))
    tau = arm.inverse_dynamics_batch(plan.q, plan.qd, plan.qdd)
    dyn = float(np.max(np.abs(tau - plan.tau)))
    checks.append(Check("inverse_dynamics", dyn, tol["dynamics"], dyn <= tol["dynamics"], "N m"))
    task = getattr(plan, "task", None)
    geometry = plan_bat(arm, q_h, plan.hit_velocity, plan.target, getattr(task, "bat", None),
                        ball_velocity=getattr(task, "ball_velocity", None), hit_time=float(plan.t[h]))
    gap, sound = clearance(plan, arm, geometry)
    passed = sound and gap > tol["clearance"]
    checks.append(Check("clearance", gap, tol["clearance"], passed, "m", above=True))
    if plan.details is not None:
        u_t = plan.hit_velocity / np.linalg.norm(plan.hit_velocity)
        dev = float(axis_angle(singular_directions(arm, q_h).u_max, u_t))
        checks.append(Check("hit_configuration", np.rad2deg(dev), np.rad2deg(tol["deviation"]),
                            dev <= tol["deviation"], "deg"))
        swing = slice(0, h + 1)
        vel = np.einsum("kmn,kn->km", arm.jacobian_batch(plan.q[swing]), plan.qd[swing])
        moving = np.linalg.norm(vel, axis=1) > 0.05
        u = singular_directions_along(arm, plan.q[swing][moving]).u_max
        ang = axis_angle(u, vel[moving])
        mean, at_hit = float(ang.mean()), float(ang[-1])
        checks.append(Check("alignment_mean", np.rad2deg(mean), np.rad2deg(tol["alignment_mean"]),
                            mean <= tol["alignment_mean"], "deg"))
        checks.append(Check("alignment_hit", np.rad2deg(at_hit), np.rad2deg(tol["alignment_hit"]),
                            at_hit <= tol["alignment_hit"], "deg"))
    return PlanCheck(tuple(checks))


def clearance(plan: CheckablePlan, arm: Arm, geometry: BatBall) -> tuple[float, bool]:
    """The noise-free swing's clearance from the ball: (gap [m], sound) (docs/design.md §8).

    The bat (:func:`~dynshape.analysis.bat.bat_frames`, the evaluator's shape: the plate or paddle
    grown by the ball's radius) follows the plan's samples up to the hit, then the constant-velocity
    coast for :data:`_CLEARANCE_COAST` samples; the ball is ``geometry.ball_at(t)``. At each sample the
    gap is the distance from the ball's centre to the bat minus the ball's radius (negative: overlap).
    The nominal hit's contact is the first sample with the bat on the ball (gap <= 0) after the last
    sample up to the hit at which it was clear; the *final approach* is the run of samples ending
    there over which the gap only falls; the clearance is the smallest gap at the samples before it
    (the start's gap when the whole swing approaches the ball), 0 if the bat touches the ball
    anywhere before it or is on it from the start. ``sound``: the
    evaluator's first contact (:func:`~dynshape.analysis.hitting.evaluate_hits`) is a hit (not a
    foul) inside the final approach; where it is not, the gap reported is 0.
    """
    return swing_clearance(arm, np.asarray(plan.t, dtype=float), np.asarray(plan.q, dtype=float),
                           np.asarray(plan.qd[plan.hit_index], dtype=float), plan.hit_index, geometry)


def swing_clearance(arm: Arm, t: NDArray[np.float64], q: NDArray[np.float64], qd_h: NDArray[np.float64],
                    h: int, geometry: BatBall, *,
                    position: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None
                    ) -> tuple[float, bool]:
    """:func:`clearance` of the swing sampled at ``t`` (K,) with configurations ``q`` (K, n), its hit at
    sample ``h`` with joint velocity ``qd_h`` (n,): the same check on arrays (the task planner's
    constraint). ``position``: the task points (K, m) of configurations (K, n), batched (the task
    planner passes the compiled :meth:`Dynamics.position <dynshape.dynamics.Dynamics.position>`);
    default :meth:`Arm.position_batch <dynshape.model.Arm.position_batch>`, the independent one
    :func:`verify_plan` uses."""
    value, sound = swing_clearances(arm, t, q[None], qd_h[None], h, geometry, position=position)
    return float(value[0]), bool(sound[0])


def swing_clearances(arm: Arm, t: NDArray[np.float64], q: NDArray[np.float64], qd_h: NDArray[np.float64],
                     h: int, geometry: BatBall, *,
                     position: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None
                     ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`swing_clearance` of L swings with one bat and ball: configurations ``q`` (L, K, n),
    hitting velocities ``qd_h`` (L, n); the gaps (L,) and whether sound (L,), with one batched bat
    and evaluator call (the task planner's gradients)."""
    q = q[:, : h + 1]
    n_swings, _, n = q.shape
    dt = float(t[1] - t[0]) if len(t) > 1 else 1e-3
    extra = np.arange(1, _CLEARANCE_COAST + 1)[None, :, None] * dt
    q = np.concatenate([q, q[:, -1:] + extra * qd_h[:, None]], axis=1)
    k = q.shape[1]
    t = t[0] + dt * np.arange(k)
    gaps, pos, normal, face = _gaps(arm, geometry, np.tile(t, n_swings), q.reshape(-1, n), position)
    gaps = gaps.reshape(n_swings, k)
    out = evaluate_hits(t, pos.reshape(n_swings, k, -1), normal.reshape(n_swings, k, -1),
                        face.reshape(n_swings, k, -1), geometry)
    value, sound = np.zeros(n_swings), np.zeros(n_swings, dtype=bool)
    for j, gap in enumerate(gaps):
        # the nominal hit's contact: the first sample with the bat on the ball after the last sample up
        # to the hit at which it was clear of it
        clear = np.flatnonzero(gap[: h + 1] > 0)
        if clear.size == 0:
            continue  # on the ball from the start to the hit
        on = np.flatnonzero(gap[clear[-1]:] <= 0)
        k_c = int(clear[-1] + on[0]) if on.size else k - 1
        k_a = k_c  # the final approach: back from k_c while the gap falls
        while k_a > 0 and gap[k_a - 1] > gap[k_a]:
            k_a -= 1
        before = gap[:k_a] if k_a > 0 else gap[:1]
        if bool(out.hit[j]) and bool(out.contact_time[j] >= t[k_a] - 1e-12):
            value[j], sound[j] = max(before.min(), 0.0), True
    return value, sound


def _gaps(arm: Arm, geometry: BatBall, t: NDArray[np.float64], q: NDArray[np.float64],
          position: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None
          ) -> tuple[NDArray[np.float64], ...]:
    """The gaps [m] (K,) of the bat to the ball (the distance of the ball's centre from the bat less
    its radius) at configurations ``q`` (K, n) at times ``t`` (K,) [s], and the task points, bat
    normals and faces (K, m) there."""
    pos = arm.position_batch(q) if position is None else position(q)
    normal, face = bat_frames(arm, geometry, q)
    rel = geometry.ball_at(t) - pos
    r, w, th = geometry.ball_radius, geometry.bat_width / 2, geometry.bat_thickness
    if geometry.dim == 3:
        local = np.stack([np.sum(rel * face, axis=1), np.sum(rel * np.cross(normal, face), axis=1),
                          np.sum(rel * normal, axis=1)], axis=1)
        lo, hi = np.array([-w, -w, -th]), np.array([w, w, 0.0])
    else:
        local = np.stack([np.sum(rel * face, axis=1), np.sum(rel * normal, axis=1)], axis=1)
        lo, hi = np.array([-w, -th]), np.array([w, 0.0])
    return np.linalg.norm(local - np.clip(local, lo, hi), axis=1) - r, pos, normal, face
