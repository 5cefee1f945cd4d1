"""The simulated plant: a MuJoCo model built from the same URDF as an :class:`~dynshape.model.Arm`.

MuJoCo's URDF import creates no actuators and knows nothing of the task frame, so the model is
completed through ``MjSpec``: visual and collision geometry are stripped (dynamics need none, and
``package://`` mesh URIs cannot be resolved), a motor (torque, gear 1) is added per joint, the task
point becomes the site ``task_point``, gravity is set as the arm has it, and the timestep and
integrator are chosen (RK4 at 1 ms by default).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from dynshape.errors import InvalidInputError, ModelError
from dynshape.model import Arm
from dynshape.validation import as_positive

__all__ = ["INTEGRATORS", "TASK_SITE", "build_model", "build_spec"]

#: Name of the site at the task point.
TASK_SITE = "task_point"
#: Integrators by name.
INTEGRATORS = {
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _urdf_without_geometry(path: Path) -> str:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"malformed URDF '{path}': {exc}") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for child in link.findall(tag):
                link.remove(child)
    for ext in root.findall("mujoco"):
        root.remove(ext)
    ET.SubElement(ET.SubElement(root, "mujoco"), "compiler", fusestatic="false", discardvisual="true")
    return ET.tostring(root, encoding="unicode")


def build_spec(arm: Arm) -> mujoco.MjSpec:
    """An ``MjSpec`` of the arm: no geometry, a motor per joint, the site ``task_point``.

    Gravity is the arm's; the joints are the arm's, in the same order. Callers may add bodies
    (a bat, a ball) before compiling.
    """
    try:
        spec = mujoco.MjSpec.from_string(_urdf_without_geometry(arm.urdf_path))
    except ValueError as exc:
        raise ModelError(f"MuJoCo cannot load '{arm.urdf_path}': {exc}") from None
    spec.option.gravity = arm.gravity
    model = arm.model
    frame = model.frames[model.getFrameId(arm.tip_frame)]
    parent_joint = model.names[frame.parentJoint] if frame.parentJoint > 0 else None
    if parent_joint is None:
        body = spec.worldbody
    else:
        joint = spec.joint(parent_joint)
        if joint is None:
            raise ModelError(f"MuJoCo model of '{arm.urdf_path}' lacks joint '{parent_joint}'")
        body = joint.parent
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(frame.placement.rotation, dtype=float).ravel())
    body.add_site(name=TASK_SITE, pos=np.asarray(frame.placement.translation), quat=quat)
    for name in arm.joint_names:
        if spec.joint(name) is None:
            raise ModelError(f"MuJoCo model of '{arm.urdf_path}' lacks joint '{name}'")
        act = spec.add_actuator(name=f"motor_{name}", target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.gear[0] = 1.0
        act.ctrllimited = 0
    return spec


def build_model(
    arm: Arm, *, timestep: float = 1e-3, integrator: str = "rk4", spec: mujoco.MjSpec | None = None
) -> mujoco.MjModel:
    """Compile the plant: ``spec`` (default :func:`build_spec`) at ``timestep`` [s] with ``integrator``.

    ``integrator`` is one of ``'rk4'`` (default), ``'euler'``, ``'implicitfast'``.
    """
    dt = as_positive("timestep", timestep)
    if integrator not in INTEGRATORS:
        raise InvalidInputError(
            f"unknown integrator '{integrator}'; choose one of {', '.join(INTEGRATORS)}"
        )
    spec = build_spec(arm) if spec is None else spec
    spec.option.timestep = dt
    spec.option.integrator = INTEGRATORS[integrator]
    mj = spec.compile()
    names = tuple(mj.joint(i).name for i in range(mj.njnt))
    if mj.nv != arm.n or names != arm.joint_names:
        raise ModelError(
            f"MuJoCo's joints {names} do not match the arm's {arm.joint_names}"
        )
    return mj
