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
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError, ModelError, UnknownFrameError
from dynshape.urdf import TIP_FIX, EffectiveUrdf, UrdfProblems, effective_urdf, lock_fix
from dynshape.validation import as_array, as_vector

__all__ = ["MAX_ABS_Q", "MAX_GRAVITY", "checked_drive", "checked_gravity", "checked_model", "checked_q",
           "checked_q_batch", "checked_task_axes", "read_urdf"]

#: Largest gravity magnitude an :class:`~dynshape.model.Arm` accepts [m/s^2] (about 100 g).
MAX_GRAVITY = 1e3
#: Largest |q| a configuration may have [rad] (about 160 turns; beyond, angles lose their digits).
MAX_ABS_Q = 1e3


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
    def bad() -> InvalidInputError:
        return InvalidInputError(f"`task_axes` must be 1 to 3 distinct axes from 0, 1, 2 (x, y, z) given as "
                                 f"numbers, e.g. (0, 1) for the x-y plane; got {task_axes!r}")

    if isinstance(task_axes, (str, bytes)) or not isinstance(task_axes, Iterable):
        raise bad()
    try:
        raw = list(task_axes)
    except TypeError:
        raise bad() from None
    if not all(isinstance(a, (int, np.integer)) and not isinstance(a, bool) for a in raw):
        raise bad()
    axes = tuple(int(a) for a in raw)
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


def checked_q(q: ArrayLike, joint_names: Sequence[str], name: str = "q") -> NDArray[np.float64]:
    """``q`` as a finite (n,) float64 vector of at most :data:`MAX_ABS_Q` per joint, or an
    :class:`~dynshape.errors.InvalidInputError` naming what is wrong (n = ``len(joint_names)``)."""
    n = len(joint_names)
    try:
        size = np.size(q) if np.ndim(q) == 1 else None
    except (TypeError, ValueError):  # ragged nested lists: as_vector names them
        size = None
    if size is not None and size != n:
        raise InvalidInputError(f"`{name}` needs {n} values, one per joint ({', '.join(joint_names)}), "
                                f"got {size}")
    qv = as_vector(name, q, n)
    if np.any(np.abs(qv) > MAX_ABS_Q):
        raise InvalidInputError(f"`{name}` must have |q| <= {MAX_ABS_Q:g} per joint, got {qv.tolist()}")
    return qv


def checked_q_batch(q: ArrayLike, n: int, name: str = "q") -> NDArray[np.float64]:
    """``q`` as a finite (K, n) float64 array of at most :data:`MAX_ABS_Q` per entry, or an
    :class:`~dynshape.errors.InvalidInputError` naming what is wrong."""
    qb = as_array(name, q, shape=(None, n))
    if np.any(np.abs(qb) > MAX_ABS_Q):
        raise InvalidInputError(f"`{name}` must have |q| <= {MAX_ABS_Q:g} per joint")
    return qb


def checked_drive(given: Mapping[str, ArrayLike | None], old: Sequence[NDArray[np.float64]],
                  joint_names: Sequence[str]) -> list[NDArray[np.float64]]:
    """The joint dynamics of :meth:`~dynshape.model.Arm.with_joint_dynamics`: each of ``given``
    (name -> (n,) values >= 0, or ``None`` to keep the matching one of ``old``), checked."""
    values = []
    for (name, value), kept in zip(given.items(), old):
        if value is None:
            values.append(kept)
            continue
        v = as_vector(name, value, len(joint_names))
        if np.any(v < 0):
            raise InvalidInputError(f"`{name}` must be >= 0 per joint ({', '.join(joint_names)}), "
                                    f"got {v.tolist()}")
        values.append(v.copy())
    return values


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


def _range_text(model: pin.Model, j: int) -> str:
    """Joint ``j``'s range as text with its unit (``'[0, 0.04] m'``, ``'any value (continuous)'``)."""
    i = int(model.idx_qs[j])
    lo, hi = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
    unit = "m" if model.joints[j].shortname().removeprefix("JointModel").startswith("P") else "rad"
    return "any value (continuous)" if not np.isfinite(lo) else f"[{lo:g}, {hi:g}] {unit}"


