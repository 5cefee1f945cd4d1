import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(Path(__file__).parent))

#: A run of at least this many tests (the whole suite, as CI runs it from an empty compile cache)
#: starts the compile-ahead process; a run of a few files does not spend the second core on it.
COMPILE_AHEAD_TESTS = 300
#: The whole suite runs in at most this many worker processes (pytest-xdist, ``-n auto`` in
#: pyproject.toml), one per core; a run of named files or tests runs in this process.
MAX_WORKERS = 4
TESTS = Path(__file__).resolve().parent


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one worker per core (at most :data:`MAX_WORKERS`) for the whole suite, none (this
    process alone) for named files or tests or on one core. On 2 cores the suite takes about half
    the time; ``-n 0`` runs it in one process."""
    whole = config.args_source == pytest.Config.ArgsSource.TESTPATHS or all(
        Path(arg).resolve() in (TESTS, TESTS.parent) for arg in config.args)
    from dynshape.cpus import available_threads

    workers = min(available_threads(), MAX_WORKERS) if whole else 0
    return workers if workers > 1 else 0


@pytest.fixture(scope="session", autouse=True)
def _kernels_compiled_ahead(request):
    """The reference arm's phase-2 RK4, linear-prediction, crossing, Monte Carlo, task-projection and
    per-trial-plant kernels built in a second process (:func:`dynshape.ahead.build.compile_ahead`,
    what ``dynshape reproduce`` starts) while the first tests run: from an empty numba cache (a fresh
    clone, CI) the second core compiles what the tests would otherwise compile one after another on
    the first. A test that reaches a group before it is built waits for it or builds it itself
    (:mod:`dynshape.ahead`): the same kernels. Not in a worker of several
    (:func:`pytest_xdist_auto_num_workers`): they keep both cores busy."""
    if len(request.session.items) >= COMPILE_AHEAD_TESTS and "PYTEST_XDIST_WORKER" not in os.environ:
        from dynshape.ahead.build import compile_ahead
        from dynshape.model import reference_arm

        compile_ahead(reference_arm())
    yield


@pytest.fixture(scope="session")
def ur5_hit():
    """The UR5 (``example-robot-data``) and the paper planner's hit at the tip of q = (0, -1.5, 2,
    -0.5, 0, 0) rad at 1.5 m/s along (1, 1, 0): the 3-D compiled paths' test case (the bench's too)."""
    import numpy as np

    import dynshape as ds
    from arms import ur5

    arm = ur5()
    target = arm.position(np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0]))
    return arm, ds.plan_hit(arm, target, 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0))
