"""The simulated plant: a MuJoCo model built from the same URDF as an :class:`~dynshape.model.Arm`.

The plant reads the arm's effective URDF (:attr:`~dynshape.model.Arm.urdf_text`: locked joints fixed,
no ``<dynamics>`` elements), never the file, so MuJoCo and Pinocchio see the same joints. Continuous
joints are unlimited; the others keep MuJoCo's limit constraints from the URDF's ``lower``/``upper``
(the compiled engine has none and flags the trials that cross a limit instead,
:attr:`~dynshape.simulation.base.Rollout.limit_crossed`).

MuJoCo's URDF import creates no actuators and knows nothing of the task frame, so the model is
completed through ``MjSpec``: visual and collision geometry are stripped (dynamics need none, and
``package://`` mesh URIs cannot be resolved), a motor (torque, gear 1) is added per joint, the task
point becomes the site ``task_point``, gravity is set as the arm has it, and the timestep and
integrator are chosen (RK4 at 1 ms by default).

Actuators, in this order: ``motor_<joint>`` (torque, gear 1, unlimited) for every joint, then,
only when ``brake_damping`` is given, ``brake_<joint>``: a switchable damper per joint whose force
is ``-kv * qd * ctrl`` with ``ctrl`` in [0, 1] (0 = off, 1 = on), clamped at the joint's torque
limit. The simulator writes the damping of the brake it applies into its own copy of the model
(see :mod:`dynshape.simulation.base`).

The joints' own actuator-torque clamp (which MuJoCo's URDF import sets from ``effort``) is lifted:
the motors apply exactly the torque commanded (nominal plus noise).

Sensors: ``task_position`` (the site's world position, 3 values, [m]) and ``torque_<joint>``
(the actuators' total torque on each joint, [N m]). MuJoCo evaluates sensors at the start of a
step, so they report the torque applied during that step.

Joint friction and armature are the arm's (:attr:`~dynshape.model.Arm.joint_damping`,
:attr:`~dynshape.model.Arm.joint_friction`, :attr:`~dynshape.model.Arm.joint_armature`;
``docs/design.md §8``): the armature is MuJoCo's joint ``armature`` (added to M's diagonal, as
Pinocchio and the compiled engine add it) and the viscous friction MuJoCo's joint ``damping`` (a
passive force, explicit in every RK4 stage). MuJoCo's ``frictionloss`` is a constraint, an exact dry
friction the other engines do not model, so the smooth Coulomb term -f tanh(q'/v_s) of
:mod:`dynshape.dynamics.friction` is applied instead by a passive-force callback
(``mjcb_passive``, which MuJoCo calls in every RK4 stage at that stage's velocity): the same force,
exactly, in each stage. The callback is MuJoCo's one global hook, so it is set only while a plant with
Coulomb friction rolls out (:func:`coulomb_friction`), and it acts only on the models registered
with :func:`register_coulomb`; Python in every stage makes such a plant several times slower.

The model's joints are the arm's, first and in order; a scene may add bodies after them (a ball
on a free joint), so the arm's joints are looked up by name and address, never by count.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import weakref
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from dynshape.dynamics.friction import joint_friction_torque
from dynshape.errors import InvalidInputError, ModelError, SimulationError
from dynshape.model import Arm
from dynshape.validation import as_positive, as_vector

__all__ = [
    "INTEGRATORS",
    "TASK_SENSOR",
    "TASK_SITE",
    "brake_name",
    "build_model",
    "build_spec",
    "coulomb_friction",
    "motor_name",
    "register_coulomb",
    "route_mujoco_warnings",
    "torque_sensor_name",
]

#: Name of the site at the task point.
TASK_SITE = "task_point"
#: Name of the sensor that reads the task point's world position (3 values, [m]).
TASK_SENSOR = "task_position"
#: Integrators by name.
INTEGRATORS = {
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _urdf_without_geometry(text: str, path: Path) -> str:
    try:
        root = ET.fromstring(text)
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


_log = logging.getLogger("dynshape.simulation")


def _mujoco_warning(message: str) -> None:
    _log.warning("MuJoCo: %s", str(message).strip())


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to the ``dynshape.simulation`` logger instead of its default, which
    prints them and appends them to ``MUJOCO_LOG.TXT`` in the working folder.

    Called where a plant is built (not at import); it leaves a handler someone else set in place.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_mujoco_warning)


def motor_name(joint: str) -> str:
    """Name of the torque motor on ``joint``."""
    return f"motor_{joint}"


def brake_name(joint: str) -> str:
    """Name of the switchable braking damper on ``joint``."""
    return f"brake_{joint}"


def torque_sensor_name(joint: str) -> str:
    """Name of the sensor of the actuators' total torque on ``joint``."""
    return f"torque_{joint}"


