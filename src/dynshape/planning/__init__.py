"""The dynamics-shaping planner (paper section III): phases 1-3, braking, comparison trajectories.

``plan_hit(arm, target, velocity)`` is the entry point (:mod:`~dynshape.planning.plan`); it checks
what it is asked once (a :class:`HitRequest`, :mod:`~dynshape.planning.request`) and returns a
:class:`HittingPlan` (:mod:`~dynshape.planning.result`: the result and its checks; its files and the
arm it records: :mod:`~dynshape.planning.plan_file`) under :class:`PlannerSettings`
(:mod:`~dynshape.planning.settings`). Two planners: ``'paper'`` (the paper's phases) and
``'robust'``, the task planner (:func:`plan_task`, :mod:`~dynshape.planning.task_planner`: the
swing of the highest predicted success of a :class:`~dynshape.task.HitTask`, a boundary quintic
plus a B-spline, :mod:`~dynshape.planning.swing`); :func:`optimise_hit`
(:mod:`~dynshape.planning.robust`) is the earlier quintic-only search, kept for the attribution of
its gains. Each phase is its own module with one
small public function: :func:`hitting_configurations` (phase 1), :func:`reference_path`
(phase 2), :func:`swing_trajectory` (phase 3), :func:`braking_motion`; :func:`comparison_plan`
builds the ``fig3``, ``baseline`` and ``hit-config-only`` trajectories of docs/design.md §4;
:mod:`~dynshape.planning.ros` exports a plan as a ROS ``JointTrajectory`` message.
"""

from dynshape.planning.arm_record import PlannedArm, plan_arm
from dynshape.planning.braking import braking_motion
from dynshape.planning.comparison import COMPARISONS, comparison_plan, fig3_trajectory
from dynshape.planning.details import PlanDetails, RobustChoice, TaskChoice
from dynshape.planning.ik import (
    NumericalIK,
    Planar2RIK,
    TargetIK,
    default_ik,
    project_to_target,
    project_within_limits,
)
from dynshape.planning.phase1 import HitFamily, Phase1Result, SearchHistory, hitting_configurations
from dynshape.planning.phase2 import ReferencePath, reference_path
from dynshape.planning.phase3 import SwingTrajectory, hitting_joint_velocity, swing_trajectory
from dynshape.planning.plan import PLANNERS, plan_from_trajectory, plan_hit, plan_task
from dynshape.planning.plan_file import load_plan_arm
from dynshape.planning.request import HitRequest
from dynshape.planning.result import HittingPlan
from dynshape.planning.robust import optimise_hit
from dynshape.planning.ros import RosJointTrajectory, joint_trajectory
from dynshape.planning.settings import DEFAULT_SETTINGS, PlannerSettings
from dynshape.planning.swing import ShapedSwing
from dynshape.planning.verify import Check, PlanCheck, verify_plan

__all__ = [
    "COMPARISONS",
    "DEFAULT_SETTINGS",
    "PLANNERS",
    "Check",
    "HitFamily",
    "HitRequest",
    "HittingPlan",
    "NumericalIK",
    "Phase1Result",
    "PlanCheck",
    "PlanDetails",
    "Planar2RIK",
    "PlannedArm",
    "PlannerSettings",
    "ReferencePath",
    "RobustChoice",
    "RosJointTrajectory",
    "SearchHistory",
    "ShapedSwing",
    "SwingTrajectory",
    "TargetIK",
    "TaskChoice",
    "braking_motion",
    "comparison_plan",
    "default_ik",
    "fig3_trajectory",
    "hitting_configurations",
    "hitting_joint_velocity",
    "joint_trajectory",
    "load_plan_arm",
    "optimise_hit",
    "plan_arm",
    "plan_from_trajectory",
    "plan_hit",
    "plan_task",
    "project_to_target",
    "project_within_limits",
    "reference_path",
    "swing_trajectory",
    "verify_plan",
]
