"""dynshape: robust hitting by dynamics shaping.

Plans robot-arm motions whose output-controllability direction u_max points along the path, so
that torque noise pushes the end-effector along its path instead of across it.

One concept per folder, data flowing one way: model -> dynamics -> analysis -> planning and
simulation -> experiments -> report -> CLI (``dynshape.paper`` holds the paper's constants).

The public names below are imported when first used (PEP 562): ``import dynshape`` itself loads
neither Pinocchio, MuJoCo nor numba, so ``dynshape --version`` and ``--help`` stay fast. So are the
subpackages: ``dynshape.planning`` and the like are attributes once ``dynshape`` is imported.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from dynshape.lazy import lazy_exports

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

#: Where each public name lives: the subpackage or module that exports it.
_HOMES = {
    "dynshape.analysis": (
        "BatSize", "ErrorPrediction", "HitPrediction", "LinearArm", "NoiseDirection", "SingularDirections",
        "axis_angle", "linearise", "noise_direction", "output_controllability", "plan_bat", "predict_errors",
        "predict_hit", "singular_directions", "singular_directions_along",
    ),
    "dynshape.control": ("Controller",),
    "dynshape.errors": (
        "DynshapeError", "InfeasibleError", "InvalidInputError", "ModelError", "OutputError",
        "SimulationError", "UnknownFrameError",
    ),
    "dynshape.experiments.section2": ("Section2Result", "reproduce_section2"),
    "dynshape.model": ("Arm", "ArmSpec", "ModelUncertainty", "reference_arm", "reference_urdf_path"),
    "dynshape.motion": ("SampledMotion", "sample_motion"),
    "dynshape.noise": ("GainError", "GaussianWhiteNoise", "NoiseModel", "NoiseSum", "SignalDependentNoise"),
    "dynshape.planning": ("HitRequest", "HittingPlan", "PlannerSettings", "comparison_plan", "load_plan_arm",
                          "plan_arm", "plan_hit", "plan_task"),
    "dynshape.task": ("HitTask",),
    "dynshape.simulation": ("Brake", "Ensemble", "RolloutEngine", "make_engine", "monte_carlo"),
    "dynshape.trajectory": (
        "ConcatenatedTrajectory", "CubicSplineTrajectory", "JointTrajectory", "QuinticTrajectory",
        "SampledTrajectory",
    ),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "Arm",
    "ArmSpec",
    "BatSize",
    "Brake",
    "ConcatenatedTrajectory",
    "Controller",
    "CubicSplineTrajectory",
    "DynshapeError",
    "Ensemble",
    "ErrorPrediction",
    "GainError",
    "GaussianWhiteNoise",
    "HitPrediction",
    "HitRequest",
    "HitTask",
    "HittingPlan",
    "InfeasibleError",
    "InvalidInputError",
    "JointTrajectory",
    "LinearArm",
    "ModelError",
    "ModelUncertainty",
    "NoiseDirection",
    "NoiseModel",
    "NoiseSum",
    "OutputError",
    "PlannerSettings",
    "QuinticTrajectory",
    "RolloutEngine",
    "SampledMotion",
    "SampledTrajectory",
    "Section2Result",
    "SignalDependentNoise",
    "SimulationError",
    "SingularDirections",
    "UnknownFrameError",
    "axis_angle",
    "comparison_plan",
    "linearise",
    "load_plan_arm",
    "make_engine",
    "monte_carlo",
    "noise_direction",
    "output_controllability",
    "plan_arm",
    "plan_bat",
    "plan_hit",
    "plan_task",
    "predict_errors",
    "predict_hit",
    "reference_arm",
    "reference_urdf_path",
    "reproduce_section2",
    "sample_motion",
    "singular_directions",
    "singular_directions_along",
]


__getattr__, __dir__ = lazy_exports(__name__, _HOME_OF, globals(), __all__)


if TYPE_CHECKING:  # what type checkers and IDEs see; at run time, __getattr__ above
    from dynshape.analysis import (
        BatSize,
        ErrorPrediction,
        HitPrediction,
        LinearArm,
        NoiseDirection,
        SingularDirections,
        axis_angle,
        linearise,
        noise_direction,
        output_controllability,
        plan_bat,
        predict_errors,
        predict_hit,
        singular_directions,
        singular_directions_along,
    )
    from dynshape.control import Controller
    from dynshape.errors import (
        DynshapeError,
        InfeasibleError,
        InvalidInputError,
        ModelError,
        OutputError,
        SimulationError,
        UnknownFrameError,
    )
    from dynshape.experiments.section2 import Section2Result, reproduce_section2
    from dynshape.model import Arm, ArmSpec, reference_arm, reference_urdf_path
    from dynshape.motion import SampledMotion, sample_motion
    from dynshape.noise import GainError, GaussianWhiteNoise, NoiseModel, NoiseSum, SignalDependentNoise
    from dynshape.planning import (
        HitRequest,
        HittingPlan,
        PlannerSettings,
        comparison_plan,
        load_plan_arm,
        plan_arm,
        plan_hit,
        plan_task,
    )
    from dynshape.simulation import Brake, Ensemble, RolloutEngine, make_engine, monte_carlo
    from dynshape.task import HitTask
    from dynshape.trajectory import (
        ConcatenatedTrajectory,
        CubicSplineTrajectory,
        JointTrajectory,
        QuinticTrajectory,
        SampledTrajectory,
    )