def _lock_them(model: pin.Model, joints: Sequence[int], mimics: Mapping[str, str]) -> str:
    """How to lock ``joints``: their flags, leaving out the mimic joints that follow one of them."""
    names = {model.names[j]: j for j in joints}
    followers = [n for n in names if mimics.get(n) in names]
    fix = lock_fix({n: _range_text(model, j) for n, j in names.items() if n not in followers})
    return fix + "".join(f" ({n} follows {mimics[n]})" for n in followers)


def _tip_frame_id(model: pin.Model, tip_frame: str, problems: UrdfProblems) -> int | None:
    """The one frame called ``tip_frame``; None (and a problem, naming the frames) if there is not one."""
    matches = [i for i, f in enumerate(model.frames) if f.name == tip_frame]
    if not matches:
        frames = ", ".join(f.name for f in model.frames if f.name != "universe")
        problems.add(f"unknown task frame '{tip_frame}'", f"unknown task frame '{tip_frame}': choose one of "
                     f"the URDF's frames with {TIP_FIX}; the frames are: {frames}", error=UnknownFrameError)
        return None
    if len(matches) > 1:
        def shown(i: int) -> str:
            f = model.frames[i]
            return f"{f.type.name} frame on joint '{model.names[f.parentJoint]}'"

        parents = {model.frames[i].parentJoint for i in matches}
        others = sorted({f.name for f in model.frames if f.parentJoint in parents and f.name != tip_frame
                         and sum(g.name == f.name for g in model.frames) == 1})
        problems.add(f"ambiguous task frame '{tip_frame}'",
                     f"{len(matches)} frames are called '{tip_frame}' "
                     f"({'; '.join(shown(i) for i in matches)}); the task frame must be unambiguous: rename "
                     f"one in the URDF or choose another frame "
                     f"with {TIP_FIX}" + (f" (unique frames on the same joint: {', '.join(others)})"
                                          if others else ""))
        return None
    return matches[0]


def _check_chain(model: pin.Model, tip_frame: str, fid: int | None, mimics: Mapping[str, str],
                 problems: UrdfProblems) -> list[int]:
    """A serial chain of moving joints to the task frame (``fid``, None if there is none), each moving
    a body with mass; returns the joints off that chain. (Pinocchio fuses fixed joints, locked ones
    included, into frames: only moving joints are joints of the model.)"""
    parent = -1 if fid is None else model.frames[fid].parentJoint
    if parent == 0:
        last = model.njoints - 1
        ends = sorted({f.name for f in model.frames if f.parentJoint == last and last > 0})
        problems.add(f"task frame '{tip_frame}' on the world",
                     f"task frame '{tip_frame}' is fixed to the world; no joint moves it: choose a frame "
                     f"that the last joint moves with {TIP_FIX}"
                     + (f" (frames on joint '{model.names[last]}': {', '.join(ends)})" if ends else ""))
    branch = next((i for i in range(1, model.njoints) if model.parents[i] != i - 1), None)
    off: list[int] = []
    if parent > 0:
        chain = []
        j = parent
        while j > 0:
            chain.append(j)
            j = model.parents[j]
        off = [j for j in range(1, model.njoints) if j not in chain]
    listed = ", ".join(model.names[j] for j in off)
    these = f"joint {listed} is" if len(off) == 1 else f"joints {listed} are"
    them = "it" if len(off) == 1 else "them"
    if branch is not None:
        hangs = (f"joint '{model.names[branch]}' hangs from '{model.names[model.parents[branch]]}', not "
                 f"from '{model.names[branch - 1]}'")
        if off:
            problems.add(f"joints off the chain to '{tip_frame}': {listed}",
                         f"not a serial chain: {hangs}; {these} not between the base and the task frame "
                         f"'{tip_frame}': lock {them}: {_lock_them(model, off, mimics)}")
        else:  # no usable task frame: which joints to lock depends on the frame
            problems.add("not a serial chain", f"not a serial chain: {hangs}; lock every joint that is not "
                         "between the base and the task frame: --lock JOINT=VALUE (API: "
                         "lock={'JOINT': VALUE})")
    elif off:
        problems.add(f"joints after the task frame '{tip_frame}': {listed}",
                     f"task frame '{tip_frame}' hangs on joint '{model.names[parent]}', not at the end of "
                     f"the chain ('{model.names[model.njoints - 1]}'); {these} after it and would not move "
                     f"it: lock {them}: {_lock_them(model, off, mimics)}")
    for i in range(1, model.njoints):
        mass = float(model.inertias[i].mass)
        if not mass > 0 and i not in off:
            name = model.names[i]
            problems.add(f"joint '{name}' moves no mass",
                         f"joint '{name}' moves no mass ({mass:g} kg): give the link it moves an "
                         f"<inertial> with a mass > 0 in the URDF, or lock it: "
                         f"{lock_fix({name: _range_text(model, i)})}")
    return off


