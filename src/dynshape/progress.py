"""A minimal progress display on stderr for long runs (no third-party dependency).

It draws one line, rewritten in place, and only when enabled: by default when the stream is a
terminal. Everything else (tests, pipes, log files) sees nothing.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Count ``total`` units of work and show ``label: 42% (840/2000 trials) 1.3 s``.

    Parameters
    ----------
    total
        Units of work (e.g. trials).
    label
        Shown before the counter.
    unit
        Name of one unit of work.
    enabled
        ``True`` / ``False`` to force; ``None`` (default) shows it only on a terminal.
    stream
        Where to draw (default ``sys.stderr``).
    min_interval
        Least time between redraws in [s].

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
    ) -> None:
        self._stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self._stream, "isatty", None)
            enabled = bool(isatty()) if callable(isatty) else False
        self.enabled = bool(enabled)
        self.total = max(int(total), 0)
        self.done = 0
        self._label, self._unit = label, unit
        self._start = time.perf_counter()
        self._last = -float("inf")
        self._interval = float(min_interval)

    def __enter__(self) -> Progress:
        self._draw(force=True)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, count: int = 1) -> None:
        """Add ``count`` finished units."""
        self.done = min(self.total, self.done + int(count))
        self._draw(force=self.done >= self.total)

    def close(self) -> None:
        """Draw the last state and end the line."""
        if self.enabled:
            self._draw(force=True)
            self._stream.write("\n")
            self._stream.flush()
            self.enabled = False

    def _draw(self, *, force: bool) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self._interval:
            return
        self._last = now
        pct = 100.0 * self.done / self.total if self.total else 100.0
        self._stream.write(
            f"\r{self._label}: {pct:3.0f}% ({self.done}/{self.total} {self._unit}) "
            f"{now - self._start:.1f} s"
        )
        self._stream.flush()
