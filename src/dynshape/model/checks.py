"""What an :class:`~dynshape.model.Arm` is built from, checked: its URDF, task axes, gravity, model.

:func:`checked_model` builds the ``pinocchio.Model`` that an :class:`~dynshape.model.Arm` wraps and
checks what the rest of dynshape relies on: only one-coordinate joints, a serial chain of moving
joints from the base to the task frame, each moving a body with mass, and one unambiguous task
frame that the last joint moves.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError, ModelError, UnknownFrameError
from dynshape.urdf import EffectiveUrdf, effective_urdf
from dynshape.validation import as_vector

__all__ = ["MAX_GRAVITY", "checked_gravity", "checked_model", "checked_task_axes", "read_urdf"]

#: Largest gravity magnitude an :class:`~dynshape.model.Arm` accepts [m/s^2] (about 100 g).
MAX_GRAVITY = 1e3


def read_urdf(path: Path) -> str:
    """The text of the URDF file at ``path`` (a :class:`~dynshape.errors.ModelError` if there is none)."""
    if not path.is_file():
        raise ModelError(f"URDF file not found: '{path}' (give the path of an existing .urdf file)")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read URDF '{path}': {exc}") from None


def checked_task_axes(task_axes: Sequence[int]) -> tuple[int, ...]:
    """``task_axes`` as a tuple of 1 to 3 distinct axes out of 0, 1, 2 (x, y, z), or raise."""
    axes = tuple(int(a) for a in task_axes)
    if not 1 <= len(axes) <= 3 or len(set(axes)) != len(axes) or any(a not in (0, 1, 2) for a in axes):
        raise InvalidInputError(
            f"`task_axes` must be 1 to 3 distinct axes from 0, 1, 2 (x, y, z), got {tuple(task_axes)}"
        )
    return axes


def checked_gravity(gravity: ArrayLike) -> NDArray[np.float64]:
    """``gravity`` (3,) in [m/s^2], finite and of magnitude at most :data:`MAX_GRAVITY`, or raise."""
    g = as_vector("gravity", gravity, 3)
    if np.max(np.abs(g)) > MAX_GRAVITY or np.linalg.norm(g) > MAX_GRAVITY:  # max first: no overflow
        raise InvalidInputError(
            f"`gravity` {g.tolist()} m/s^2 is too strong; its magnitude may be at most {MAX_GRAVITY:g} m/s^2"
        )
    return g


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Collect what C++ code writes to file descriptor 2 meanwhile (into the one-item list)."""
    said = [""]
    try:
        saved = os.dup(2)
    except OSError:
        yield said
        return
    with tempfile.TemporaryFile() as sink:
        sys.stderr.flush()
        os.dup2(sink.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            said[0] = sink.read().decode("utf-8", "replace")


def _tip_frame_id(model: pin.Model, path: Path, tip_frame: str) -> int:
    """The one frame called ``tip_frame`` (raises listing the frames, or the matches)."""
    matches = [i for i, f in enumerate(model.frames) if f.name == tip_frame]
    if not matches:
        frames = ", ".join(f.name for f in model.frames if f.name != "universe")
        raise UnknownFrameError(f"unknown task frame '{tip_frame}' in '{path}'; the frames are: {frames}")
    if len(matches) > 1:
        def shown(i: int) -> str:
            f = model.frames[i]
            return f"{f.type.name} frame on joint '{model.names[f.parentJoint]}'"

        parents = {model.frames[i].parentJoint for i in matches}
        others = sorted({f.name for f in model.frames if f.parentJoint in parents and f.name != tip_frame
                         and sum(g.name == f.name for g in model.frames) == 1})
        raise ModelError(
            f"URDF '{path}': {len(matches)} frames are called '{tip_frame}' "
            f"({'; '.join(shown(i) for i in matches)}); the task frame must be unambiguous: rename one "
            f"in the URDF or choose another frame"
            + (f" (unique frames on the same joint: {', '.join(others)})" if others else ""))
    return matches[0]


def _lock_hint(model: pin.Model, joints: Sequence[int]) -> str:
    names = [model.names[j] for j in joints]
    return (f"lock them: Arm(..., lock={{{', '.join(repr(n) + ': VALUE' for n in names)}}}) "
            f"(CLI: {' '.join('--lock ' + n + '=VALUE' for n in names)})")


def _check_model(model: pin.Model, path: Path, tip_frame: str) -> int:
    """A serial chain of moving joints, each moving a body with mass, to a tip frame that the last
    one moves; returns the tip frame's id. (Pinocchio fuses fixed joints, locked ones included, into
    frames: only moving joints are joints of the model.)"""
    fid = _tip_frame_id(model, path, tip_frame)
    parent = model.frames[fid].parentJoint
    if parent == 0:
        raise ModelError(f"task frame '{tip_frame}' in '{path}' is fixed to the world; no joint moves it")
    chain = []
    j = parent
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    off = [j for j in range(1, model.njoints) if j not in chain]
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise ModelError(f"URDF '{path}' is not a serial chain: joint '{model.names[i]}' hangs from "
                             f"'{model.names[model.parents[i]]}', not from '{model.names[i - 1]}'; the "
                             f"joints {', '.join(model.names[j] for j in off)} are not between the base and "
                             f"the task frame '{tip_frame}': {_lock_hint(model, off)}")
    if off:
        raise ModelError(f"task frame '{tip_frame}' in '{path}' hangs on joint '{model.names[parent]}', "
                         f"not at the end of the chain ('{model.names[model.njoints - 1]}'); the joints "
                         f"after it would not move it: {_lock_hint(model, off)}")
    for i in range(1, model.njoints):
        mass = float(model.inertias[i].mass)
        if not mass > 0:
            raise ModelError(f"URDF '{path}': joint '{model.names[i]}' moves no mass ({mass:g} kg)")
    return fid


def checked_model(
    path: Path, source: str, tip_frame: str, *, task_axes: tuple[int, ...], lock: Mapping[str, float] | None,
    joint_dynamics: str,
) -> tuple[pin.Model, EffectiveUrdf, int]:
    """The checked ``pinocchio.Model`` of the URDF ``source`` (``path`` names it in messages), its
    effective URDF, and the id of the task frame ``tip_frame``; continuous joints get the range
    ±inf. Raises :class:`~dynshape.errors.ModelError` for what the model cannot be used for."""
    urdf = effective_urdf(path, text=source, lock=lock, joint_dynamics=joint_dynamics)
    try:
        with _captured_stderr() as said:
            model = pin.buildModelFromXML(urdf.text)
    except (RuntimeError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"malformed URDF '{path}': {first}") from None
    complaint = [line for line in said[0].splitlines() if line.strip()]
    if complaint:  # urdfdom reports some errors on stderr and builds a model anyway
        raise ModelError(f"malformed URDF '{path}': the parser says: {complaint[0].strip()}")
    if model.nv == 0:
        raise ModelError(f"URDF '{path}' has no movable joints")
    if model.nq != model.nv:
        raise ModelError(
            f"URDF '{path}' has joints with more than one coordinate (floating or planar); "
            "only revolute, continuous and prismatic joints are supported"
        )
    continuous = [name in urdf.continuous for name in model.names[1:]]
    if any(continuous):  # the effective URDF's placeholder range becomes the real one
        idx = [int(model.idx_qs[j]) for j in range(1, model.njoints) if continuous[j - 1]]
        lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
        lo[idx], hi[idx] = -np.inf, np.inf
        model.lowerPositionLimit, model.upperPositionLimit = lo, hi
    fid = _check_model(model, path, tip_frame)
    if model.nv < len(task_axes):
        raise ModelError(f"URDF '{path}' has {model.nv} joint(s); a task of {len(task_axes)} coordinates "
                         f"({''.join('xyz'[a] for a in task_axes)}) needs at least {len(task_axes)}")
    return model, urdf, fid
