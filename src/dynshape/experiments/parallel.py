"""Independent, deterministic jobs of a study spread over the cores (worker processes).

The study plans a robust swing for every noise it evaluates (each sweep point, each reading, the
attribution's rows): jobs that share nothing and give the same result wherever they run. They go to
a pool of forked worker processes (Pinocchio holds the GIL, so threads would not help); where
forking is not available, or for one worker, they run in this process. The result is the same list
in the same order either way.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

from dynshape.cpus import available_threads
from dynshape.validation import as_count

__all__ = ["parallel_map"]

T = TypeVar("T")
R = TypeVar("R")


def parallel_map(fn: Callable[[T], R], items: Sequence[T], *, workers: int | None = None) -> list[R]:
    """``[fn(x) for x in items]``, spread over ``workers`` processes (default: every core).

    ``fn`` must be a module-level function and ``items`` and the results picklable.
    """
    count = available_threads() if workers is None else as_count("workers", workers)
    count = min(count, len(items))
    if count < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [fn(x) for x in items]
    with ProcessPoolExecutor(max_workers=count, mp_context=multiprocessing.get_context("fork")) as pool:
        return list(pool.map(fn, items))
