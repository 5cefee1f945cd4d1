"""Atomic file and folder output: write to a temporary sibling, then rename over the target.

A reader never sees a half-written file, and an interrupted run leaves what the user had in place.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from dynshape.errors import OutputError

__all__ = ["atomic_folder", "atomic_write", "check_output_file", "check_writable_folder"]


def check_output_file(path: str | Path) -> Path:
    """``path`` as a :class:`Path` if a file can be written there; else :class:`OutputError`.

    Callers that do long work before writing (the CLI) call it first, to fail before the work.
    """
    target = Path(path)
    if target.is_dir():
        raise OutputError(f"cannot write '{target}': it is a folder")
    if not target.parent.is_dir():
        raise OutputError(f"cannot write '{target}': folder '{target.parent}' does not exist")
    return target


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it to ``path``."""
    target = check_output_file(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def check_writable_folder(folder: Path) -> None:
    """Raise :class:`OutputError` unless ``folder`` is an existing, writable directory."""
    if not folder.exists():
        raise OutputError(f"folder '{folder}' does not exist")
    if not folder.is_dir():
        raise OutputError(f"'{folder}' is a file, not a folder")
    try:  # access() says yes to root everywhere; creating a file is the real test
        os.rmdir(tempfile.mkdtemp(prefix=".dynshape-probe.", dir=folder))
    except OSError as exc:
        raise OutputError(f"folder '{folder}' is not writable ({exc.strerror})") from None


@contextlib.contextmanager
def atomic_folder(path: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Build a folder in a temporary sibling and move it to ``path`` when the block succeeds.

    An existing ``path`` is refused unless ``force``; with ``force`` it is replaced only once the
    new folder is complete. On any error the temporary folder is removed and ``path`` is untouched.
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise OutputError(f"output path '{target}' is a file; give a folder path")
    if target.exists() and not force:
        raise OutputError(f"output folder '{target}' already exists; use --force to replace it")
    parent = target.parent if str(target.parent) else Path(".")
    check_writable_folder(parent.resolve())
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    try:
        yield tmp
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=parent))
            os.replace(target, old / "previous")
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
