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
#: The signal that reached the command, once one has: where Python runs the handler inside a callback
#: whose exceptions it only reports (a weakref callback of the import system, mid start-up), the
#: exception raised there is lost and the command would go on as if nothing came; this remembers it.
_RECEIVED: list[int] = []


def _on_sigterm(signum: int, frame: object) -> None:
    if os.getpid() != _OWNER[0]:  # a child forked before it set its own handling (the compile
        os._exit(128 + signum)  # helper, mid start-up): end it quietly, as SIGTERM's default would
    _RECEIVED.append(signum)
    raise _Terminated


def _on_sigint(signum: int, frame: object) -> None:
    _RECEIVED.append(signum)
    raise KeyboardInterrupt


def _lost_signal_hook(report: Callable[[object], None]) -> Callable[[object], None]:
    """An unraisable-exception hook that keeps quiet about the interruption a callback swallowed (the
    command reports it itself once ``run`` returns, :data:`_RECEIVED`) and passes on anything else."""
    def hook(unraisable: object) -> None:
        if not (_RECEIVED and isinstance(getattr(unraisable, "exc_value", None), KeyboardInterrupt)):
            report(unraisable)
    return hook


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
    _RECEIVED.clear()
    if threading.current_thread() is threading.main_thread():
        _OWNER[0] = os.getpid()
        interrupt = signal.getsignal(signal.SIGINT)  # Python's own, unless the caller ignores Ctrl-C
        previous = (signal.signal(signal.SIGTERM, _on_sigterm),
                    signal.signal(signal.SIGINT, _on_sigint) if interrupt is signal.default_int_handler
                    else interrupt)
    unraisable = sys.unraisablehook
    sys.unraisablehook = ours = _lost_signal_hook(unraisable)
    try:
        code = run()
        if _RECEIVED:  # a signal whose exception was lost (see _RECEIVED): it ends the command now
            raise _Terminated if _RECEIVED[0] == signal.SIGTERM else KeyboardInterrupt
        return code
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
        if sys.unraisablehook is ours:  # (an interruption's quiet shutdown replaced it for good)
            sys.unraisablehook = unraisable
        if previous is not None:
            signal.signal(signal.SIGTERM, previous[0])
            signal.signal(signal.SIGINT, previous[1])
