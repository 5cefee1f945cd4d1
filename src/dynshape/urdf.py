"""The effective URDF of an arm: the one robot description that every engine reads.

A URDF file describes more than the serial arm that dynshape simulates: fingers, mimic joints,
continuous joints, joint damping and friction. :func:`effective_urdf` checks the file's numbers and
rewrites it into the text that both Pinocchio (the :class:`~dynshape.model.Arm`, hence the compiled
engine) and MuJoCo (the plant) build from, so the engines can never see different joints:

- a **locked** joint (``lock={name: value}``, [rad] or [m]) becomes a ``fixed`` joint whose origin is
  the joint's origin composed with its motion at that value (a rotation about its axis, a
  translation along it); a joint that mimics (``<mimic>``) a locked joint is locked too, at
  ``multiplier * value + offset``;
- a **mimic** joint whose leader moves is refused: no engine here models the coupling (Pinocchio
  and MuJoCo would each treat it differently, or silently not at all);
- a **continuous** joint becomes a ``revolute`` joint with the placeholder range
  ``±CONTINUOUS_RANGE``; the :class:`~dynshape.model.Arm` replaces it by ±inf and the plant makes
  the joint unlimited (as MuJoCo's own URDF import does with a continuous joint);
- joint **damping and friction** (``<dynamics damping=... friction=...>``) are refused when any is
  non-zero (``joint_dynamics="refuse"``, the default): MuJoCo would model them and Pinocchio and the
  compiled engine would not. ``joint_dynamics="ignore"`` removes every ``<dynamics>`` element, so
  that every engine ignores them alike.

Angles in [rad], lengths in [m].
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from dynshape.errors import InvalidInputError, ModelError

__all__ = ["CONTINUOUS_RANGE", "JOINT_DYNAMICS", "MOVING_JOINTS", "EffectiveUrdf", "effective_urdf"]

#: What :func:`effective_urdf` may do with URDF joint damping and friction.
JOINT_DYNAMICS = ("refuse", "ignore")
#: URDF joint types with one coordinate.
MOVING_JOINTS = ("revolute", "continuous", "prismatic")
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
        ``'refuse'`` or ``'ignore'`` (see the module's notes).
    ignored
        Joints whose non-zero damping [N m s/rad] and friction [N m] were removed, by name:
        ``(damping, friction)`` (empty unless ``joint_dynamics='ignore'``).
    """

    text: str
    locked: dict[str, float] = field(default_factory=dict)
    continuous: tuple[str, ...] = ()
    joint_dynamics: str = "refuse"
    ignored: dict[str, tuple[float, float]] = field(default_factory=dict)


def _floats(text: str | None, count: int, default: float = 0.0) -> list[float] | None:
    if text is None:
        return [default] * count
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        return None
    return values if len(values) == count else None


def _check_links(root: ET.Element, path: Path) -> None:
    """Each link's mass and inertia make physical sense (raises ModelError)."""
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        mass = _floats(None if mass_el is None else mass_el.get("value"), 1)
        if mass is None or not np.isfinite(mass[0]) or mass[0] < 0:
            shown = None if mass_el is None else mass_el.get("value")
            raise ModelError(
                f"URDF '{path}': link '{name}' has mass {shown!r}; a mass must be a number >= 0 kg")
        if mass[0] == 0:  # a massless marker link (a tool frame); the joints' bodies are checked later
            continue
        el = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        vals = [_floats(None if el is None else el.get(k), 1) for k in keys]
        if any(v is None or not np.isfinite(v[0]) for v in vals):
            raise ModelError(f"URDF '{path}': link '{name}' has a non-numeric or non-finite inertia entry")
        ixx, ixy, ixz, iyy, iyz, izz = (v[0] for v in vals)  # type: ignore[index]
        eig = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        tol = 1e-9 * max(float(np.sum(np.abs(eig))), 1e-300)
        if eig[0] <= 0:
            raise ModelError(f"URDF '{path}': link '{name}' has an inertia that is not positive definite "
                             f"(principal moments {np.round(eig, 9).tolist()} kg m^2)")
        if eig[2] > eig[0] + eig[1] + tol:
            raise ModelError(f"URDF '{path}': link '{name}' has principal moments "
                             f"{np.round(eig, 9).tolist()} kg m^2 that break the triangle inequality "
                             "(each at most the sum of the others)")


def _axis(joint: ET.Element, path: Path) -> np.ndarray:
    """The joint's unit axis (URDF default x)."""
    axis_el = joint.find("axis")
    axis = _floats(axis_el.get("xyz"), 3, 0.0) if axis_el is not None else [1.0, 0.0, 0.0]
    if axis is None or not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0:
        shown = axis_el.get("xyz") if axis_el is not None else None
        raise ModelError(f"URDF '{path}': joint '{joint.get('name', '?')}' has axis {shown!r}; "
                         "an axis must be a non-zero vector of 3 numbers")
    return np.asarray(axis, dtype=float) / np.linalg.norm(axis)


