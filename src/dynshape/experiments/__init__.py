"""Experiments on planned motions: section II-B, section IV (noisy swings at the ball), the whole study,
the study for any arm, and hittability maps.

The bat-and-ball geometry they use is :mod:`dynshape.analysis.bat`, the hit evaluator
:mod:`dynshape.analysis.hitting`.

The names below, and the modules of this package (``dynshape.experiments.maps`` and the like), are
imported on first use (PEP 562): ``import dynshape.experiments`` loads none of them, so the maps'
Dask is imported only when a map is asked for.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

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


def __getattr__(name: str) -> Any:
    """A public name (imported from its module on first use), or a module of this package."""
    home = _HOME_OF.get(name)
    if home is not None:
        value = getattr(importlib.import_module(home), name)
        globals()[name] = value
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module '{__name__}' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from dynshape.experiments.experiment import ExperimentResult, run_experiment
    from dynshape.experiments.section2 import Section2Result, reproduce_section2
    from dynshape.experiments.study import StudyConfig, StudyResult, run_study
