"""The numbers of a URDF's links and joints: masses, inertias, axes, ranges and effort limits.

Each check adds what is wrong to a :class:`~dynshape.urdf.problems.UrdfProblems` and writes a
placeholder in its place (a unit mass, axis or range), so that the checks after it (the Pinocchio
model's: the chain, the task frame) still see a model and can report their own problems in the
same run. The placeholders never reach an arm: a URDF with problems raises.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from dynshape.urdf.problems import UrdfProblems

__all__ = ["FRAME_MASS", "MAX_EFFORT", "MAX_INERTIA", "MAX_LENGTH", "MAX_MASS", "MAX_VELOCITY",
           "MOVING_JOINTS", "check_joints", "check_links", "check_origins", "check_tree", "joint_axis",
           "joint_range", "shown_range"]

#: URDF joint types with one coordinate.
MOVING_JOINTS = ("revolute", "continuous", "prismatic")
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

# The sanity bounds of docs/guide/errors.md "URDF numbers" (issue 26): far beyond any arm built (the
# heaviest industrial arms have links of a few hundred kg and joint torques of tens of kN m), well
# inside what the engines compute with (a number near 1e308 overflows the first product).
#: Largest mass of one link [kg] (ten tonnes).
MAX_MASS = 1e4
#: Largest entry of a link's inertia tensor [kg m^2].
MAX_INERTIA = 1e4
#: Largest effort (torque or force) limit of a joint [N m] or [N].
MAX_EFFORT = 1e6
#: Largest velocity limit of a joint [rad/s] or [m/s].
MAX_VELOCITY = 1e4
#: Largest |coordinate| of a joint's or an inertial's origin [m].
MAX_LENGTH = 1e3
#: A link of at most this mass [kg] whose inertia is zero (or absent) is a frame, a point mass in
#: effect (exported URDFs put 1e-9 kg on a tool frame): accepted, as a massless link is.
FRAME_MASS = 1e-3


def floats(text: str | None, count: int, default: float = 0.0) -> list[float] | None:
    """``count`` numbers from an attribute's text (``default`` each when there is none), else None."""
    if text is None:
        return [default] * count
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        return None
    return values if len(values) == count else None


def _unit_inertia(inertial: ET.Element) -> None:
    for el in inertial.findall("inertia"):
        inertial.remove(el)
    inertial.append(ET.Element("inertia", dict(zip(_INERTIA, ("1", "0", "0", "1", "0", "1")))))


def check_links(root: ET.Element, problems: UrdfProblems) -> None:
    """Each link's mass and inertia make physical sense."""
    fix = "correct its <inertial> in the URDF"
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        mass = floats(None if mass_el is None else mass_el.get("value"), 1)
        if mass is None or not np.isfinite(mass[0]) or not 0 <= mass[0] <= MAX_MASS:
            assert mass_el is not None  # no <mass> is mass 0
            problems.add(f"link '{name}' mass", f"link '{name}' has mass {mass_el.get('value')!r}; a mass "
                         f"must be a number from 0 to {MAX_MASS:g} kg: {fix}")
            mass_el.set("value", "1")
            _unit_inertia(inertial)
            continue
        if mass[0] == 0:  # a massless marker link (a tool frame); the joints' bodies are checked later
            continue
        el = inertial.find("inertia")
        vals = [floats(None if el is None else el.get(k), 1) for k in _INERTIA]
        if any(v is None or not np.isfinite(v[0]) or abs(v[0]) > MAX_INERTIA for v in vals):
            problems.add(f"link '{name}' inertia", f"link '{name}' has a non-numeric, non-finite or huge "
                         f"inertia entry (each must be a number within ±{MAX_INERTIA:g} kg m^2): {fix}")
            _unit_inertia(inertial)
            continue
        ixx, ixy, ixz, iyy, iyz, izz = (v[0] for v in vals)  # type: ignore[index]
        if mass[0] <= FRAME_MASS and not any((ixx, ixy, ixz, iyy, iyz, izz)):
            continue  # a near-massless frame with zero inertia (a point mass): SO-101's gripper_frame_link
        eig = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        tol = 1e-9 * max(float(np.sum(np.abs(eig))), 1e-300)
        moments = np.round(eig, 9).tolist()
        if eig[0] <= 0:
            problems.add(f"link '{name}' inertia", f"link '{name}' has an inertia that is not positive "
                         f"definite (principal moments {moments} kg m^2): {fix}")
            _unit_inertia(inertial)
        elif eig[2] > eig[0] + eig[1] + tol:
            problems.add(f"link '{name}' inertia", f"link '{name}' has principal moments {moments} kg m^2 "
                         f"that break the triangle inequality (each at most the sum of the others): {fix}")
            _unit_inertia(inertial)


