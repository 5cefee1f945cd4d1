"""Experiments on planned motions: the bat-and-ball hit test, section II-B, section IV, the whole study."""

from dynshape.analysis.hitting import BatBall, HitOutcome, bat_and_ball, evaluate_hits
from dynshape.experiments.experiment import ExperimentResult, run_experiment
from dynshape.experiments.section2 import Section2Result, reproduce_section2
from dynshape.experiments.study import StudyConfig, StudyResult, run_study

__all__ = [
    "BatBall",
    "ExperimentResult",
    "HitOutcome",
    "Section2Result",
    "StudyConfig",
    "StudyResult",
    "bat_and_ball",
    "evaluate_hits",
    "reproduce_section2",
    "run_experiment",
    "run_study",
]
