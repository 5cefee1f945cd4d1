"""Atomic file and folder output: write to a temporary sibling, then rename over the target.

A reader never sees a half-written file, and an interrupted run leaves what the user had in place.

Rules shared by every writer here:

- only a **regular file** (or nothing) is ever replaced. A device (``/dev/null``), a FIFO, a socket
  or a folder given as a file target is refused, never turned into a regular file (run as root, a
  rename over ``/dev/null`` would otherwise replace the device node).
- a **symbolic link** given as the target is refused, for files and folders alike. Writing through
  the link would replace whatever it points at (as root, possibly a system file) and replacing the
  link itself would silently break what the user set up; either surprise is worse than asking for
  the real path (``realpath`` of it) once.
- new files and folders get the modes a plain ``open``/``mkdir`` would give under the current umask
  (``0o666 & ~umask``, ``0o777 & ~umask``), not the ``0600``/``0700`` of :mod:`tempfile`.
- a folder is moved in with an **exclusive** rename (``renameat2(RENAME_NOREPLACE)``) so that of two
  runs writing the same new folder exactly one wins and the other gets :class:`OutputError`; a
  forced replacement is one atomic exchange (``renameat2(RENAME_EXCHANGE)``), or where the file
  system lacks it, a rename aside that is rolled back if moving the new folder in fails.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO

from dynshape.errors import OutputError

__all__ = ["atomic_folder", "atomic_write", "atomic_write_all", "check_output_file", "check_output_files",
           "check_output_folder", "check_writable_folder", "holds_replaceable", "replace_with"]

_AT_FDCWD = -100
_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISREG, "a file"), (stat.S_ISDIR, "a folder"),
                       (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"


def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise OutputError(f"cannot write '{path}': {exc.strerror}") from None


def _umask() -> int:
    """The process umask, read without changing it where Linux tells it (``/proc/self/status``)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def check_output_file(path: str | Path) -> Path:
    """``path`` as a :class:`Path` if a file can be written there; else :class:`OutputError`.

    Allowed: a path that does not exist yet (in an existing folder) or an existing regular file.
    Refused: folders, devices, FIFOs, sockets and symbolic links (see the module docstring).
    Callers that do long work before writing (the CLI) call it first, to fail before the work.
    """
    target = Path(path)
    if not str(path):
        raise OutputError("the output path is empty; give a file path")
    text = os.fspath(path)
    if text.endswith((os.sep, "/", "/.", "/..")) or text in (".", ".."):  # Path drops a trailing '/'
        raise OutputError(f"cannot write '{text}': it names a folder (it ends in '/'); give a file path")
    st = _lstat(target)
    if st is not None and not stat.S_ISREG(st.st_mode):
        hint = " (give the path it points to)" if stat.S_ISLNK(st.st_mode) else ""
        raise OutputError(f"cannot write '{target}': it is {_kind(st.st_mode)}, not a regular file{hint}")
    parent = target.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write '{target}': folder '{parent}' does not exist")
    return target


#: File-name suffixes of the formats dynshape reads or writes: an output whose suffix is one of these
#: but not its own format's is refused (``plan --out x.csv`` would be an NPZ named ``.csv``).
FORMAT_SUFFIXES = (".npz", ".npy", ".csv", ".json", ".gif", ".mp4", ".png", ".pdf", ".svg", ".txt",
                   ".zarr", ".urdf", ".xml", ".md", ".html")


def check_output_files(outputs: Sequence[tuple[str, str | Path | None, str]]) -> list[Path]:
    """Check every output of one command before any is written: ``outputs`` are ``(flag, path,
    suffix)``, ``path`` ``None`` where that output is not asked for, ``suffix`` the format's own
    (``".npz"``). Each path must be writable (:func:`check_output_file`, and its folder writable),
    distinct from the others (the same file by another name included), and not end in the suffix
    of another format (:data:`FORMAT_SUFFIXES`; no suffix, or an unknown one, is accepted). Returns
    the paths given, in order; else :class:`OutputError` naming the flag."""
    chosen = [(flag, path, suffix) for flag, path, suffix in outputs if path is not None]
    targets: list[Path] = []
    for flag, path, suffix in chosen:
        try:
            target = check_output_file(path)  # type: ignore[arg-type]
            check_writable_folder(target.parent)
        except OutputError as exc:
            raise OutputError(f"{flag}: {exc}") from None
        given = target.suffix.lower()
        if given != suffix and given in FORMAT_SUFFIXES:
            raise OutputError(f"{flag} '{path}' ends in '{target.suffix}' but is written as "
                              f"{suffix[1:].upper()}; give a name ending in '{suffix}'")
        targets.append(target)
    for i, (flag, path, _) in enumerate(chosen):
        for j in range(i):
            if _same_file(targets[i], targets[j]):
                raise OutputError(f"{flag} '{path}' is the same file as {chosen[j][0]} '{chosen[j][1]}'; "
                                  "give each output its own name")
    return targets


