"""How a command ends: every failure one line on stderr and an exit code, never a traceback.

0 ok; 2 bad input, an infeasible request or an operating-system error (a full disk, a folder that
vanished); 130 on Ctrl-C; 143 on SIGTERM, which is raised like Ctrl-C while a command runs so that
every ``finally`` (temporary files and folders) runs too.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence

from dynshape.errors import DynshapeError, InvalidInputError

__all__ = ["check_encoding", "run_guarded"]


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every ``finally`` (temporary files and folders) runs."""


#: The process that installed :func:`_on_sigterm` (a forked child inherits the handler).
_OWNER = [0]


def _on_sigterm(signum: int, frame: object) -> None:
    if os.getpid() != _OWNER[0]:  # a child forked before it set its own handling (the compile
        os._exit(128 + signum)  # helper, mid start-up): end it quietly, as SIGTERM's default would
    raise _Terminated


def _quiet_shutdown() -> None:
    """After the one line of an interruption, nothing more: what a library left half-started (a Dask
    cluster stopped while it started, whose exit handler then fails) is not reported at exit."""
    import threading

    sys.unraisablehook = lambda unraisable: None  # "Exception ignored in atexit callback ..."
    threading.excepthook = lambda args: None


def check_encoding(argv: Sequence[str]) -> None:
    """Raise :class:`~dynshape.errors.InvalidInputError` for an argument that is not valid UTF-8."""
    for text in argv:
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            shown = text.encode("utf-8", "backslashreplace").decode("ascii", "backslashreplace")
            raise InvalidInputError(f"argument '{shown}' is not valid UTF-8; give UTF-8 text") from None


def run_guarded(command: str, run: Callable[[], int]) -> int:
    """``run()`` with every failure turned into one line on stderr, ``dynshape COMMAND: error: ...``,
    and an exit code (see the module docstring); SIGTERM is handled like Ctrl-C meanwhile, so
    temporary files are removed."""
    import signal
    import threading

    name = f"dynshape {command}" if command else "dynshape"
    previous = None
    if threading.current_thread() is threading.main_thread():
        _OWNER[0] = os.getpid()
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return run()
    except DynshapeError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except _Terminated:
        print(f"{name}: terminated", file=sys.stderr)
        _quiet_shutdown()
        return 143
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        _quiet_shutdown()
        return 130
    except BrokenPipeError:  # the reader went away (`dynshape ... | head`): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a full disk, a folder that vanished, ...: the system's own words
        where = f" '{exc.filename}'" if exc.filename else ""
        print(f"{name}: error:{where} {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{name}: error: out of memory; ask for fewer trials or a shorter motion",
              file=sys.stderr)
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
