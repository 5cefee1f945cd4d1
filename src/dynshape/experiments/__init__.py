"""Experiments on planned motions: section II-B, section IV (noisy swings at the ball), the whole study.

The bat-and-ball geometry and the hit evaluator they use are :mod:`dynshape.analysis.hitting`.
"""

from dynshape.experiments.experiment import ExperimentResult, run_experiment
from dynshape.experiments.section2 import Section2Result, reproduce_section2
from dynshape.experiments.study import StudyConfig, StudyResult, run_study

__all__ = [
    "ExperimentResult",
    "Section2Result",
    "StudyConfig",
    "StudyResult",
    "reproduce_section2",
    "run_experiment",
    "run_study",
]
