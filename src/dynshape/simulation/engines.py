"""The table of rollout engines by name, and :func:`make_engine`.

The contract every engine meets is in :mod:`dynshape.simulation.base`; this module only maps names
to the engine classes (the way SciPy's ``integrate/_ivp/ivp.py`` maps method names to solvers kept
apart from their ``base.py``). Engines are imported when first built, so that importing the package
does not load MuJoCo or compile a kernel.
"""

from __future__ import annotations

from collections.abc import Callable

from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.simulation.base import RolloutEngine

__all__ = ["DEFAULT_ENGINE", "ENGINES", "check_engine_name", "make_engine"]


def _mujoco_engine(arm: Arm, **options: object) -> RolloutEngine:
    from dynshape.simulation.mujoco_engine import MujocoEngine

    return MujocoEngine(arm, **options)  # type: ignore[arg-type]


def _numba_engine(arm: Arm, **options: object) -> RolloutEngine:
    from dynshape.simulation.numba_engine import NumbaEngine

    return NumbaEngine(arm, **options)  # type: ignore[arg-type]


#: Engine factories by name; each takes ``(arm, **options)``.
ENGINES: dict[str, Callable[..., RolloutEngine]] = {"mujoco": _mujoco_engine, "numba": _numba_engine}

#: The engine every Monte Carlo uses unless told otherwise: the compiled simulator, which equals
#: the MuJoCo plant to ~1e-14 rad on the same noise and runs about 50x faster (``dynshape bench``).
DEFAULT_ENGINE = "numba"


def check_engine_name(name: str) -> str:
    """``name`` if it is one of :data:`ENGINES`; else :class:`InvalidInputError` listing them."""
    if name not in ENGINES:
        raise InvalidInputError(f"unknown engine '{name}'; choose one of {', '.join(ENGINES)}")
    return name


def make_engine(name: str, arm: Arm, **options: object) -> RolloutEngine:
    """Build the engine called ``name`` (one of :data:`ENGINES`) for ``arm`` with ``options``."""
    return ENGINES[check_engine_name(name)](arm, **options)
