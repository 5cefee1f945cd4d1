"""numba's on-disk kernel cache keyed on every kernel source of the package, not on one file.

numba (0.68) stamps a ``cache=True`` kernel's cache entry with its own source file only (a digest of
that file's bytes). A kernel that calls (and inlines) a kernel of another module keeps the callee's
old machine code when only the callee's file changes: after an edit or an upgrade of that file alone
the cached caller is silently stale. Importing this module puts, ahead of numba's own locators, three
that serve only the files inside dynshape's folder (:func:`register`) and stamp each of them with
:func:`package_stamp`: one digest of every kernel source of the package (each ``.py`` that holds
``njit``, ``@intrinsic`` or ``register_jitable``), dynshape's version and numba's. Any change to any
kernel file invalidates every dynshape kernel's entry: coarse (one edit recompiles them all on
their next call) but correct for callees in other files. The files still go where numba writes them:
``NUMBA_CACHE_DIR`` when set, else the ``__pycache__`` beside the source, else numba's user-wide
folder; files outside the package keep numba's own locators.

Every module that defines kernels imports this module before its decorators run (numba picks a
kernel's locator when it is decorated), which ``tests/test_numba_cache.py`` checks over the source.
Not covered by the stamp: a value a kernel freezes from a module that holds no kernel (numba reads
globals as constants at compile time); none does (the test checks every global a kernel reads), and
such values reach the kernels as arguments. Setting ``NUMBA_CACHE_LOCATOR_CLASSES`` replaces numba's
locator list, these included; a package run from a zip file keeps numba's own ``ZipCacheLocator``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from collections.abc import Callable
from pathlib import Path

from numba.core import caching

__all__ = ["KERNEL_MARKS", "LOCATORS", "kernel_files", "package_stamp", "register"]

#: A source that holds any of these defines or extends compiled code (its bytes are part of the stamp).
KERNEL_MARKS = (b"njit", b"@intrinsic", b"register_jitable")


def kernel_files(root: Path) -> list[Path]:
    """Every ``.py`` under ``root`` (recursively, ``__pycache__`` folders skipped, sorted) whose text
    holds one of :data:`KERNEL_MARKS`."""
    return [path for path, _ in _kernel_sources(root)]


def package_stamp(root: Path, version: str) -> str:
    """The sha256 hex digest of ``version``, numba's version and, in sorted order, each of
    :func:`kernel_files` ``(root)``'s path relative to ``root`` and its bytes (each file read once)."""
    import numba

    digest = hashlib.sha256()
    for part in (version, numba.__version__):
        digest.update(part.encode() + b"\0")
    for path, data in _kernel_sources(root):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(len(data).to_bytes(8, "little") + data)
    return digest.hexdigest()


def _kernel_sources(root: Path) -> list[tuple[Path, bytes]]:
    found = []
    for folder, subs, names in os.walk(root):
        subs[:] = [s for s in subs if s != "__pycache__"]
        found += [os.path.join(folder, n) for n in names if n.endswith(".py")]
    out = []
    for path in sorted(found):  # os.path and open, not pathlib: a sixth of the time on a first call
        with open(path, "rb") as f:
            data = f.read()
        if any(mark in data for mark in KERNEL_MARKS):
            out.append((Path(path), data))
    return out


class _PackageStamped:
    """The part of a locator that declines a file outside :attr:`package_root` (numba then asks its next
    locator) and stamps every entry with :attr:`stamp` ``()``; the rest is the numba parent's."""

    package_root: str = ""
    stamp: Callable[[], str]

    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.realpath(py_file).startswith(cls.package_root + os.sep):
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self) -> str:
        return self.stamp()


def register(root: Path | str, version: str) -> tuple[type, ...]:
    """Key the cache of every kernel defined under ``root`` on :func:`package_stamp` ``(root, version)``
    (computed once per process, at the first such kernel's decoration); returns the three locator
    classes put first in numba's list (a second call for the same ``root`` returns those of the first).

    Each keeps the folder its numba parent picks (``UserProvidedCacheLocator``: ``NUMBA_CACHE_DIR``;
    ``InTreeCacheLocator``: ``__pycache__`` beside the source; ``UserWideCacheLocator``) and declines
    a file outside ``root``, which falls through to numba's own locators.
    """
    base = os.path.realpath(root)
    found = [c for c in caching.CacheImpl._locator_classes if getattr(c, "package_root", None) == base]
    if found:
        return tuple(found)
    stamp = functools.cache(lambda: package_stamp(Path(base), version))
    locators = tuple(
        type(f"Package{parent.__name__}", (_PackageStamped, parent), {
            "package_root": base, "stamp": staticmethod(stamp), "__module__": __name__,
            "__doc__": f"numba's {parent.__name__}, stamped with the kernel sources under {base}."})
        for parent in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                       caching.UserWideCacheLocator))
    caching.CacheImpl._locator_classes[:0] = locators
    return locators


#: dynshape's own locators, registered at import (the version read from the package, which is
#: imported before any of its modules; importing it by name here would make an import cycle).
LOCATORS = register(Path(__file__).parent, sys.modules[__name__.rpartition(".")[0]].__version__)
