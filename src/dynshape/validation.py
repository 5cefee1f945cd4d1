"""One validator per kind of input, used at the library's boundary.

Each converts to float64 once and raises :class:`~dynshape.errors.InvalidInputError` naming the
argument, the bad value and what is allowed.
"""

from __future__ import annotations

import reprlib
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError

__all__ = [
    "as_array",
    "as_count",
    "as_nonnegative",
    "as_positive",
    "as_vector",
    "check_memory",
    "check_trials_memory",
]

#: Largest working array a single request may ask for [bytes]: 8 GiB, or half the machine's memory.
def _memory_budget() -> int:
    import os

    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        physical = 16 << 30
    return int(min(8 << 30, physical // 2))


def check_memory(what: str, nbytes: float, *, hint: str) -> None:
    """Raise :class:`InvalidInputError` if ``what`` would need more than the memory budget.

    ``nbytes`` is the estimate [bytes]; ``hint`` says what to reduce.
    """
    budget = _memory_budget()
    if not nbytes <= budget:
        raise InvalidInputError(
            f"{what} would need about {nbytes / 2**30:.3g} GiB, more than the {budget / 2**30:.3g} GiB "
            f"allowed; {hint}"
        )


#: The fewest plant steps a swing's Monte Carlo takes, for the memory checks made before any work.
MIN_SWING_STEPS = 200


def check_trials_memory(what: str, trials: int, n: int, *, steps: int = MIN_SWING_STEPS) -> None:
    """Refuse ``trials`` Monte Carlo trials of an ``n``-joint arm whose states (trials x steps) would
    not fit in memory even for a swing of ``steps`` plant steps (default the shortest,
    :data:`MIN_SWING_STEPS`): checked before the work that comes before the Monte Carlo (planning),
    which the engine's own exact check (:func:`check_memory`) would otherwise only follow."""
    check_memory(f"{what}: {trials} trials x at least {steps} steps",
                 8.0 * trials * (steps + 1) * (4 * n + 3), hint="ask for fewer --trials")


def _describe(x: object) -> str:
    try:
        text = np.array2string(np.asarray(x), precision=6, threshold=8) if not isinstance(x, str) else x
    except (TypeError, ValueError):  # ragged nested lists, objects NumPy cannot hold
        text = f"{reprlib.repr(x)} ({type(x).__name__}, not an array of numbers)"
    text = " ".join(text.split())  # one line: a 2-D array prints on several
    return text if len(text) < 120 else text[:117] + "..."


def as_array(name: str, value: ArrayLike, *, shape: Sequence[int | None]) -> NDArray[np.float64]:
    """Return ``value`` as a finite float64 array of ``shape`` (``None`` matches any length).

    Raises
    ------
    InvalidInputError
        If the value is not numeric, has another shape, or holds NaN or infinite entries.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"`{name}` must be numeric, got {_describe(value)!s}"
        ) from None
    want = tuple(shape)
    if arr.ndim != len(want) or any(w is not None and a != w for a, w in zip(arr.shape, want)):
        shown = "(" + ", ".join("any" if w is None else str(w) for w in want) + ")"
        raise InvalidInputError(f"`{name}` must have shape {shown}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"`{name}` must be finite (no NaN or inf), got {_describe(arr)}")
    return arr


def as_vector(name: str, value: ArrayLike, size: int | None = None) -> NDArray[np.float64]:
    """Return ``value`` as a finite float64 vector of length ``size`` (any length if ``None``)."""
    return as_array(name, value, shape=(size,))


def as_positive(name: str, value: float) -> float:
    """Return ``value`` as a finite float that is strictly positive."""
    v = float(as_array(name, value, shape=()))
    if v <= 0.0:
        raise InvalidInputError(f"`{name}` must be > 0, got {v:g}")
    return v


def as_nonnegative(name: str, value: float) -> float:
    """Return ``value`` as a finite float that is zero or positive."""
    v = float(as_array(name, value, shape=()))
    if v < 0.0:
        raise InvalidInputError(f"`{name}` must be >= 0, got {v:g}")
    return v


def as_count(name: str, value: int, *, minimum: int = 1, maximum: int | None = None) -> int:
    """Return ``value`` as an int of at least ``minimum`` (and at most ``maximum`` if given)."""
    allowed = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(f"`{name}` must be an integer {allowed}, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        raise InvalidInputError(f"`{name}` must be an integer {allowed}, got {value}")
    return int(value)
