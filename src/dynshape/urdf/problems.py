"""The problems of one URDF, collected so that the user learns them all at once, each with its fix.

A problem is one line that names the link, joint or frame, says what is wrong and how to fix it:
the command-line flag and the API argument that do (``--lock JOINT=VALUE`` / ``lock={...}``,
``--joint-dynamics ignore`` / ``joint_dynamics='ignore'``, ``--tip FRAME`` / ``tip_frame``), or the
edit to the file. :meth:`UrdfProblems.raise_if_any` raises them together as one
:class:`~dynshape.errors.ModelError`: one problem as one line, several as a first line that stands
alone (how many, and what each is about) followed by one line per problem.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from dynshape.errors import ModelError

__all__ = ["IGNORE_DYNAMICS_FIX", "MODEL_DYNAMICS_FIX", "TIP_FIX", "UrdfProblems", "lock_fix"]

#: The fix that drops refused joint damping and friction in every engine.
IGNORE_DYNAMICS_FIX = "--joint-dynamics ignore (API: joint_dynamics='ignore')"
#: The fix that models refused joint damping and friction in every engine.
MODEL_DYNAMICS_FIX = "--joint-dynamics model (API: joint_dynamics='model')"
#: The fix for a task frame that cannot be used.
TIP_FIX = "--tip FRAME (API: tip_frame='FRAME')"


def lock_fix(ranges: Mapping[str, str]) -> str:
    """The flags and the API argument that lock the joints ``ranges`` names, with the range each
    value must be in (joint name -> the range as text, e.g. ``'[0, 0.04] m'``)."""
    names = list(ranges)
    flags = " ".join(f"--lock {n}=VALUE" for n in names)
    api = "{" + ", ".join(f"{n!r}: VALUE" for n in names) + "}"
    within = (f"VALUE in {ranges[names[0]]}" if len(names) == 1
              else "; ".join(f"{n} in {r}" for n, r in ranges.items()))
    return f"{flags} (API: lock={api}), {within}"


def _one_line(text: str) -> str:
    """``text`` with its line breaks written ``\\r``, ``\\n`` (a file or frame name may hold one)."""
    return text.replace("\r", "\\r").replace("\n", "\\n")


class UrdfProblems:
    """The problems found in one robot description, raised together by :meth:`raise_if_any`.

    Parameters
    ----------
    name
        The URDF's file (or what stands for it) as the messages name it.
    """

    def __init__(self, name: str | Path) -> None:
        self.name = _one_line(str(name))
        self._found: list[tuple[str, str, type[ModelError]]] = []

    def add(self, summary: str, detail: str, *, error: type[ModelError] = ModelError) -> None:
        """Record one problem: ``summary`` a few words for the first line of several (``"link 'hand'
        inertia"``), ``detail`` its line with the fix (a line break in it is written ``\\n``);
        ``error`` the class to raise if it is the only one."""
        self._found.append((_one_line(summary), _one_line(detail), error))

    def __len__(self) -> int:
        return len(self._found)

    def raise_if_any(self) -> None:
        """Raise every problem found, as one :class:`~dynshape.errors.ModelError`; nothing if none."""
        if not self._found:
            return
        if len(self._found) == 1:
            _, detail, error = self._found[0]
            raise error(f"URDF '{self.name}': {detail}")
        head = (f"URDF '{self.name}' has {len(self._found)} problems: "
                + "; ".join(summary for summary, _, _ in self._found))
        raise ModelError("\n".join([head, *(f"  - {detail}" for _, detail, _ in self._found)]))
