"""Experiments on planned motions: section II-B, section IV (noisy swings at the ball), the whole study,
the study for any arm, and hittability maps.

The bat-and-ball geometry they use is :mod:`dynshape.analysis.bat`, the hit evaluator
:mod:`dynshape.analysis.hitting`.

The names below, and the modules of this package (``dynshape.experiments.maps`` and the like), are
imported on first use (PEP 562): ``import dynshape.experiments`` loads none of them, so the maps'
Dask is imported only when a map is asked for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dynshape.lazy import lazy_exports

#: Where each public name lives.
_HOMES = {
    "dynshape.experiments.experiment": ("ExperimentResult", "run_experiment"),
    "dynshape.experiments.section2": ("Section2Result", "reproduce_section2"),
    "dynshape.experiments.study": ("StudyConfig", "StudyResult", "run_study"),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "ExperimentResult",
    "Section2Result",
    "StudyConfig",
    "StudyResult",
    "reproduce_section2",
    "run_experiment",
    "run_study",
]


__getattr__, __dir__ = lazy_exports(__name__, _HOME_OF, globals(), __all__)


if TYPE_CHECKING:
    from dynshape.experiments.experiment import ExperimentResult, run_experiment
    from dynshape.experiments.section2 import Section2Result, reproduce_section2
    from dynshape.experiments.study import StudyConfig, StudyResult, run_study