def build_spec(arm: Arm, *, brake_damping: ArrayLike | None = None) -> mujoco.MjSpec:
    """An ``MjSpec`` of the arm: no geometry, a motor and a brake per joint, the site ``task_point``.

    Parameters
    ----------
    arm
        The robot; gravity is the arm's, the joints are the arm's, in the same order.
    brake_damping
        Damping ``kv`` (n,) [N m s/rad] of the switchable brake dampers; default ``None``: no
        brake actuators (then ``ctrl`` holds the n motor torques only).

    Callers may add bodies (a bat, a ball) before compiling.
    """
    route_mujoco_warnings()
    kv = None if brake_damping is None else as_vector("brake_damping", brake_damping, arm.n)
    if kv is not None and np.any(kv < 0):
        raise InvalidInputError(f"`brake_damping` must be >= 0, got {kv.tolist()}")
    try:
        spec = mujoco.MjSpec.from_string(_urdf_without_geometry(arm.urdf_text, arm.urdf_path))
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
    for name, continuous in zip(arm.joint_names, arm.continuous):
        if spec.joint(name) is None:
            raise ModelError(f"MuJoCo model of '{arm.urdf_path}' lacks joint '{name}'")
        if continuous:  # the effective URDF's placeholder range: unlimited, as the Arm has it
            spec.joint(name).limited = mujoco.mjtLimited.mjLIMITED_FALSE
        # MuJoCo's URDF import clamps each joint's total actuator torque at the URDF effort. The
        # nominal torque is planned within the limits and the noise is a disturbance, not a
        # motor command, so the plant applies their sum unclamped; only the brake saturates.
        spec.joint(name).actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    for name, damping, armature in zip(arm.joint_names, arm.joint_damping, arm.joint_armature):
        joint = spec.joint(name)  # the arm's joint dynamics (the effective URDF carries none)
        joint.damping = [float(damping), 0.0, 0.0]
        joint.armature = float(armature)
        joint.frictionloss = 0.0
    for name in arm.joint_names:
        act = spec.add_actuator(name=motor_name(name), target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.gear[0] = 1.0
        act.ctrllimited = 0
    for name, damping, limit in zip(arm.joint_names, () if kv is None else kv, arm.torque_limits):
        brake = spec.add_actuator(name=brake_name(name), target=name)
        brake.trntype = mujoco.mjtTrn.mjTRN_JOINT
        brake.set_to_damper(kv=float(damping))
        brake.gear[0] = 1.0
        brake.ctrllimited = 1
        brake.ctrlrange = [0.0, 1.0]
        if np.isfinite(limit) and limit > 0:
            brake.forcelimited = 1
            brake.forcerange = [-float(limit), float(limit)]
    spec.add_sensor(
        name=TASK_SENSOR,
        type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=TASK_SITE,
    )
    for name in arm.joint_names:
        spec.add_sensor(
            name=torque_sensor_name(name),
            type=mujoco.mjtSensor.mjSENS_JOINTACTFRC,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=name,
        )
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
    # The arm's joints come first (qpos/qvel [0, n)); a scene may add free bodies after them.
    if names[: arm.n] != arm.joint_names or any(mj.jnt_dofadr[i] != i for i in range(arm.n)):
        raise ModelError(f"MuJoCo's joints {names} do not start with the arm's {arm.joint_names}")
    return mj


# -- the smooth Coulomb friction, applied in every RK4 stage ------------------------------------------
#: Registered models by address: (the arm's dof addresses, Coulomb levels f [N m], v_s [rad/s]).
_COULOMB: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
_LOCK = threading.Lock()
_ACTIVE = [0]  # rollouts under way that need the callback


def _passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """MuJoCo's passive-force callback: the smooth Coulomb term on the registered models' arm joints."""
    entry = _COULOMB.get(m._address)
    if entry is not None:
        adr, level, scale = entry
        d.qfrc_passive[adr] += joint_friction_torque(d.qvel[adr], 0.0, level, scale)


def register_coulomb(model: mujoco.MjModel, arm: Arm, friction: ArrayLike | None = None) -> bool:
    """Make :func:`coulomb_friction` apply ``arm``'s smooth Coulomb friction to ``model`` (a plant of
    ``arm``, or a copy of one: each copy is registered on its own). Returns whether the arm has any
    (nothing is registered otherwise). The entry goes when ``model`` does. ``friction``: the Coulomb
    levels (n,) [N m] of this model when they are not the arm's (a trial's own plant under a model
    error, docs/design.md §8)."""
    level = np.array(arm.joint_friction if friction is None else friction, dtype=float)
    if not np.any(level):
        return False
    adr = np.array([model.jnt_dofadr[model.joint(name).id] for name in arm.joint_names], dtype=np.int64)
    key = model._address
    with _LOCK:
        _COULOMB[key] = (adr, level, float(arm.friction_velocity_scale))
    weakref.finalize(model, _COULOMB.pop, key, None)
    return True


@contextlib.contextmanager
def coulomb_friction() -> Iterator[None]:
    """Set MuJoCo's passive-force callback for the duration (nested and concurrent uses share it): the
    registered models (:func:`register_coulomb`) then get their smooth Coulomb friction in every stage.

    Raises
    ------
    SimulationError
        Another passive-force callback is set (MuJoCo has one, process-wide).
    """
    with _LOCK:
        current = mujoco.get_mjcb_passive()
        if _ACTIVE[0] == 0:
            if current is not None and current is not _passive:
                raise SimulationError("MuJoCo's passive-force callback (mjcb_passive) is already set by "
                                      "someone else; the plant needs it for the joints' Coulomb friction")
            mujoco.set_mjcb_passive(_passive)
        _ACTIVE[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _ACTIVE[0] -= 1
            if _ACTIVE[0] == 0:
                mujoco.set_mjcb_passive(None)
