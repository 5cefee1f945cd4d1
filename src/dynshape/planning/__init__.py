"""The dynamics-shaping planner (paper section III): phases 1-3, braking, comparison trajectories.

``plan_hit(arm, target, velocity)`` is the entry point; each phase is its own module with one
small public function: :func:`hitting_configurations` (phase 1), :func:`reference_path`
(phase 2), :func:`swing_trajectory` (phase 3), :func:`brake`; :func:`comparison_plan` builds the
``fig3``, ``baseline`` and ``hit-config-only`` trajectories of DESIGN §4.
"""

from dynshape.planning.braking import Braking, brake
from dynshape.planning.comparison import COMPARISONS, comparison_plan, fig3_trajectory
from dynshape.planning.ik import NumericalIK, Planar2RIK, TargetIK, default_ik, project_to_target
from dynshape.planning.phase1 import HitFamily, Phase1Result, SearchHistory, hitting_configurations
from dynshape.planning.phase2 import ReferencePath, reference_path
from dynshape.planning.phase3 import SwingTrajectory, hitting_joint_velocity, swing_trajectory
from dynshape.planning.plan import (
    HittingPlan,
    PlanDetails,
    PlannerSettings,
    plan_from_trajectory,
    plan_hit,
    reach,
)
from dynshape.planning.verify import Check, PlanCheck, verify_plan

__all__ = [
    "COMPARISONS",
    "Braking",
    "Check",
    "HitFamily",
    "HittingPlan",
    "NumericalIK",
    "Phase1Result",
    "PlanCheck",
    "PlanDetails",
    "Planar2RIK",
    "PlannerSettings",
    "ReferencePath",
    "SearchHistory",
    "SwingTrajectory",
    "TargetIK",
    "brake",
    "comparison_plan",
    "default_ik",
    "fig3_trajectory",
    "hitting_configurations",
    "hitting_joint_velocity",
    "plan_from_trajectory",
    "plan_hit",
    "project_to_target",
    "reach",
    "reference_path",
    "swing_trajectory",
    "verify_plan",
]