def joint_axis(joint: ET.Element) -> np.ndarray | None:
    """The joint's unit axis (URDF default x), or None if it is not a non-zero vector of 3 numbers."""
    axis_el = joint.find("axis")
    axis = floats(axis_el.get("xyz"), 3, 0.0) if axis_el is not None else [1.0, 0.0, 0.0]
    if axis is None or not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0:
        return None
    return np.asarray(axis, dtype=float) / np.linalg.norm(axis)


def joint_range(joint: ET.Element) -> tuple[float, float]:
    """The joint's position range [rad] or [m] (±inf for a continuous joint), after the checks."""
    if joint.get("type") == "continuous":
        return -math.inf, math.inf
    limit = joint.find("limit")
    lo = floats(None if limit is None else limit.get("lower"), 1)
    hi = floats(None if limit is None else limit.get("upper"), 1)
    return (lo[0] if lo else 0.0), (hi[0] if hi else 0.0)


def shown_range(joint: ET.Element) -> str:
    """The joint's range as text, with its unit: ``'[0, 0.04] m'``, ``'any value (continuous)'``."""
    lo, hi = joint_range(joint)
    unit = "m" if joint.get("type") == "prismatic" else "rad"
    return "any value (continuous)" if math.isinf(lo) else f"[{lo:g}, {hi:g}] {unit}"


def check_tree(joints: dict[str, ET.Element], problems: UrdfProblems) -> bool:
    """Whether the joints make a tree, as a URDF must (a closed chain or a loop can crash the model's
    parser): each link is the child of one joint at most, and no chain of parents comes back to a
    link. Each breach is added to ``problems``."""
    parents: dict[str, list[tuple[str, str]]] = {}
    tree = True
    for name, joint in joints.items():
        child, parent = joint.find("child"), joint.find("parent")
        if child is None or parent is None or child.get("link") is None or parent.get("link") is None:
            continue  # the parser names a joint without a parent or a child itself
        parents.setdefault(str(child.get("link")), []).append((name, str(parent.get("link"))))
    for link, owners in parents.items():
        if len(owners) > 1:
            names = ", ".join(f"'{n}'" for n, _ in owners)
            problems.add(f"link '{link}' parents", f"link '{link}' is the child of {len(owners)} joints "
                         f"({names}); in a URDF each link hangs from one joint (a closed chain cannot be "
                         "modelled): remove all but one of them from the URDF")
            tree = False
    up = {link: owners[0][1] for link, owners in parents.items()}
    for start in up:
        seen, link = [start], up[start]
        while link in up and link not in seen:
            seen.append(link)
            link = up[link]
        if link in seen:
            loop = " -> ".join([*seen[seen.index(link):], link])
            problems.add("a loop of joints", f"the joints form a loop ({loop}): a URDF is a tree with one "
                         "root link; remove the joint that closes the loop from the URDF")
            return False
    return tree


