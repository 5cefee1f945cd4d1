"""How many cores this process may use: the default for every thread and worker count."""

from __future__ import annotations

import os

__all__ = ["available_threads"]


def available_threads() -> int:
    """Cores this process may run on (its CPU affinity where the OS has one, else the CPU count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
