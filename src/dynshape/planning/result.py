"""The result of planning a hit: :class:`HittingPlan` (what was asked, the motion, what it achieves).

A plan checks itself (:meth:`HittingPlan.verify`, :mod:`dynshape.planning.verify`), records the
arm it was planned for (:attr:`HittingPlan.arm`) and writes and reads its own files: the NPZ of
docs/design.md §5 and a controller CSV (:class:`~dynshape.planning.plan_file.PlanFile`, the codec, kept
apart), the ROS ``JointTrajectory`` message (:meth:`HittingPlan.to_joint_trajectory`,
:meth:`HittingPlan.save_ros_json`; :mod:`dynshape.planning.ros`).

:func:`~dynshape.planning.plan.plan_hit` builds a plan; this module does not plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis.bat import BatBall, BatSize, plan_bat
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.motion import COAST_WINDOW, SampledMotion, coast_after
from dynshape.planning.arm_record import PlannedArm
from dynshape.planning.details import PlanDetails, RobustChoice
from dynshape.planning.plan_file import PlanFile
from dynshape.planning.ros import joint_trajectory
from dynshape.planning.verify import PlanCheck, verify_plan
from dynshape.task import HitTask

__all__ = ["HittingPlan", "PlanDetails", "PlannedArm"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class HittingPlan(PlanFile):
    """A planned hit: what was asked, the sampled motion and torque, and what it achieves.

    Attributes
    ----------
    name
        ``'shaped'`` or the comparison's name.
    joint_names
        Joint order of every (., n) array.
    target, hit_velocity
        Asked hitting point (m,) [m] and velocity (m,) [m/s].
    t_hit
        Hitting time [s], on the control grid.
    nominal
        The sampled motion and its torque every control period from the start through the end of
        braking (:class:`~dynshape.motion.SampledMotion`: ``t`` (K,) [s], ``q``, ``qd``, ``qdd``
        (K, n), ``tau`` and ``tau_hold`` (K, n) [N m], ``control_period`` [s]); the plan's ``t``,
        ``q``, ... ``control_period`` read through to it.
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
    robust
        For a plan of the robust planner, the choice of
        :func:`~dynshape.planning.robust.optimise_hit` (decision variables, predicted P_hit, the
        search's history); ``None`` otherwise.
    arm
        The arm the plan was planned for (:class:`~dynshape.planning.arm_record.PlannedArm`: its
        description and effective URDF), written into the plan's file; ``None`` for a plan read
        from a file written before plans recorded it. :func:`~dynshape.planning.arm_record.plan_arm`
        builds it again or checks a given arm against it.
    task
        The user's task the plan was made for (:class:`~dynshape.task.HitTask`: start, hit time,
        run-up, moving ball, success tolerance; docs/design.md §8), written into the plan's file;
        ``None`` where the plan was made without one (and for a file written before plans recorded
        it).

    The files: :meth:`save` (NPZ), :meth:`save_csv` and :meth:`load`
    (:class:`~dynshape.planning.plan_file.PlanFile`).
    """

    name: str
    joint_names: tuple[str, ...]
    target: Array
    hit_velocity: Array
    t_hit: float
    nominal: SampledMotion
    p: Array
    u_max: Array
    alignment: Array
    peak_torque_ratio: Array
    achieved_velocity: Array
    details: PlanDetails | None = None
    robust: RobustChoice | None = None
    arm: PlannedArm | None = None
    task: HitTask | None = None

    def __post_init__(self) -> None:
        if self.task is not None and not isinstance(self.task, HitTask):
            raise InvalidInputError(f"`task` must be a HitTask or None, got {type(self.task).__name__}")
        if self.arm is not None and not isinstance(self.arm, PlannedArm):
            raise InvalidInputError(f"`arm` must be a PlannedArm or None, got {type(self.arm).__name__}")
        if not isinstance(self.nominal, SampledMotion):
            raise InvalidInputError(f"`nominal` must be a SampledMotion, got {type(self.nominal).__name__}")
        k, n, m = self.t.shape[0], len(self.joint_names), self.target.shape[0]
        want = {"q": (k, n), "p": (k, m), "u_max": (k, m), "alignment": (k,), "peak_torque_ratio": (n,),
                "hit_velocity": (m,), "achieved_velocity": (m,)}
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise InvalidInputError(f"`{name}` must have shape {shape}, got {getattr(self, name).shape}")
        if not 0 <= self.hit_index < k or abs(self.t[self.hit_index] - self.t_hit) > 1e-9:
            raise InvalidInputError(f"`t_hit` = {self.t_hit:g} s is not a sample time")
        if self.task is not None and not (
                self.task.target.shape == self.target.shape
                and np.allclose(self.task.target, self.target, rtol=0, atol=1e-12)
                and np.allclose(self.task.velocity, self.hit_velocity, rtol=0, atol=1e-12)):
            raise InvalidInputError("`task` asks another hit than the plan's `target` and `hit_velocity`: "
                                    f"task {self.task.target.tolist()} m at "
                                    f"{self.task.velocity.tolist()} m/s, "
                                    f"plan {self.target.tolist()} m at {self.hit_velocity.tolist()} m/s")

    @property
    def objective(self) -> str:
        """The planner that made the plan: ``'robust'`` (the robust planner) or ``'paper'``."""
        return "robust" if self.robust is not None else "paper"

    # -- the sampled motion (read through to the nominal record) ---------------------------------
    @property
    def t(self) -> Array:
        """Sample times (K,) [s]."""
        return self.nominal.t

    @property
    def q(self) -> Array:
        """Joint positions (K, n) [rad]."""
        return self.nominal.q

    @property
    def qd(self) -> Array:
        """Joint velocities (K, n) [rad/s]."""
        return self.nominal.qd

    @property
    def qdd(self) -> Array:
        """Joint accelerations (K, n) [rad/s^2]."""
        return self.nominal.qdd

    @property
    def tau(self) -> Array:
        """Inverse-dynamics torque at the samples (K, n) [N m]."""
        return self.nominal.tau

    @property
    def tau_hold(self) -> Array:
        """Torque to hold over each control period (K, n) [N m]."""
        return self.nominal.tau_hold

    @property
    def control_period(self) -> float:
        """Sample period [s]."""
        return self.nominal.control_period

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

    def coasting(self, *, window: float = COAST_WINDOW) -> SampledMotion:
        """What the experiment sends: ``tau_hold`` up to the hit, then nothing for ``window`` [s]
        (:func:`~dynshape.motion.coast_after` of the swing)."""
        return coast_after(self.nominal.window(0, self.hit_index + 1), window=window)

    def bat(self, arm: Arm, size: BatSize | None = None, *,
            ball_velocity: ArrayLike | None = None) -> BatBall:
        """The bat this plan hits with on ``arm``: facing :attr:`hit_velocity` at the plan's own
        hitting configuration, the ball at :attr:`target` at :attr:`t_hit`, moving at
        ``ball_velocity`` (m,) [m/s] (:func:`~dynshape.analysis.bat.plan_bat`). Defaults: the plan's
        task's (a ``task`` attribute, when the plan carries one: its ``bat`` and ``ball_velocity``),
        else the paper's sizes and a ball at rest."""
        task = getattr(self, "task", None)
        if task is not None:
            size = task.bat if size is None else size
            ball_velocity = task.ball_velocity if ball_velocity is None else ball_velocity
        return plan_bat(arm, self.q[self.hit_index], self.hit_velocity, self.target, size,
                        ball_velocity=ball_velocity, hit_time=self.t_hit)

    # -- checking and the ROS message (the NPZ and the CSV: PlanFile) ---------------------------
    def verify(self, arm: Arm, **tolerances: float) -> PlanCheck:
        """Recompute the checks from the samples and ``arm`` (see :func:`verify_plan`)."""
        return verify_plan(self, arm, **tolerances)

    def to_joint_trajectory(self) -> dict[str, Any]:
        """The plan as a ROS ``trajectory_msgs/JointTrajectory`` message (a dict of plain values):
        one point per control period with ``positions``, ``velocities``, ``accelerations`` and as
        ``effort`` the torque to hold over that period (:mod:`dynshape.planning.ros`)."""
        return joint_trajectory(self).to_message()

    def save_ros_json(self, path: str | Path) -> Path:
        """Write :meth:`to_joint_trajectory` as JSON atomically; read it back with
        :meth:`RosJointTrajectory.load <dynshape.planning.ros.RosJointTrajectory.load>`."""
        return joint_trajectory(self).save(path)