def check_joints(joints: dict[str, ET.Element], problems: UrdfProblems) -> set[str]:
    """Each moving joint's axis, effort and range make sense; returns the joints whose range is not
    usable (a lock on them is not checked against it)."""
    bad_range = set()
    for name, joint in joints.items():
        kind = joint.get("type", "")
        if kind not in MOVING_JOINTS:
            continue
        if joint_axis(joint) is None:
            axis_el = joint.find("axis")
            assert axis_el is not None  # no <axis> is x
            problems.add(f"joint '{name}' axis", f"joint '{name}' has axis {axis_el.get('xyz')!r}; an axis "
                         "must be a non-zero vector of 3 numbers: correct its <axis xyz=...> in the URDF")
            axis_el.set("xyz", "1 0 0")
        limit = joint.find("limit")
        if limit is None:
            what = "its torque limit" if kind == "continuous" else "its range and torque limit"
            problems.add(f"joint '{name}' limit", f"{kind} joint '{name}' has no <limit "
                         f"{'' if kind == 'continuous' else 'lower=... upper=... '}effort=... velocity=...>; "
                         f"the planner needs {what} (add one to the URDF)")
            joint.append(ET.Element("limit", lower="-1", upper="1", effort="1", velocity="1"))
            bad_range.add(name)
            continue
        lo, hi, effort = (floats(limit.get(k), 1) for k in ("lower", "upper", "effort"))
        unit = "N" if kind == "prismatic" else "N m"
        if effort is None or not np.isfinite(effort[0]) or not 0 < effort[0] <= MAX_EFFORT:
            problems.add(f"joint '{name}' effort", f"joint '{name}' has effort {limit.get('effort')!r}; the "
                         f"effort (torque) limit must be a number > 0 and at most {MAX_EFFORT:g} {unit}: "
                         "correct its <limit effort=...> in the URDF")
            limit.set("effort", "1")
        if limit.get("velocity") is not None:
            velocity = floats(limit.get("velocity"), 1)
            if velocity is None or not np.isfinite(velocity[0]) or not 0 < velocity[0] <= MAX_VELOCITY:
                speed = "m/s" if kind == "prismatic" else "rad/s"
                problems.add(f"joint '{name}' velocity", f"joint '{name}' has velocity "
                             f"{limit.get('velocity')!r}; the velocity limit must be a number > 0 and at "
                             f"most {MAX_VELOCITY:g} {speed}: correct its <limit velocity=...> in the URDF")
                limit.set("velocity", "1")
        if kind != "continuous":
            if lo is None or hi is None or not (np.isfinite([lo[0], hi[0]]).all() and lo[0] < hi[0]
                                                and max(abs(lo[0]), abs(hi[0])) <= MAX_LENGTH):
                problems.add(f"joint '{name}' limits", f"joint '{name}' has limits lower="
                             f"{limit.get('lower')!r}, upper={limit.get('upper')!r}; they must be numbers "
                             f"with lower < upper, each within ±{MAX_LENGTH:g}: correct its <limit lower=... "
                             "upper=...> in the URDF")
                limit.set("lower", "-1")
                limit.set("upper", "1")
                bad_range.add(name)
    return bad_range


def check_origins(root: ET.Element, problems: UrdfProblems) -> None:
    """Every ``<origin>`` of a joint or an inertial holds finite numbers, each coordinate within
    ±:data:`MAX_LENGTH` m (a malformed one is a problem; the placeholder is the identity)."""
    for kind, owner_tag in (("joint", "joint"), ("link", "link")):
        for owner in root.findall(owner_tag):
            els = owner.findall("origin") if kind == "joint" else [
                o for inertial in owner.findall("inertial") for o in inertial.findall("origin")]
            for el in els:
                xyz, rpy = floats(el.get("xyz"), 3), floats(el.get("rpy"), 3)
                if (xyz is not None and rpy is not None and np.all(np.isfinite(xyz + rpy))
                        and max(abs(v) for v in xyz) <= MAX_LENGTH and max(abs(v) for v in rpy) <= 1e3):
                    continue
                where = "" if kind == "joint" else "'s <inertial>"
                problems.add(f"{kind} '{owner.get('name', '?')}' origin",
                             f"{kind} '{owner.get('name', '?')}'{where} has <origin xyz={el.get('xyz')!r} "
                             f"rpy={el.get('rpy')!r}>; they must be 3 finite numbers each, xyz within "
                             f"±{MAX_LENGTH:g} m and rpy within ±1000 rad: correct it in the URDF")
                el.set("xyz", "0 0 0")
                el.set("rpy", "0 0 0")
