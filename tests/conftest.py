import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(Path(__file__).parent))

#: A run of at least this many tests (the whole suite, as CI runs it from an empty compile cache)
#: starts the compile-ahead process; a run of a few files does not spend the second core on it.
COMPILE_AHEAD_TESTS = 300


@pytest.fixture(scope="session", autouse=True)
def _kernels_compiled_ahead(request):
    """The reference arm's phase-2 RK4, linear-prediction, crossing, Monte Carlo, task-projection and
    per-trial-plant kernels built in a second process (:func:`dynshape.ahead.build.compile_ahead`,
    what ``dynshape reproduce`` starts) while the first tests run: from an empty numba cache (a fresh
    clone, CI) the second core compiles what the tests would otherwise compile one after another on
    the first. A test that reaches a group before it is built waits for it or builds it itself
    (:mod:`dynshape.ahead`): the same kernels."""
    if len(request.session.items) >= COMPILE_AHEAD_TESTS:
        from dynshape.ahead.build import compile_ahead
        from dynshape.model import reference_arm

        compile_ahead(reference_arm())
    yield
