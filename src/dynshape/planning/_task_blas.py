"""One BLAS thread while the task planner searches (issue 27).

NumPy's and SciPy's wheels each ship their own OpenBLAS, whose thread pool defaults to every core.
The task planner's linear algebra is small (SLSQP's QP of about 400 constraints in 27 variables, 3 x 3
pseudo-inverses, matrix products of a few thousand rows by 11): split over threads, each call waits
for its helpers, and a helper that is not scheduled (a busy machine) stalls it. Measured on the held
task of ``dynshape bench`` (2-core AMD EPYC, load average 4): SciPy's SLSQP spent 0.15-0.20 s of a
plan in its QP with OpenBLAS's two threads and 0.011 s with one, and the plan's CPU time fell by
about 0.3 s. One thread also makes the plan independent of the machine's core count (a threaded
BLAS call may sum in another order).

:func:`one_blas_thread` sets every loaded OpenBLAS to one thread for the duration of a ``with`` block
and restores the counts it found when the last such block (of any thread) ends. It finds the
libraries among the process's mapped files (``/proc/self/maps``) by their exported
``openblas_set_num_threads`` (with the ``scipy_`` prefix and the ``64_`` suffix of the SciPy-built
wheels); where there is no such file (not Linux) or no OpenBLAS, it changes nothing. Other BLAS
vendors (MKL, BLIS) are left alone. While a block is open, BLAS calls of the process's other threads
run on one thread too.
"""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["blas_threads", "one_blas_thread"]

_NAMES = [(f"{pre}openblas_get_num_threads{post}", f"{pre}openblas_set_num_threads{post}")
          for pre in ("", "scipy_") for post in ("", "64_")]
_LOCK = threading.Lock()
_STATE: dict = {"depth": 0, "saved": []}
_LIBS: dict[str, tuple | None] = {}  # path -> (get, set) or None, for every mapped file looked at


def _openblas() -> list[tuple]:
    """(get, set) of every OpenBLAS mapped into this process (module docs)."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {parts[5].strip() for parts in (line.split(None, 5) for line in maps) if len(parts) == 6}
    except OSError:
        return []
    out = {}  # by the setter's address (a module linked to a library resolves to its functions)
    for path in sorted(p for p in paths if "blas" in os.path.basename(p).lower() and ".so" in p):
        if path not in _LIBS:
            _LIBS[path] = _functions(path)
        if _LIBS[path] is not None:
            out.setdefault(ctypes.cast(_LIBS[path][1], ctypes.c_void_p).value, _LIBS[path])
    return list(out.values())


def _functions(path: str) -> tuple | None:
    """(get, set) thread-count functions of the loaded library at ``path``, or None."""
    try:
        lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    except OSError:
        return None
    for get, put in _NAMES:
        if hasattr(lib, get) and hasattr(lib, put):
            getter, setter = getattr(lib, get), getattr(lib, put)
            getter.restype, getter.argtypes = ctypes.c_int, []
            setter.restype, setter.argtypes = None, [ctypes.c_int]
            return getter, setter
    return None


def blas_threads() -> list[int]:
    """The thread count of every OpenBLAS loaded in this process (module docs), in a fixed order."""
    return [get() for get, _ in _openblas()]


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Every loaded OpenBLAS on one thread inside the block, the counts found restored after it."""
    with _LOCK:
        if _STATE["depth"] == 0:
            libs = _openblas()
            _STATE["saved"] = [(setter, get()) for get, setter in libs]
            for setter, _ in _STATE["saved"]:
                setter(1)
        _STATE["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _STATE["depth"] -= 1
            if _STATE["depth"] == 0:
                for setter, count in _STATE["saved"]:
                    setter(count)
                _STATE["saved"] = []
