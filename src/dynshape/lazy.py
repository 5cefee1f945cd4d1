"""Public names of a package imported on first use (PEP 562), so that importing the package is cheap.

A package's ``__init__`` lists where each of its public names lives and hands its namespace to
:func:`lazy_exports`, which gives back the module-level ``__getattr__`` and ``__dir__``: a listed
name is imported from its home when first read (then kept in the namespace), and any submodule of
the package is an attribute too. ``import dynshape`` thus loads none of Pinocchio, MuJoCo or numba.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, home_of: Mapping[str, str], namespace: MutableMapping[str, Any], names: Sequence[str],
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose public ``names`` live in the modules
    ``home_of[name]``; ``namespace`` is the package's ``globals()``."""

    def getattr_(name: str) -> Any:
        home = home_of.get(name)
        if home is not None:
            value = getattr(importlib.import_module(home), name)
            namespace[name] = value  # found once; later reads do not come here
            return value
        if not name.startswith("_") and importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module '{package}' has no attribute '{name}'")

    def dir_() -> list[str]:
        return sorted(set(namespace) | set(names))

    return getattr_, dir_