def _same_file(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # hard links, case-insensitive file systems
    except OSError:
        return False


def _temporary(target: Path, write: Callable[[IO[bytes]], None]) -> Path:
    """A finished temporary file next to ``target`` holding what ``write`` writes."""
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"cannot write '{target}': {exc.strerror or exc}") from None
        raise
    return Path(tmp)


def atomic_write_all(items: Sequence[tuple[str | Path, Callable[[IO[bytes]], None]]]) -> list[Path]:
    """Write several files together or none: every ``write(file)`` into a temporary file next to
    its ``path`` first, then every temporary renamed over its path; if a rename fails, those done are
    rolled back (the earlier files restored from hard links kept meanwhile), so the user's files are
    either all new or all as they were. The paths must be distinct (:func:`check_output_files`)."""
    targets = [check_output_file(path) for path, _ in items]
    tmps: list[Path] = []
    renamed: list[tuple[Path, Path | None]] = []  # (target, the hard link to what it held)
    try:
        for target, (_, write) in zip(targets, items):
            tmps.append(_temporary(target, write))
        for target in targets:
            check_output_file(target)
        for tmp, target in zip(tmps, targets):
            backup = None
            if target.exists():
                backup = target.parent / f".{target.name}.{os.getpid()}.old"
                try:
                    backup.unlink(missing_ok=True)
                    os.link(target, backup)
                except OSError:
                    backup = None
            try:
                replace_with(tmp, target)
            except BaseException:
                if backup is not None:
                    backup.unlink(missing_ok=True)
                raise
            renamed.append((target, backup))
    except BaseException:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        for target, backup in reversed(renamed):
            with contextlib.suppress(OSError):
                if backup is not None:
                    os.replace(backup, target)
                else:
                    target.unlink(missing_ok=True)
        raise
    for _, backup in renamed:
        if backup is not None:
            backup.unlink(missing_ok=True)
    return targets


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it to ``path``.

    ``path`` is checked with :func:`check_output_file` before and again just before the rename.
    """
    target = check_output_file(path)
    tmp = _temporary(target, write)
    try:
        replace_with(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def replace_with(tmp: Path, target: Path) -> None:
    """Give the finished temporary file ``tmp`` the mode a plain ``open`` would under the umask,
    check ``target`` again (it may have become something else meanwhile) and rename ``tmp`` over it."""
    os.chmod(tmp, 0o666 & ~_umask())
    check_output_file(target)
    os.replace(tmp, target)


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


def _folder_target(path: str | Path) -> Path:
    if not str(path):
        raise OutputError("the output folder path is empty; give a folder path")
    target = Path(os.path.abspath(path))  # normalised, symbolic links not followed
    cwd = Path(os.path.abspath(os.getcwd()))
    if target == cwd or target in cwd.parents:
        raise OutputError(f"output folder '{path}' is the current folder or holds it; give another folder")
    return target


def check_output_folder(
    path: str | Path, *, force: bool = False, replaceable: Callable[[Path], bool] | None = None,
    what: str = "output folder",
) -> Path:
    """The absolute path of ``path`` if :func:`atomic_folder` may write it; else :class:`OutputError`.

    A new path in a writable folder is fine. An existing one must be a real folder (no symbolic
    link), is refused without ``force``, and with ``force`` is replaced only if it is empty or
    ``replaceable(folder)`` says it holds what this writer writes.
    """
    target = _folder_target(path)
    st = _lstat(target)
    if st is not None:
        if not stat.S_ISDIR(st.st_mode):
            hint = " (give the path it points to)" if stat.S_ISLNK(st.st_mode) else "; give a folder path"
            raise OutputError(f"{what} '{path}' is {_kind(st.st_mode)}{hint}")
        empty = not any(target.iterdir())
        if not empty and not (replaceable is not None and replaceable(target)):
            raise OutputError(f"{what} '{path}' exists and holds no earlier report of this command; only "
                              "such a folder (or, with --force, an empty one) is replaced: give another "
                              "folder")
        if not force:
            raise OutputError(f"{what} '{path}' already exists; use --force to replace it")
    check_writable_folder(target.parent)
    return target


def holds_replaceable(path: str | Path, replaceable: Callable[[Path], bool]) -> bool:
    """Whether ``path`` is an existing real folder (no symbolic link) that ``replaceable(folder)``
    recognises as holding what its writer writes: a command's own earlier report, which it replaces
    without ``force`` (the replacement itself checks again, :func:`atomic_folder`)."""
    if not str(path):
        return False
    st = _lstat(Path(path))
    return st is not None and stat.S_ISDIR(st.st_mode) and replaceable(Path(path))


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False where the system or file system does not offer it."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(dst))


def _move_in_exclusive(tmp: Path, target: Path, lock_dir: Path) -> None:
    """Rename ``tmp`` to ``target`` only if ``target`` does not exist (else :class:`FileExistsError`)."""
    if _renameat2(tmp, target, _RENAME_NOREPLACE):
        return
    # fallback: a lock beside the target makes "does it exist? rename" one step among dynshape runs
    lock = lock_dir / f".{target.name}.lock"
    fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    try:
        if os.path.lexists(target):
            raise FileExistsError(errno.EEXIST, "exists", str(target))
        os.rename(tmp, target)
    finally:
        os.close(fd)
        lock.unlink(missing_ok=True)


def _swap_in(tmp: Path, target: Path, parent: Path, name: str) -> None:
    """Replace the folder ``target`` by ``tmp``; the old one is never lost (it ends up in ``tmp``)."""
    if _renameat2(tmp, target, _RENAME_EXCHANGE):
        return  # tmp now holds the old folder; the caller removes it
    aside = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".old", dir=parent))
    try:
        os.rename(target, aside / "previous")
        try:
            os.rename(tmp, target)
        except BaseException:
            os.rename(aside / "previous", target)  # roll back: the old report stays where it was
            raise
        os.rename(aside / "previous", tmp / ".previous")  # removed with tmp by the caller
    finally:
        shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def atomic_folder(
    path: str | Path, *, force: bool = False, replaceable: Callable[[Path], bool] | None = None,
) -> Iterator[Path]:
    """Build a folder in a temporary sibling and move it to ``path`` when the block succeeds.

    An existing ``path`` is refused unless ``force``, and even then unless it is empty or
    ``replaceable(path)`` (see :func:`check_output_folder`); the check is repeated when the new
    folder is moved in. Without ``force`` the move is exclusive: if ``path`` appeared meanwhile
    (another run), :class:`OutputError` and nothing is replaced. With ``force`` the old folder is
    exchanged atomically for the new one. On any error or interruption the temporary folder is
    removed and ``path`` is untouched.
    """
    target = check_output_folder(path, force=force, replaceable=replaceable)
    parent, name = target.parent, target.name
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".tmp", dir=parent))
        os.chmod(tmp, 0o777 & ~_umask())
    except OSError as exc:
        raise OutputError(f"cannot create a folder in '{parent}': {exc.strerror}") from None
    try:
        yield tmp
        mask = _umask()
        for root, dirs, files in os.walk(tmp):
            for d in dirs:
                os.chmod(os.path.join(root, d), 0o777 & ~mask)
            for f in files:
                os.chmod(os.path.join(root, f), 0o666 & ~mask)
        if force and os.path.lexists(target):
            check_output_folder(path, force=force, replaceable=replaceable)  # what is there now?
            _swap_in(tmp, target, parent, name)
        else:
            try:
                _move_in_exclusive(tmp, target, parent)
            except FileExistsError:
                raise OutputError(
                    f"output folder '{path}' appeared while this run was writing it (another run?); "
                    "left it as it is"
                ) from None
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"cannot write the folder '{path}': {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