def _range(joint: ET.Element) -> tuple[float, float]:
    """The joint's position range [rad] or [m] (±inf for a continuous joint), after the checks."""
    if joint.get("type") == "continuous":
        return -math.inf, math.inf
    limit = joint.find("limit")
    lo = _floats(None if limit is None else limit.get("lower"), 1)
    hi = _floats(None if limit is None else limit.get("upper"), 1)
    return (lo[0] if lo else 0.0), (hi[0] if hi else 0.0)


def _check_joints(joints: dict[str, ET.Element], path: Path) -> None:
    """Each moving joint's axis, effort and range make sense (raises ModelError)."""
    for name, joint in joints.items():
        kind = joint.get("type", "")
        if kind not in MOVING_JOINTS:
            continue
        _axis(joint, path)
        limit = joint.find("limit")
        if limit is None:
            if kind == "continuous":  # revolute and prismatic ones the parser refuses itself
                raise ModelError(f"URDF '{path}': continuous joint '{name}' has no <limit effort=... "
                                 "velocity=...>; the planner needs its torque limit (add one)")
            continue
        lo, hi, effort = (_floats(limit.get(k), 1) for k in ("lower", "upper", "effort"))
        if effort is None or not np.isfinite(effort[0]) or effort[0] <= 0:
            raise ModelError(f"URDF '{path}': joint '{name}' has effort {limit.get('effort')!r}; "
                             "the effort (torque) limit must be a number > 0")
        if kind != "continuous":
            bad = lo is None or hi is None or not (np.isfinite([lo[0], hi[0]]).all() and lo[0] < hi[0])
            if bad:
                raise ModelError(f"URDF '{path}': joint '{name}' has limits lower={limit.get('lower')!r}, "
                                 f"upper={limit.get('upper')!r}; they must be numbers with lower < upper")


def _unit(joint: ET.Element) -> str:
    return "m" if joint.get("type") == "prismatic" else "rad"


def _shown_range(joint: ET.Element) -> str:
    lo, hi = _range(joint)
    return "any value (continuous)" if math.isinf(lo) else f"[{lo:g}, {hi:g}] {_unit(joint)}"


def _lock_values(joints: dict[str, ET.Element], lock: Mapping[str, float] | None) -> dict[str, float]:
    """The user's lock values, checked against the joints they name."""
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
                                    f"{_shown_range(joint)}, got {value!r}") from None
        _check_in_range(joint, name, v, "`lock` value")
        out[name] = v
    return out


def _check_in_range(joint: ET.Element, name: str, v: float, what: str) -> None:
    lo, hi = _range(joint)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InvalidInputError(f"{what} of joint '{name}' must be a finite number in "
                                f"{_shown_range(joint)}, got {v!r}")


def _mimic(joint: ET.Element) -> tuple[str, float, float] | None:
    """(leader, multiplier, offset) of a mimic joint, else None."""
    el = joint.find("mimic")
    if el is None:
        return None
    mult, off = _floats(el.get("multiplier"), 1, 1.0), _floats(el.get("offset"), 1, 0.0)
    if mult is None or off is None:
        raise ModelError(f"joint '{joint.get('name')}' has a malformed <mimic> (multiplier, offset)")
    return el.get("joint", "?"), mult[0], off[0]


def _resolve_mimics(joints: dict[str, ET.Element], locked: dict[str, float], path: Path) -> dict[str, float]:
    """Lock every mimic joint of a locked joint; refuse a mimic joint whose leader moves."""
    out = dict(locked)
    mimics = {n: m for n, j in joints.items() if j.get("type") in MOVING_JOINTS and (m := _mimic(j))}
    changed = True
    while changed:  # a mimic of a mimic follows once its leader is locked
        changed = False
        for name, (leader, mult, off) in mimics.items():
            if leader in out and name not in locked and name not in out:
                value = mult * out[leader] + off
                _check_in_range(joints[name], name, value, f"the value {mult:g} * {out[leader]:g} + {off:g} "
                                f"that it mimics of '{leader}' (locked)")
                out[name] = value
                changed = True
    for name, (leader, mult, off) in mimics.items():
        if leader not in out:
            hint = (f"lock={{'{leader}': VALUE}} (CLI: --lock {leader}=VALUE), VALUE in "
                    f"{_shown_range(joints[leader])}" if leader in joints else "remove the <mimic>")
            raise ModelError(
                f"URDF '{path}': joint '{name}' mimics joint '{leader}' (q = {mult:g} q_{leader} + {off:g}); "
                f"mimic joints are not supported (no engine here models the coupling): lock it with its "
                f"leader, {hint}")
        if name in locked:  # the user gave the follower's value too: it must agree with the coupling
            expect = mult * out[leader] + off
            if abs(locked[name] - expect) > 1e-9 * max(1.0, abs(expect)):
                raise InvalidInputError(f"`lock` value {locked[name]:g} of joint '{name}' disagrees with "
                                        f"its mimic of '{leader}': {mult:g} * {out[leader]:g} + {off:g} = "
                                        f"{expect:g} (leave it out, it follows its leader)")
    return {n: out[n] for n in joints if n in out}  # file order