def _parsed(text: str, path: Path, problems: UrdfProblems) -> pin.Model | None:
    """The Pinocchio model of ``text``; None (and a problem) if the parser refuses a text that has
    problems already (they are likely the cause)."""
    try:
        with _captured_stderr() as said:
            model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError, OSError) as exc:
        complaint = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        failed = True
    else:
        complaint, failed = "", False
    lines = [" ".join(line.split()) for line in said[0].splitlines() if line.strip()]
    if lines:  # urdfdom reports some errors on stderr only, and says why on stderr
        complaint += f"{'; ' if complaint else ''}the parser says: {lines[0]}"
    elif not failed:
        return model
    if not len(problems):
        raise ModelError(f"malformed URDF '{path}': {complaint}")
    problems.add("the parser's complaint", f"the URDF parser refuses the file ({complaint}); its chain "
                 "and task frame are checked once it parses")
    return None


def checked_model(
    path: Path, source: str, tip_frame: str, *, task_axes: tuple[int, ...], lock: Mapping[str, float] | None,
    joint_dynamics: str,
) -> tuple[pin.Model, EffectiveUrdf, int]:
    """The checked ``pinocchio.Model`` of the URDF ``source`` (``path`` names it in messages), its
    effective URDF, and the id of the task frame ``tip_frame``; continuous joints get the range
    ±inf.

    Raises
    ------
    ModelError
        Every problem the URDF has, at once (see :class:`~dynshape.urdf.UrdfProblems`), each with
        the flag or the edit that fixes it; an :class:`~dynshape.errors.UnknownFrameError` if an
        unknown task frame is the only one.
    InvalidInputError
        A ``lock`` or ``joint_dynamics`` that the URDF's joints do not allow.
    """
    problems = UrdfProblems(path)
    urdf = effective_urdf(path, text=source, lock=lock, joint_dynamics=joint_dynamics, problems=problems)
    model = _parsed(urdf.text, path, problems) if urdf.tree else None  # no parser sees a non-tree
    fid = None
    if model is not None:
        multi = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nq != 1]
        if model.nv == 0:
            problems.add("no movable joints", "the URDF has no movable (revolute, continuous or prismatic) "
                         "joints" + (" once the locked ones are held" if urdf.locked else ""))
        elif multi or model.nq != model.nv:
            problems.add("joints of several coordinates", f"joints {', '.join(multi)} have more than one "
                         "coordinate (floating or planar); only revolute, continuous and prismatic joints "
                         "are supported: make them fixed in the URDF")
        else:
            continuous = [name in urdf.continuous for name in model.names[1:]]
            if any(continuous):  # the effective URDF's placeholder range becomes the real one
                idx = [int(model.idx_qs[j]) for j in range(1, model.njoints) if continuous[j - 1]]
                lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
                lo[idx], hi[idx] = -np.inf, np.inf
                model.lowerPositionLimit, model.upperPositionLimit = lo, hi
            fid = _tip_frame_id(model, tip_frame, problems)
            off = _check_chain(model, tip_frame, fid, urdf.mimics, problems)
            moving = model.nv - len(off)  # at least 1: the task frame's joint
            if moving < len(task_axes):
                axes, keep = "".join("xyz"[a] for a in task_axes), task_axes[:moving]
                problems.add(f"too few joints for a task in {axes}",
                             f"{moving} joint(s) move the task frame; a task of {len(task_axes)} coordinates "
                             f"({axes}) needs at least {len(task_axes)}: choose at most {moving} task axes, "
                             f"e.g. --task-axes {''.join('xyz'[a] for a in keep)} (API: task_axes={keep})"
                             + (", or lock fewer joints" if urdf.locked else ""))
    problems.raise_if_any()
    assert model is not None and fid is not None
    return model, urdf, fid
