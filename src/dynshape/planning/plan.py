"""The hitting plan: :class:`HittingPlan`, built by :func:`plan_hit` or from any swing trajectory.

``plan_hit`` runs the three phases of the paper's section III and the braking: phase 1 finds every
solution family of hitting configurations, phase 2 traces a reference path from each one inside
the joint limits, the family whose path keeps u_max best aligned with it is chosen (DESIGN §4),
phase 3 builds the swing along that path and braking stops the arm. :func:`plan_from_trajectory`
turns any swing (the comparison trajectories too) into the same exported result, so that the
simulator treats every plan alike.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis import axis_angle
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.nominal import DEFAULT_CONTROL_PERIOD, NominalTorque, nominal_torque
from dynshape.planning._kernel import Kernel
from dynshape.planning.braking import DEFAULT_BRAKE_DAMPING, brake
from dynshape.planning.ik import TargetIK
from dynshape.planning.phase1 import DEFAULT_EPS, Phase1Result, hitting_configurations
from dynshape.planning.phase2 import ReferencePath, reference_path
from dynshape.planning.phase3 import SwingTrajectory, swing_trajectory
from dynshape.planning.verify import PlanCheck, verify_plan
from dynshape.trajectory import JointTrajectory
from dynshape.validation import as_vector

__all__ = [
    "HittingPlan",
    "PlanDetails",
    "PlannerSettings",
    "plan_from_trajectory",
    "plan_hit",
    "reach",
]

Array = NDArray[np.float64]
#: Task speed [m/s] above which a sample counts as "moving" for the alignment statistics.
MOVING_SPEED = 0.05


@dataclass(frozen=True)
class PlannerSettings:
    """The paper's parameters (section IV-A; DESIGN §4). Angles in [rad], SI units.

    ``eps`` phase-1 threshold; ``step_ratio`` the 1/25 of Delta theta_1 = q/25;
    ``max_iterations`` and ``runs`` of the random search; ``gain`` k_s [N]; ``path_damping``
    C_p diagonal [N m s/rad]; ``max_distance`` phase-2 stop [m]; ``n_via`` via configurations;
    ``brake_damping`` C_b diagonal [N m s/rad]; ``stop_speed`` braking stop [m/s].
    """

    eps: float = float(DEFAULT_EPS)
    step_ratio: float = 1.0 / 25.0
    max_iterations: int = 20_000
    runs: int = 8
    gain: float = 0.2
    path_damping: tuple[float, ...] = (0.0, 0.0, 0.2)
    max_distance: float = 0.42
    n_via: int = 9
    brake_damping: tuple[float, ...] = DEFAULT_BRAKE_DAMPING
    stop_speed: float = 1e-3


#: The paper's settings.
DEFAULT_SETTINGS = PlannerSettings()


@dataclass(frozen=True)
class PlanDetails:
    """What phases 1-3 produced, for inspection and the paper's figures 5 and 6.

    ``family_alignment`` (F,) mean angle [rad] between u_max and the phase-2 path of each
    family (NaN outside the joint limits); ``chosen`` the index of the family used; ``seconds``
    wall time per stage (``phase1``, ``phase2``, ``phase3``, ``braking``, ``total``).
    """

    phase1: Phase1Result
    family_alignment: Array
    chosen: int
    reference: ReferencePath
    swing: SwingTrajectory
    seconds: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.family_alignment.shape != (len(self.phase1.families),):
            raise InvalidInputError("`family_alignment` needs one value per phase-1 family")


@dataclass(frozen=True)
class HittingPlan:
    """A planned hit: what was asked, the sampled motion and torque, and what it achieves.

    Attributes
    ----------
    name
        ``'shaped'`` or the comparison's name.
    joint_names
        Joint order of every (., n) array.
    target, hit_velocity
        Asked hitting point (m,) [m] and velocity (m,) [m/s].
    t_hit, control_period
        Hitting time and sample period [s]; ``t_hit`` is on the grid.
    t, q, qd, qdd, tau, tau_hold
        Samples every control period from the start through the end of braking: times (K,) [s],
        joint states (K, n), inverse-dynamics torque and period-held torque (K, n) [N m]
        (see :mod:`dynshape.nominal`).
    p, u_max
        Task point (K, m) [m] and u_max (K, m), sign continuous.
    alignment
        Angle [rad] between u_max and the path tangent (K,), NaN after the hit and where the task
        speed is below 0.05 m/s.
    peak_torque_ratio
        Max |tau| / limit per joint (n,) over the swing (samples and held torques).
    achieved_velocity
        Task velocity J q' at the hitting sample (m,) [m/s].
    details
        Phases 1-3 (:class:`PlanDetails`) for a shaped plan, ``None`` for comparisons.
    """

    name: str
    joint_names: tuple[str, ...]
    target: Array
    hit_velocity: Array
    t_hit: float
    control_period: float
    t: Array
    q: Array
    qd: Array
    qdd: Array
    tau: Array
    tau_hold: Array
    p: Array
    u_max: Array
    alignment: Array
    peak_torque_ratio: Array
    achieved_velocity: Array
    details: PlanDetails | None = None

    def __post_init__(self) -> None:
        k, n, m = self.t.shape[0], len(self.joint_names), self.target.shape[0]
        want = {"q": (k, n), "qd": (k, n), "qdd": (k, n), "tau": (k, n), "tau_hold": (k, n),
                "p": (k, m), "u_max": (k, m), "alignment": (k,), "peak_torque_ratio": (n,),
                "hit_velocity": (m,), "achieved_velocity": (m,)}
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise InvalidInputError(f"`{name}` must have shape {shape}, got {getattr(self, name).shape}")
        if not 0 <= self.hit_index < k or abs(self.t[self.hit_index] - self.t_hit) > 1e-9:
            raise InvalidInputError(f"`t_hit` = {self.t_hit:g} s is not a sample time")

    # -- what the plan achieves -----------------------------------------------------------------
    @property
    def hit_index(self) -> int:
        """Index of the hitting sample."""
        return round((self.t_hit - self.t[0]) / self.control_period)

    @property
    def hit_position(self) -> Array:
        """Task point at the hitting time (m,) [m]."""
        return self.p[self.hit_index]

    @property
    def swing_duration(self) -> float:
        """Time from the start to the hit [s]."""
        return float(self.t_hit - self.t[0])

    @property
    def alignment_stats(self) -> dict[str, float]:
        """``mean``, ``max``, ``at_hit`` of :attr:`alignment` in [rad]."""
        a = self.alignment[np.isfinite(self.alignment)]
        at_hit = self.alignment[self.hit_index]
        return {"mean": float(a.mean()) if a.size else float("nan"),
                "max": float(a.max()) if a.size else float("nan"), "at_hit": float(at_hit)}

    @property
    def nominal(self) -> NominalTorque:
        """The samples as a :class:`~dynshape.nominal.NominalTorque` (what the simulator replays)."""
        return NominalTorque(t=self.t, q=self.q, qd=self.qd, qdd=self.qdd, tau=self.tau,
                             tau_hold=self.tau_hold, control_period=self.control_period)

    # -- checking and files ---------------------------------------------------------------------
    def verify(self, arm: Arm, **tolerances: float) -> PlanCheck:
        """Recompute the checks from the samples and ``arm`` (see :func:`verify_plan`)."""
        return verify_plan(self, arm, **tolerances)

    def save(self, path: str | Path) -> Path:
        """Write the NPZ of DESIGN §5 (plus phases 1-3) atomically; returns the path."""
        from dynshape.planning.export import save_npz

        return save_npz(self, path)

    def save_csv(self, path: str | Path) -> Path:
        """Write one CSV row per control period (t, q, qd, qdd, tau, tau_hold) atomically."""
        from dynshape.planning.export import save_csv

        return save_csv(self, path)

    @staticmethod
    def load(path: str | Path) -> HittingPlan:
        """Read a plan written by :meth:`save`."""
        from dynshape.planning.export import load_npz

        return load_npz(path)


def reach(arm: Arm) -> tuple[Array, float]:
    """(base (m,) [m], radius [m]): the first joint's position and an upper bound on the reach."""
    kern = Kernel(arm)
    zero = np.zeros(arm.n)
    pin.forwardKinematics(kern.model, kern.data, zero)
    pts = [kern.data.oMi[j].translation.copy() for j in range(1, kern.model.njoints)]
    pin.framesForwardKinematics(kern.model, kern.data, zero)
    pts.append(kern.data.oMf[kern.fid].translation.copy())
    radius = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts)))
    return pts[0][list(arm.task_axes)], radius


