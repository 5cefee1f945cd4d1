"""The one progress display for long runs (Monte Carlo rollouts, the study's stages, a command's
stages, the frames of an animation), built on tqdm.

:class:`Progress` draws one line on stderr, rewritten in place, with the count, the rate and the
time left, and only when enabled: by default when the stream is a terminal. Everything else (tests,
pipes, log files) sees nothing, and no tqdm object is made then. :func:`stage_display` is the
commands' display of a run in stages: that bar on a terminal, else one plain line per stage.

The bars are a private tqdm subclass with no monitor thread and a thread-only write lock, so that
showing a bar neither starts a thread nor fixes the multiprocessing start method in a process that
later forks workers (:mod:`dynshape.experiments.parallel`); tqdm's own defaults are left alone.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress", "StageClock", "stage_display"]


class _Bar(tqdm):  # type: ignore[misc]
    monitor_interval = 0  # no TMonitor thread
    _lock = threading.RLock()  # set here, so that tqdm never makes its multiprocessing lock


def _size(stream: TextIO) -> tuple[int, int]:
    """The columns and lines of the terminal behind ``stream``, 0 where it reports none."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return 0, 0
    return size.columns, size.lines


class Progress:
    """Count ``total`` units of work and show ``label:  42%|████  | 840/2000 [00:01<00:01, 650trials/s]``.

    Parameters
    ----------
    total
        Units of work (e.g. trials).
    label
        Shown before the counter.
    unit
        Name of one unit of work (the rate is shown per unit and second, or seconds per unit).
    enabled
        ``True`` / ``False`` to force; ``None`` (default) shows it only when ``stream`` is a terminal.
    stream
        Where to draw (default ``sys.stderr``).
    min_interval
        Least time between redraws in [s].
    leave
        Leave the last state on the screen when closed (default), or erase the line (a status that
        matters only while it runs).

    Use it as a context manager; the final line is completed on exit.
    """

    def __init__(
        self,
        total: int,
        *,
        label: str = "simulating",
        unit: str = "trials",
        enabled: bool | None = None,
        stream: TextIO | None = None,
        min_interval: float = 0.1,
        leave: bool = True,
    ) -> None:
        self._stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self._stream, "isatty", None)
            enabled = bool(isatty()) if callable(isatty) else False
        self.enabled = bool(enabled)
        self.total = max(int(total), 0)
        self.done = 0
        self._bar: tqdm | None = None
        if self.enabled:
            # a terminal reporting 0 x 0 (a bare pty, `script`) gets 80 columns and 20 lines: tqdm would
            # take 0 lines as -1 and draw nothing
            width, lines = _size(self._stream)
            self._bar = _Bar(total=self.total, desc=label, unit=unit, file=self._stream,
                             mininterval=float(min_interval), miniters=1, dynamic_ncols=width > 0,
                             ncols=None if width > 0 else 80, nrows=None if lines > 0 else 20,
                             leave=bool(leave))

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, count: int = 1) -> None:
        """Add ``count`` finished units."""
        step = min(self.total, self.done + int(count)) - self.done
        self.done += step
        if self._bar is not None and step:
            self._bar.update(step)

    def advance_to(self, done: int, note: str | None = None) -> None:
        """Set the finished count to ``done`` (never backwards) and show ``note`` after the bar."""
        if self._bar is not None and note is not None:
            self._bar.set_postfix_str(note, refresh=False)
        self.update(max(0, min(int(done), self.total) - self.done))
        if self._bar is not None:
            self._bar.refresh()

    def close(self) -> None:
        """Draw the last state and end the line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self.enabled = False


class StageClock:
    """Numbered stage announcements and lap times of a long computation (a study).

    ``stage(label)`` calls ``on_stage(f"[i/N] {label}")`` (i counts from 1, N is ``total``; nothing
    without ``on_stage``); ``lap(name)`` records the seconds since the previous lap (or the start)
    in :attr:`seconds`.
    """

    def __init__(self, total: int, on_stage: Callable[[str], None] | None = None) -> None:
        self.total = int(total)
        self.seconds: dict[str, float] = {}
        self._count = iter(range(1, self.total + 1))
        self._on_stage = on_stage
        self._clock = time.perf_counter()

    def stage(self, label: str) -> None:
        """Announce the next stage."""
        if self._on_stage is not None:
            self._on_stage(f"[{next(self._count)}/{self.total}] {label}")

    def lap(self, name: str) -> None:
        """Record the time since the last lap as ``seconds[name]``."""
        now = time.perf_counter()
        self.seconds[name] = now - self._clock
        self._clock = now



def stage_display(label: str, total: int, *, quiet: bool = False, start: float | None = None,
                  lines: bool = True) -> tuple[Progress, Callable[[str], None]]:
    """The progress of a run in ``total`` stages, for a command: on a terminal one bar (rate and time
    left) with the stage's label beside it; elsewhere (a pipe, a log) one plain line per stage on
    stderr with the seconds since ``start`` (default: now); nothing with ``quiet``.

    With ``lines=False``, nothing but the terminal's bar, which is erased at the end: the status of
    a command that is quick once warm (its output is its result) but can take seconds the first time.

    Returns the bar (a context manager; :meth:`Progress.advance_to` ``total`` at the end) and the
    ``on_stage(text)`` callback, which takes the labels of :meth:`StageClock.stage` (``"[i/N] what"``).
    """
    began = time.perf_counter() if start is None else start
    bar = Progress(total, label=label, unit="stage", enabled=False if quiet else None, leave=lines)
    stages = iter(range(total))

    def on_stage(text: str) -> None:
        if bar.enabled:
            bar.advance_to(next(stages, total), note=text.split("] ", 1)[-1])
        elif lines and not quiet:
            print(f"{text} ({time.perf_counter() - began:.1f} s)", file=sys.stderr, flush=True)

    return bar, on_stage
