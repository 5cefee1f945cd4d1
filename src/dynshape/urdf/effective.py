"""The effective URDF: the rewritten robot description that every engine builds from (see
:mod:`dynshape.urdf`)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dynshape.errors import InvalidInputError, ModelError
from dynshape.urdf.problems import IGNORE_DYNAMICS_FIX, MODEL_DYNAMICS_FIX, UrdfProblems, lock_fix
from dynshape.urdf.values import (
    MOVING_JOINTS,
    check_joints,
    check_links,
    check_origins,
    check_tree,
    floats,
    joint_axis,
    joint_range,
    shown_range,
)

__all__ = ["CONTINUOUS_RANGE", "JOINT_DYNAMICS", "EffectiveUrdf", "effective_urdf"]

#: What :func:`effective_urdf` may do with URDF joint damping and friction: model them in every
#: engine (the default), refuse them, or drop them in every engine.
JOINT_DYNAMICS = ("model", "refuse", "ignore")
#: The placeholder |limit| [rad] written for a continuous joint (the parser needs numbers; the
#: :class:`~dynshape.model.Arm` replaces it by inf, the plant leaves the joint unlimited).
CONTINUOUS_RANGE = 1e10
_DROPPED_WHEN_LOCKED = ("axis", "limit", "dynamics", "mimic", "calibration", "safety_controller")


@dataclass(frozen=True)
class EffectiveUrdf:
    """The rewritten robot description and what the rewriting did (treat the dicts as read-only).

    Attributes
    ----------
    text
        The URDF text that every engine builds from.
    locked
        Locked joints by URDF name, in file order, with their values in [rad] or [m] (mimic joints
        of locked joints included).
    continuous
        Names of the (unlocked) continuous joints, written as revolute joints of range
        ``±CONTINUOUS_RANGE``.
    joint_dynamics
        ``'model'``, ``'refuse'`` or ``'ignore'`` (see the module's notes).
    dynamics
        Joints whose non-zero damping [N m s/rad] and friction [N m] every engine models, by name:
        ``(damping, friction)`` (empty unless ``joint_dynamics='model'``). The ``<dynamics>``
        elements are removed from :attr:`text` all the same: the :class:`~dynshape.model.Arm`
        carries the values and hands them to every engine (MuJoCo would read ``friction`` as its
        constraint ``frictionloss``, not the smooth law the others use; ``docs/design.md §8``).
    ignored
        Joints whose non-zero damping [N m s/rad] and friction [N m] were removed, by name:
        ``(damping, friction)`` (empty unless ``joint_dynamics='ignore'``).
    mimics
        The joints that still move and mimic (``<mimic>``) another, with their leader's name (empty
        for a URDF without problems: a moving mimic joint is one).
    tree
        Whether the joints make a tree (each link the child of one joint at most, no loop); where
        they do not, nothing may parse the text (a closed chain can crash the model's parser).
    """

    text: str
    locked: dict[str, float] = field(default_factory=dict)
    continuous: tuple[str, ...] = ()
    joint_dynamics: str = "model"
    dynamics: dict[str, tuple[float, float]] = field(default_factory=dict)
    ignored: dict[str, tuple[float, float]] = field(default_factory=dict)
    mimics: dict[str, str] = field(default_factory=dict)
    tree: bool = True


def _lock_values(joints: dict[str, ET.Element], lock: Mapping[str, float] | None,
                 unchecked: set[str]) -> dict[str, float]:
    """The user's lock values, checked against the joints they name (not against the range of the
    ``unchecked`` joints, whose range is itself a problem)."""
    if lock is None:
        return {}
    if not isinstance(lock, Mapping):
        raise InvalidInputError("`lock` must map joint names to values ([rad] or [m]), got "
                                f"{type(lock).__name__}")
    moving = [n for n, j in joints.items() if j.get("type") in MOVING_JOINTS]
    out: dict[str, float] = {}
    for name, value in lock.items():
        joint = joints.get(name) if isinstance(name, str) else None
        if joint is None:
            raise InvalidInputError(f"`lock` names unknown joint {name!r}; the movable joints are: "
                                    f"{', '.join(moving) or '(none)'}")
        if joint.get("type") not in MOVING_JOINTS:
            raise InvalidInputError(f"`lock` names joint '{name}' of type '{joint.get('type')}'; only "
                                    f"revolute, continuous and prismatic joints can be locked "
                                    f"(movable: {', '.join(moving)})")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InvalidInputError(f"`lock` value of joint '{name}' must be a number in "
                                    f"{shown_range(joint)}, got {value!r}") from None
        if name not in unchecked:
            _check_in_range(joint, name, v, "`lock` value")
        out[name] = v
    return out


def _check_in_range(joint: ET.Element, name: str, v: float, what: str) -> None:
    lo, hi = joint_range(joint)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InvalidInputError(f"{what} of joint '{name}' must be a finite number in "
                                f"{shown_range(joint)}, got {v!r}")


def _mimics(joints: dict[str, ET.Element], problems: UrdfProblems) -> dict[str, tuple[str, float, float]]:
    """(leader, multiplier, offset) of every moving mimic joint, by name."""
    out = {}
    for name, joint in joints.items():
        el = joint.find("mimic")
        if el is None or joint.get("type") not in MOVING_JOINTS:
            continue
        mult, off = floats(el.get("multiplier"), 1, 1.0), floats(el.get("offset"), 1, 0.0)
        if mult is None or off is None:
            problems.add(f"joint '{name}' mimic", f"joint '{name}' has a malformed <mimic multiplier="
                         f"{el.get('multiplier')!r} offset={el.get('offset')!r}>; they must be numbers: "
                         "correct it in the URDF")
            continue
        out[name] = (el.get("joint", "?"), mult[0], off[0])
    return out


def _resolve_mimics(joints: dict[str, ET.Element], locked: dict[str, float],
                    mimics: dict[str, tuple[str, float, float]], unchecked: set[str],
                    problems: UrdfProblems) -> dict[str, float]:
    """Lock every mimic joint of a locked joint (its value checked against its range, unless it is
    ``unchecked``); a mimic joint whose leader moves is a problem."""
    out = dict(locked)
    changed = True
    while changed:  # a mimic of a mimic follows once its leader is locked
        changed = False
        for name, (leader, mult, off) in mimics.items():
            if leader in out and name not in locked and name not in out:
                value = mult * out[leader] + off
                if name not in unchecked:
                    _check_in_range(joints[name], name, value, f"the value {mult:g} * {out[leader]:g} + "
                                    f"{off:g} that it mimics of '{leader}' (locked)")
                out[name] = value
                changed = True
    for name, (leader, mult, off) in mimics.items():
        if leader not in out:
            root, seen = leader, {name}
            while root in mimics and root not in seen:  # the leader of a chain of mimics is the one to lock
                seen.add(root)
                root = mimics[root][0]
            moving = joints.get(root) is not None and joints[root].get("type") in MOVING_JOINTS
            hint = (f"lock it with its leader: {lock_fix({root: shown_range(joints[root])})}" if moving
                    else "remove the <mimic> from the URDF")
            problems.add(f"mimic joint '{name}'",
                         f"joint '{name}' mimics joint '{leader}' (q = {mult:g} q_{leader} + {off:g}); mimic "
                         f"joints are not supported (no engine here models the coupling): {hint}")
        elif name in locked:  # the user gave the follower's value too: it must agree with the coupling
            expect = mult * out[leader] + off
            if abs(locked[name] - expect) > 1e-9 * max(1.0, abs(expect)):
                raise InvalidInputError(f"`lock` value {locked[name]:g} of joint '{name}' disagrees with "
                                        f"its mimic of '{leader}': {mult:g} * {out[leader]:g} + {off:g} = "
                                        f"{expect:g} (leave it out, it follows its leader)")
    return {n: out[n] for n in joints if n in out}  # file order


def _lock_joint(joint: ET.Element, value: float, problems: UrdfProblems) -> None:
    """Turn ``joint`` into a fixed joint at ``value``: origin * motion(value)."""
    import pinocchio as pin  # only here: reading a URDF needs no dynamics library

    el = joint.find("origin")
    xyz = floats(None if el is None else el.get("xyz"), 3)
    rpy = floats(None if el is None else el.get("rpy"), 3)
    if xyz is None or rpy is None or not np.all(np.isfinite(xyz + rpy)):
        name = joint.get("name")
        problems.add(f"joint '{name}' origin", f"joint '{name}' has a malformed <origin xyz=... rpy=...>: "
                     "correct it in the URDF")
        xyz, rpy = [0.0] * 3, [0.0] * 3
    pos, rot = np.asarray(xyz, float), np.asarray(pin.rpy.rpyToMatrix(*rpy), float)
    axis = joint_axis(joint)
    assert axis is not None  # check_joints
    if joint.get("type") == "prismatic":
        pos = pos + rot @ (axis * value)
    else:
        rot = rot @ np.asarray(pin.AngleAxis(value, axis).matrix(), float)
    rpy = np.asarray(pin.rpy.matrixToRpy(rot), float)
    for tag in (*_DROPPED_WHEN_LOCKED, "origin"):
        for child in joint.findall(tag):
            joint.remove(child)
    joint.set("type", "fixed")
    joint.insert(0, ET.Element("origin", xyz=" ".join(repr(float(x)) for x in pos),
                               rpy=" ".join(repr(float(x)) for x in rpy)))


def _joint_dynamics(joints: dict[str, ET.Element], locked: dict[str, float], mode: str,
                    problems: UrdfProblems) -> dict[str, tuple[float, float]]:
    """Non-zero (damping, friction) of the moving joints; refused, or removed from the text (to be
    modelled or ignored), as ``mode`` says."""
    found: dict[str, tuple[float, float]] = {}
    for name, joint in joints.items():
        if joint.get("type") not in MOVING_JOINTS or name in locked:
            continue
        for el in joint.findall("dynamics"):
            vals = [floats(el.get(k), 1) for k in ("damping", "friction")]
            if any(v is None or not np.isfinite(v[0]) or v[0] < 0 for v in vals):
                problems.add(f"joint '{name}' dynamics", f"joint '{name}' has <dynamics damping="
                             f"{el.get('damping')!r} friction={el.get('friction')!r}>; they must be numbers "
                             ">= 0: correct them in the URDF")
                continue
            d, f = (v[0] for v in vals)  # type: ignore[index]
            if d or f:
                found[name] = (d, f)
    if found and mode == "refuse":
        groups: dict[tuple[float, float], list[str]] = {}  # joints of the same values together
        for n, values in found.items():
            groups.setdefault(values, []).append(n)
        listed = "; ".join(f"{', '.join(names)} (damping {d:g}, friction {f:g})"
                           for (d, f), names in groups.items())
        problems.add(f"damping or friction on {len(found)} joint{'s' if len(found) > 1 else ''}",
                     f"joint damping [N m s/rad] or friction [N m] on {listed}: refused "
                     f"(joint_dynamics 'refuse'); model them in every engine alike with "
                     f"{MODEL_DYNAMICS_FIX}, drop them in every engine alike with {IGNORE_DYNAMICS_FIX}, "
                     "or remove them from the URDF")
    if mode != "refuse":
        for joint in joints.values():
            for el in joint.findall("dynamics"):
                joint.remove(el)
    return found if mode != "refuse" else {}


def effective_urdf(
    path: str | Path, *, text: str | None = None, lock: Mapping[str, float] | None = None,
    joint_dynamics: str = "model", problems: UrdfProblems | None = None,
) -> EffectiveUrdf:
    """Check the URDF at ``path`` and rewrite it into the text every engine builds from.

    Parameters
    ----------
    path
        The robot description (with ``text``: only its name in messages).
    text
        The robot description's text, read from ``path`` when not given (a plan file carries it).
    lock
        Joints to hold fixed, by URDF joint name, at a value in [rad] (revolute, continuous) or
        [m] (prismatic) inside the joint's limits. Mimic joints of a locked joint follow it.
    joint_dynamics
        ``'model'`` (default: non-zero joint damping and friction are read into
        :attr:`EffectiveUrdf.dynamics`, for every engine to model), ``'refuse'`` (a URDF with any is a
        :class:`~dynshape.errors.ModelError`) or ``'ignore'`` (dropped, for every engine).
    problems
        Where to add the URDF's problems (see :class:`UrdfProblems`; the caller raises them, with
        its own). The text returned is then a best effort, with placeholders where the file is
        wrong: build nothing from it while ``problems`` holds any. Default: raise them here.

    Raises
    ------
    ModelError
        Every problem the file has, at once: malformed or physically meaningless values, a
        mimic joint whose leader moves, refused joint dynamics; or XML that does not parse.
    InvalidInputError
        A ``lock`` that names an unknown or fixed joint, or a value outside its range.
    """
    path = Path(path)
    if joint_dynamics not in JOINT_DYNAMICS:
        raise InvalidInputError(f"`joint_dynamics` must be one of {', '.join(JOINT_DYNAMICS)}, "
                                f"got {joint_dynamics!r}")
    try:
        root = ET.parse(path).getroot() if text is None else ET.fromstring(text)
    except (ET.ParseError, OSError, ValueError) as exc:
        raise ModelError(f"malformed URDF '{path}': {exc}") from None
    found = UrdfProblems(path) if problems is None else problems
    check_links(root, found)
    check_origins(root, found)
    joints = {j.get("name", "?"): j for j in root.findall("joint")}  # not the transmissions' <joint>
    tree = check_tree(joints, found)
    unchecked = check_joints(joints, found)
    mimics = _mimics(joints, found)
    locked = _resolve_mimics(joints, _lock_values(joints, lock, unchecked), mimics, unchecked, found)
    kept = _joint_dynamics(joints, locked, joint_dynamics, found)
    for name, value in locked.items():
        _lock_joint(joints[name], value, found)
    continuous = []
    for name, joint in joints.items():
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            assert limit is not None  # check_joints
            limit.set("lower", repr(-CONTINUOUS_RANGE))
            limit.set("upper", repr(CONTINUOUS_RANGE))
            continuous.append(name)
    if problems is None:
        found.raise_if_any()
    return EffectiveUrdf(
        text=ET.tostring(root, encoding="unicode"), locked=locked, continuous=tuple(continuous),
        joint_dynamics=joint_dynamics, dynamics=kept if joint_dynamics == "model" else {},
        ignored=kept if joint_dynamics == "ignore" else {},
        mimics={n: leader for n, (leader, _, _) in mimics.items() if n not in locked}, tree=tree,
    )
