"""One BLAS thread while the task planner searches (issue 27).

NumPy's and SciPy's wheels each ship their own OpenBLAS, whose thread pool defaults to every core.
The task planner's linear algebra is small (SLSQP's QP of about 400 constraints in 27 variables, 3 x 3
pseudo-inverses, matrix products of a few thousand rows by 11): split over threads, each call waits
for its helpers, and a helper that is not scheduled (a busy machine) stalls it. Measured on the held
task of ``dynshape bench`` (2-core AMD EPYC, load average 4): SciPy's SLSQP spent 0.15-0.20 s of a
plan in its QP with OpenBLAS's two threads and 0.011 s with one, and the plan's CPU time fell by
about 0.3 s. One thread also makes the plan independent of the machine's core count (a threaded
BLAS call may sum in another order).

:func:`one_blas_thread` sets every loaded BLAS (threadpoolctl finds them: OpenBLAS, MKL, BLIS, on
any platform) to one thread for the duration of a ``with`` block and restores the counts it found when
the last such block (of any thread) ends: threadpoolctl's own ``threadpool_limits`` restores on each
exit, so two overlapping blocks of two threads would leave the first one's limit behind. While a block
is open, BLAS calls of the process's other threads run on one thread too.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import ThreadpoolController

__all__ = ["blas_threads", "one_blas_thread"]

_LOCK = threading.Lock()
_STATE: dict = {"depth": 0, "saved": []}


def _blas() -> list:
    """threadpoolctl's controller of every BLAS loaded in this process now, in a fixed order."""
    return list(ThreadpoolController().select(user_api="blas").lib_controllers)


def blas_threads() -> list[int]:
    """The thread count of every BLAS loaded in this process (module docs), in a fixed order."""
    return [lib.num_threads for lib in _blas()]


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Every loaded BLAS on one thread inside the block, the counts found restored after it."""
    with _LOCK:
        if _STATE["depth"] == 0:
            _STATE["saved"] = [(lib, lib.num_threads) for lib in _blas()]
            for lib, _ in _STATE["saved"]:
                lib.set_num_threads(1)
        _STATE["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _STATE["depth"] -= 1
            if _STATE["depth"] == 0:
                for lib, count in _STATE["saved"]:
                    lib.set_num_threads(count)
                _STATE["saved"] = []
