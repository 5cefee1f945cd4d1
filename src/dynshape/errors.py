"""The library's exceptions: one base class, subclasses that also inherit the matching builtin.

Every error names the bad value and what is allowed, so that a caller (and the CLI, which turns
them into one line and exit code 2) never has to read a traceback from inside NumPy.
"""

from __future__ import annotations


class DynshapeError(Exception):
    """Base class of every error that dynshape raises on purpose."""


class InvalidInputError(DynshapeError, ValueError):
    """An argument has the wrong shape, a non-finite value or a value outside what is allowed."""


class ModelError(DynshapeError, ValueError):
    """A robot description cannot be used: missing or malformed URDF, unknown frame, bad joints."""


class UnknownFrameError(ModelError, KeyError):
    """A frame name that the model does not have; the message lists the frames it has."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InfeasibleError(DynshapeError, ValueError):
    """The request is well-formed but cannot be met: unreachable target, torque limits, no solution."""


class SimulationError(DynshapeError, RuntimeError):
    """A simulation could not be run or diverged."""


class OutputError(DynshapeError, OSError):
    """An output location cannot be written as asked (exists, is a file, is not writable)."""
