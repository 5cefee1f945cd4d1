"""What the linearised arm says about noise: eq. (2)'s N and u_max, the linear error covariance along a
trajectory, and the bat-and-ball geometry a hit is judged by."""

from dynshape.analysis.bat import BatBall, BatSize, bat_and_ball, bat_frames, plan_bat
from dynshape.analysis.controllability import (
    LinearArm,
    SingularDirections,
    axis_angle,
    controllability_from_state_space,
    linearise,
    output_controllability,
    singular_directions,
    singular_directions_along,
)
from dynshape.analysis.covariance import ErrorPrediction, LinearSteps, linearise_steps, predict_errors
from dynshape.analysis.hit_prediction import HitPrediction, predict_hit, predict_hit_from_nominal
from dynshape.analysis.hitting import HitOutcome, evaluate_hits
from dynshape.analysis.noise_at_rest import NoiseDirection, noise_direction

__all__ = [
    "BatBall",
    "BatSize",
    "ErrorPrediction",
    "HitOutcome",
    "HitPrediction",
    "LinearArm",
    "LinearSteps",
    "NoiseDirection",
    "SingularDirections",
    "axis_angle",
    "bat_and_ball",
    "bat_frames",
    "controllability_from_state_space",
    "evaluate_hits",
    "linearise",
    "linearise_steps",
    "noise_direction",
    "output_controllability",
    "plan_bat",
    "predict_errors",
    "predict_hit",
    "predict_hit_from_nominal",
    "singular_directions",
    "singular_directions_along",
]