def plan_hit(
    arm: Arm,
    target: ArrayLike,
    velocity: ArrayLike,
    *,
    method: str = "scan",
    seed: int | np.random.Generator = 0,
    k: str | float | ArrayLike = "auto",
    control_period: float = DEFAULT_CONTROL_PERIOD,
    settings: PlannerSettings = DEFAULT_SETTINGS,
    ik: TargetIK | None = None,
) -> HittingPlan:
    """Plan the shaped hit of ``target`` (m,) [m] with task velocity ``velocity`` (m,) [m/s].

    ``method`` is phase 1's search (``'scan'`` or ``'random'``, with ``seed``); ``k`` is eq. (6)'s
    vector (``'auto'``, a scalar or (n,)); ``ik`` overrides the redundancy parametrisation.

    Raises
    ------
    InvalidInputError
        Bad shapes, NaN, a zero velocity, an unknown method.
    InfeasibleError
        A target out of reach, no hitting configuration, or a speed beyond the torque limits.
    """
    clock = time.perf_counter()
    p_h, v = _check_request(arm, target, velocity)
    phase1 = hitting_configurations(
        arm, p_h, v, method=method, ik=ik, eps=settings.eps, step_ratio=settings.step_ratio,
        max_iterations=settings.max_iterations, runs=settings.runs, seed=seed,
    )
    t1 = time.perf_counter()
    paths = {i: reference_path(arm, f.q, v, gain=settings.gain, damping=settings.path_damping,
                               max_distance=settings.max_distance)
             for i, f in enumerate(phase1.families) if f.within_limits}
    if not paths:
        raise InfeasibleError("every hitting configuration phase 1 found is outside the joint limits")
    align = np.array([paths[i].mean_alignment if i in paths else np.nan
                      for i in range(len(phase1.families))])
    chosen = int(np.nanargmin(align))
    t2 = time.perf_counter()
    swing = swing_trajectory(arm, paths[chosen], v, k=k, n_via=settings.n_via,
                             control_period=control_period)
    t3 = time.perf_counter()
    plan = plan_from_trajectory(arm, swing.trajectory, name="shaped", target=p_h, hit_velocity=v,
                                control_period=control_period, settings=settings)
    t4 = time.perf_counter()
    seconds = {"phase1": t1 - clock, "phase2": t2 - t1, "phase3": t3 - t2, "braking": t4 - t3,
               "total": t4 - clock}
    details = PlanDetails(phase1=phase1, family_alignment=align, chosen=chosen,
                          reference=paths[chosen], swing=swing, seconds=seconds)
    return _with_details(plan, details)