def _origin(joint: ET.Element, path: Path) -> tuple[np.ndarray, np.ndarray]:
    el = joint.find("origin")
    xyz = _floats(None if el is None else el.get("xyz"), 3)
    rpy = _floats(None if el is None else el.get("rpy"), 3)
    if xyz is None or rpy is None or not np.all(np.isfinite(xyz + rpy)):
        raise ModelError(f"URDF '{path}': joint '{joint.get('name')}' has a malformed <origin>")
    return np.asarray(xyz, float), np.asarray(pin.rpy.rpyToMatrix(*rpy), float)


def _lock_joint(joint: ET.Element, value: float, path: Path) -> None:
    """Turn ``joint`` into a fixed joint at ``value``: origin * motion(value)."""
    xyz, rot = _origin(joint, path)
    axis = _axis(joint, path)
    if joint.get("type") == "prismatic":
        xyz = xyz + rot @ (axis * value)
    else:
        rot = rot @ np.asarray(pin.AngleAxis(value, axis).matrix(), float)
    rpy = np.asarray(pin.rpy.matrixToRpy(rot), float)
    for tag in (*_DROPPED_WHEN_LOCKED, "origin"):
        for child in joint.findall(tag):
            joint.remove(child)
    joint.set("type", "fixed")
    joint.insert(0, ET.Element("origin", xyz=" ".join(repr(float(x)) for x in xyz),
                               rpy=" ".join(repr(float(x)) for x in rpy)))


def _joint_dynamics(joints: dict[str, ET.Element], locked: dict[str, float], mode: str,
                    path: Path) -> dict[str, tuple[float, float]]:
    """Non-zero (damping, friction) of the moving joints; refused or removed as ``mode`` says."""
    found: dict[str, tuple[float, float]] = {}
    for name, joint in joints.items():
        if joint.get("type") not in MOVING_JOINTS or name in locked:
            continue
        for el in joint.findall("dynamics"):
            vals = [_floats(el.get(k), 1) for k in ("damping", "friction")]
            if any(v is None or not np.isfinite(v[0]) or v[0] < 0 for v in vals):
                raise ModelError(f"URDF '{path}': joint '{name}' has <dynamics damping="
                                 f"{el.get('damping')!r} friction={el.get('friction')!r}>; they must be "
                                 "numbers >= 0")
            d, f = (v[0] for v in vals)  # type: ignore[index]
            if d or f:
                found[name] = (d, f)
    if found and mode == "refuse":
        listed = ", ".join(f"{n} (damping {d:g}, friction {f:g})" for n, (d, f) in found.items())
        raise ModelError(
            f"URDF '{path}' gives joint damping [N m s/rad] or friction [N m]: {listed}. MuJoCo would "
            "model them and Pinocchio and the compiled engine would not, so they are refused: pass "
            "joint_dynamics='ignore' (CLI: --joint-dynamics ignore) to drop them in every engine alike, "
            "or remove them from the URDF")
    if mode == "ignore":
        for joint in joints.values():
            for el in joint.findall("dynamics"):
                joint.remove(el)
    return found if mode == "ignore" else {}


def effective_urdf(
    path: str | Path, *, text: str | None = None, lock: Mapping[str, float] | None = None,
    joint_dynamics: str = "refuse",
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
        ``'refuse'`` (default: a URDF with non-zero joint damping or friction is a
        :class:`~dynshape.errors.ModelError`) or ``'ignore'`` (remove them, for every engine).

    Raises
    ------
    ModelError
        A malformed or physically meaningless URDF, a mimic joint whose leader moves, refused
        joint dynamics.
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
    _check_links(root, path)
    joints = {j.get("name", "?"): j for j in root.findall("joint")}  # not the transmissions' <joint>
    _check_joints(joints, path)
    locked = _resolve_mimics(joints, _lock_values(joints, lock), path)
    ignored = _joint_dynamics(joints, locked, joint_dynamics, path)
    for name, value in locked.items():
        _lock_joint(joints[name], value, path)
    continuous = []
    for name, joint in joints.items():
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            assert limit is not None  # _check_joints
            limit.set("lower", repr(-CONTINUOUS_RANGE))
            limit.set("upper", repr(CONTINUOUS_RANGE))
            continuous.append(name)
    return EffectiveUrdf(
        text=ET.tostring(root, encoding="unicode"), locked=locked, continuous=tuple(continuous),
        joint_dynamics=joint_dynamics, ignored=ignored,
    )
