"""dynshape: robust hitting by dynamics shaping.

Plans robot-arm motions whose output-controllability direction u_max points along the path, so
that torque noise pushes the end-effector along its path instead of across it.

One concept per folder, data flowing one way: model -> dynamics -> analysis -> planning and
simulation -> experiments -> report -> CLI (``dynshape.paper`` holds the paper's constants).
"""

from __future__ import annotations

import logging

from dynshape.analysis import (
    ErrorPrediction,
    HitPrediction,
    LinearArm,
    NoiseDirection,
    SingularDirections,
    axis_angle,
    linearise,
    noise_direction,
    output_controllability,
    predict_errors,
    predict_hit,
    singular_directions,
    singular_directions_along,
)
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
from dynshape.model import Arm, reference_arm, reference_urdf_path
from dynshape.noise import GaussianWhiteNoise, NoiseModel
from dynshape.planning import HittingPlan, PlannerSettings, comparison_plan, plan_hit
from dynshape.simulation import (
    Brake,
    Ensemble,
    RolloutEngine,
    make_engine,
    monte_carlo,
)
from dynshape.trajectory import (
    ConcatenatedTrajectory,
    CubicSplineTrajectory,
    JointTrajectory,
    QuinticTrajectory,
    SampledTrajectory,
)

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "Arm",
    "Brake",
    "ConcatenatedTrajectory",
    "CubicSplineTrajectory",
    "DynshapeError",
    "Ensemble",
    "ErrorPrediction",
    "GaussianWhiteNoise",
    "HitPrediction",
    "HittingPlan",
    "InfeasibleError",
    "InvalidInputError",
    "JointTrajectory",
    "LinearArm",
    "ModelError",
    "NoiseDirection",
    "NoiseModel",
    "OutputError",
    "PlannerSettings",
    "QuinticTrajectory",
    "RolloutEngine",
    "SampledTrajectory",
    "Section2Result",
    "SimulationError",
    "SingularDirections",
    "UnknownFrameError",
    "axis_angle",
    "comparison_plan",
    "linearise",
    "make_engine",
    "monte_carlo",
    "noise_direction",
    "output_controllability",
    "plan_hit",
    "predict_errors",
    "predict_hit",
    "reference_arm",
    "reference_urdf_path",
    "reproduce_section2",
    "singular_directions",
    "singular_directions_along",
]