def _check_request(arm: Arm, target: ArrayLike, velocity: ArrayLike) -> tuple[Array, Array]:
    p_h = as_vector("target", target, arm.m)
    v = as_vector("velocity", velocity, arm.m)
    if not np.linalg.norm(v) > 0:
        raise InvalidInputError("`velocity` must be non-zero: it sets the hitting direction")
    base, radius = reach(arm)
    dist = float(np.linalg.norm(p_h - base))
    if dist > radius:
        raise InfeasibleError(
            f"target {np.round(p_h, 4).tolist()} m is outside the workspace: it is {dist:.3f} m "
            f"from the arm's base, and the arm reaches at most {radius:.3f} m"
        )
    return p_h, v


def _with_details(plan: HittingPlan, details: PlanDetails) -> HittingPlan:
    return replace(plan, details=details)


def plan_from_trajectory(
    arm: Arm,
    swing: JointTrajectory,
    *,
    name: str,
    target: ArrayLike,
    hit_velocity: ArrayLike,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    settings: PlannerSettings = DEFAULT_SETTINGS,
) -> HittingPlan:
    """Sample ``swing`` (hit at its end), brake after it, and export it as a :class:`HittingPlan`.

    The swing's duration must be a whole number of control periods. ``target`` (m,) [m] and
    ``hit_velocity`` (m,) [m/s] are what the swing was asked to do (recorded, not enforced).
    """
    p_h = as_vector("target", target, arm.m)
    v = as_vector("hit_velocity", hit_velocity, arm.m)
    steps = swing.duration / control_period
    if abs(steps - round(steps)) > 1e-6:
        raise InvalidInputError(
            f"the swing lasts {swing.duration:g} s, not a whole number of control periods "
            f"({control_period:g} s)"
        )
    nt = nominal_torque(arm, swing, control_period=control_period)
    stop = brake(arm, nt.q[-1], nt.qd[-1], t_start=float(nt.t[-1]), damping=settings.brake_damping,
                 speed_tol=settings.stop_speed, control_period=control_period)
    t = np.concatenate([nt.t[:-1], stop.t])
    q = np.vstack([nt.q[:-1], stop.q])
    qd = np.vstack([nt.qd[:-1], stop.qd])
    qdd = np.vstack([nt.qdd[:-1], stop.qdd])
    kern = Kernel(arm)
    tau = kern.inverse_dynamics_batch(q, qd, qdd)
    tau_hold = np.vstack([nt.tau_hold[:-1], stop.tau_hold])
    hit = nt.t.size - 1
    swing_peak = np.maximum(np.abs(nt.tau).max(axis=0), np.abs(nt.tau_hold[:-1]).max(axis=0))
    p = kern.position_batch(q)
    u = kern.u_max_batch(q)
    vel = kern.task_velocity_batch(q, qd)
    moving = (np.linalg.norm(vel, axis=1) > MOVING_SPEED) & (np.arange(t.size) <= hit)
    align = np.where(moving, axis_angle(u, vel), np.nan)
    return HittingPlan(
        name=name, joint_names=arm.joint_names, target=p_h, hit_velocity=v, t_hit=float(t[hit]),
        control_period=float(control_period), t=t, q=q, qd=qd, qdd=qdd, tau=tau,
        tau_hold=tau_hold, p=p, u_max=u, alignment=align,
        peak_torque_ratio=swing_peak / arm.torque_limits, achieved_velocity=vel[hit],
    )
