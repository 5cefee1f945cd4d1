"""Independent, deterministic jobs of a study spread over the cores (worker processes).

The study plans a robust swing for every noise it evaluates (each sweep point, each reading, the
attribution's rows) and the task planner's plans of its sections: jobs that share nothing and give
the same result wherever they run. They go to a pool of forked worker processes (Pinocchio holds the
GIL, so threads would not help); where forking is not available, or for one worker, they run in this
process. The result is the same list in the same order either way.

:func:`parallel_map` runs one batch and waits for it. :class:`JobPool` is one pool for a whole run:
:meth:`JobPool.submit` hands it a batch and returns at once (a :class:`Pending`), so that the jobs run
on the other core while this process goes on with work that does not need them, and takes their
results where it does (reproduce's study submits every plan it can as soon as their inputs exist).
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Generic, TypeVar

from dynshape.cpus import available_threads
from dynshape.validation import as_count

__all__ = ["JobPool", "Pending", "parallel_map"]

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


class Pending(Generic[R]):
    """The results of one batch given to a :class:`JobPool`, in the batch's order (:meth:`result`)."""

    def __init__(self, fn: Callable[[T], R], items: Sequence[T], futures: list[Future] | None,
                 pool: JobPool | None = None) -> None:
        self._fn, self._items, self._futures, self._pool = fn, list(items), futures, pool
        self._here: dict[int, R] = {}  # jobs this process took back from the queue and ran itself
        self._results: list[R] | None = None

    def _take_back(self) -> bool:
        """Run here one job of this batch that no worker has started (the last such); False if none."""
        futures = self._futures or []
        for i in reversed(range(len(futures))):
            if i not in self._here and futures[i].cancel():
                self._here[i] = self._fn(self._items[i])
                return True
        return False

    def result(self) -> list[R]:
        """The results; a job's error is raised here. Without a pool the jobs run here, now, once. With
        one, this process does not only wait: while this batch is not done it takes back a job no
        worker has started yet, of this batch first, else the pool's last given, and runs it itself
        (the workers take the jobs from the front of the queue, this process from its back); each job
        is the same wherever it runs."""
        if self._results is None:
            if self._futures is None:
                self._results = [self._fn(x) for x in self._items]
            else:
                futures = self._futures
                while (not all(i in self._here or f.done() for i, f in enumerate(futures))
                       and (self._take_back() or (self._pool is not None and self._pool.take_back()))):
                    pass
                self._results = [self._here[i] if i in self._here else f.result()
                                 for i, f in enumerate(self._futures)]
            self._items, self._futures, self._pool = [], None, None
        return self._results


def _worker_signals() -> None:
    """A worker's signal handling: Ctrl-C (which reaches the whole process group) is its parent's to
    report, and SIGTERM (the parent ending the pool early) ends it at once, quietly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class JobPool:
    """One pool of ``workers`` forked worker processes (default: every core) for a whole run, as a
    context manager; with fewer than two workers or no ``fork``, every batch runs in this process
    when its results are asked for. Whenever this process waits for a result it takes back the jobs
    no worker has started and runs them itself (:meth:`Pending.result`).

    One worker per core, not one fewer (this process working beside them): CPython's executor hands
    each worker one job more than it runs, which no one can take back, so with a single worker the
    run's last wait held a whole task plan with a core idle (reproduce, 2 cores, load 8: 73.5 s
    against 63.8 s before the pool).

    The workers are forked at the first :meth:`submit` (they hold what this process held then) and
    take the jobs in the order submitted. Leaving the context normally waits for the jobs still
    running; leaving it on an error or an interruption ends the workers at once.
    """

    def __init__(self, workers: int | None = None) -> None:
        count = available_threads() if workers is None else as_count("workers", workers)
        self.workers = count if count >= 2 and "fork" in multiprocessing.get_all_start_methods() else 1
        self._pool: ProcessPoolExecutor | None = None
        self._batches: list[Pending] = []

    def __enter__(self) -> JobPool:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        self.close(wait=kind is None)

    def submit(self, fn: Callable[[T], R], items: Sequence[T]) -> Pending[R]:
        """Give the pool ``[fn(x) for x in items]`` (``fn`` module-level, ``items`` and the results
        picklable); returns at once."""
        if self.workers < 2 or not items:
            return Pending(fn, items, None)
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_signals,
                                             mp_context=multiprocessing.get_context("fork"))
        pending = Pending(fn, items, [self._pool.submit(fn, x) for x in items], self)
        self._batches.append(pending)
        return pending

    def take_back(self) -> bool:
        """Run here one job no worker has started, the last given first; False if there is none."""
        self._batches = [b for b in self._batches if b._futures is not None]
        return any(batch._take_back() for batch in reversed(self._batches))

    def close(self, *, wait: bool = True) -> None:
        """Shut the pool down: after its jobs (``wait``), or at once, ending the workers."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if wait:
            pool.shutdown(wait=True)
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())  # CPython's executor
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        for proc in processes:
            proc.join(timeout=5)
