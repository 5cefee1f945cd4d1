"""The arm a plan was planned for: :class:`PlannedArm` (what a plan and its file record), and
:func:`plan_arm`, the arm to use with a plan (the recorded one, or a given one checked against it).

An arm is recorded by what it was built from (:attr:`dynshape.model.Arm.spec`) and the effective
URDF every engine built from (:attr:`dynshape.model.Arm.urdf_text`); two arms are the same arm
for a plan when their effective URDF text, tip frame, task axes, locks and gravity agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dynshape.errors import InvalidInputError, ModelError
from dynshape.model import Arm, ArmSpec

__all__ = ["PlannedArm", "arm_arrays", "plan_arm"]


@dataclass(frozen=True)
class PlannedArm:
    """The arm a plan was planned for, as a plan file records it.

    Attributes
    ----------
    spec
        What the arm was built from (:attr:`dynshape.model.Arm.spec`: the URDF text as given,
        tip, task axes, gravity, locks, joint dynamics).
    urdf_text
        The effective URDF every engine built from (:attr:`dynshape.model.Arm.urdf_text`).
    """

    spec: ArmSpec
    urdf_text: str

    def __post_init__(self) -> None:
        if not isinstance(self.spec, ArmSpec):
            raise InvalidInputError(f"`spec` must be an ArmSpec, got {type(self.spec).__name__}")
        if not isinstance(self.urdf_text, str) or not self.urdf_text:
            raise InvalidInputError("`urdf_text` must be the arm's effective URDF text")

    @classmethod
    def of(cls, arm: Arm) -> PlannedArm:
        """The record of ``arm``."""
        return cls(spec=arm.spec, urdf_text=arm.urdf_text)

    def build(self) -> Arm:
        """The recorded arm, built again from its description; its effective URDF must be the one
        recorded (else :class:`~dynshape.errors.InvalidInputError`: the recorded description no
        longer builds the same arm, e.g. a file of another dynshape version)."""
        arm = self.spec.build()
        if arm.urdf_text != self.urdf_text:
            raise InvalidInputError(
                f"the arm recorded in the plan ('{self.spec.name}') no longer builds to the effective "
                "URDF the plan was made with (a file from another dynshape version, or edited?)")
        return arm

    def differences(self, arm: Arm) -> list[str]:
        """What makes ``arm`` another arm than the recorded one, one phrase each (empty: the same
        arm): the effective URDF text, the tip frame, the task axes, the locks, the gravity."""
        out = []
        if arm.urdf_text != self.urdf_text:
            out.append(f"its effective URDF text ('{arm.urdf_path}' after locks) is not the recorded one "
                       f"('{self.spec.name}')")
        if arm.tip_frame != self.spec.tip_frame:
            out.append(f"its tip frame is '{arm.tip_frame}', recorded '{self.spec.tip_frame}'")
        if tuple(arm.task_axes) != tuple(self.spec.task_axes):
            out.append(f"its task axes are {_axes(arm.task_axes)}, recorded {_axes(self.spec.task_axes)}")
        given = dict(arm.spec.lock)
        if given != dict(self.spec.lock):
            out.append(f"its locks are {given or 'none'}, recorded {dict(self.spec.lock) or 'none'}")
        gravity = tuple(float(g) for g in arm.gravity)
        if gravity != tuple(self.spec.gravity):
            out.append(f"its gravity is {list(gravity)} m/s^2, recorded {list(self.spec.gravity)} m/s^2")
        if not out:  # the same text and joints: the joint dynamics (not in the text) may still differ
            out.extend(_drive_differences(arm, self.spec))
        return out


def _drive_differences(arm: Arm, spec: ArmSpec) -> list[str]:
    """The joint dynamics of ``arm`` that differ from those ``spec`` builds, one phrase each."""
    try:
        recorded = spec.build()
    except (InvalidInputError, ModelError):
        return []
    out = []
    for what, unit in (("damping", "N m s/rad"), ("friction", "N m"), ("armature", "kg m^2")):
        mine, theirs = getattr(arm, f"joint_{what}"), getattr(recorded, f"joint_{what}")
        if mine.shape != theirs.shape or not np.array_equal(mine, theirs):
            out.append(f"its joint {what} is {mine.tolist()} {unit}, recorded {theirs.tolist()} {unit}")
    return out


def _axes(axes: tuple[int, ...]) -> str:
    return "".join("xyz"[a] for a in axes) or "none"


def plan_arm(plan: Any, arm: Arm | None = None, *, source: str = "the plan",
             allow_other_arm: bool = False, override: str = "allow_other_arm=True") -> Arm:
    """The arm to use with ``plan`` (a :class:`~dynshape.planning.result.HittingPlan`).

    Without ``arm``: the arm the plan records (:attr:`HittingPlan.arm`), built again. With
    ``arm``: that arm, once it is checked to be the recorded one (its effective URDF text, tip,
    task axes, locks and gravity); ``allow_other_arm`` accepts another arm with the plan's joints.
    ``source`` names the plan in messages (e.g. its file), ``override`` how the caller's user
    overrides a mismatch (e.g. a command-line flag).

    Raises
    ------
    InvalidInputError
        No ``arm`` for a plan that records none (a file written before plans recorded their arm);
        an ``arm`` that is not the recorded one (naming what differs and ``override``); an arm
        whose joints are not the plan's.
    """
    record = getattr(plan, "arm", None)
    if arm is None:
        if record is None:
            raise InvalidInputError(f"{source} does not record the arm it was planned for (a file from "
                                    "before plans recorded it): give the arm (its URDF, tip, task axes, "
                                    "locks)")
        try:
            arm = record.build()
        except (InvalidInputError, ModelError) as exc:
            raise InvalidInputError(f"{source}: {exc}; give the arm it was planned for, with {override}") \
                from None
    elif not isinstance(arm, Arm):
        raise InvalidInputError(f"`arm` must be a dynshape.Arm or None, got {type(arm).__name__}")
    elif record is not None and not allow_other_arm:
        diff = record.differences(arm)
        if diff:
            raise InvalidInputError(
                f"{source} was planned for another arm: {'; '.join(diff)}. Give the arm it was planned "
                f"for (or none, to use the recorded one), or use this one anyway with {override}")
    if tuple(plan.joint_names) != arm.joint_names:
        raise InvalidInputError(f"{source} is a plan for joints {list(plan.joint_names)}; the arm has "
                                f"{list(arm.joint_names)}")
    return arm


def arm_arrays(arm: Any, n: int) -> dict[str, Any]:
    """The ``arm_*`` keys that record ``arm`` (a :class:`~dynshape.planning.arm_record.PlannedArm`,
    ``n`` joints) in a plan's or a trace's NPZ: the effective and the given URDF text, name, tip, task
    axes, gravity, locks, joint dynamics and, where given, the joint drive (damping, friction,
    armature; NaN rows where a part was not given)."""
    s = arm.spec
    out: dict[str, Any] = dict(
        arm_urdf_text=np.array(arm.urdf_text), arm_given_urdf_text=np.array(s.urdf_text),
        arm_name=np.array(s.name), arm_tip_frame=np.array(s.tip_frame),
        arm_task_axes=np.array(s.task_axes, dtype=np.int64),
        arm_gravity=np.array(s.gravity, dtype=np.float64),
        arm_lock_names=np.array(list(s.lock), dtype=str),
        arm_lock_values=np.array(list(s.lock.values()), dtype=np.float64),
        arm_joint_dynamics=np.array(s.joint_dynamics))
    if s.drive is not None:
        out["arm_joint_drive"] = np.array([np.full(n, np.nan) if row is None else row for row in s.drive],
                                          dtype=np.float64)
    return out
