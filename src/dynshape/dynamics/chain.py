"""A serial chain as compiled kernels read it: joint kinds, axes, placements, inertias, tip.

:func:`chain_parameters` reads an :class:`~dynshape.model.Arm`'s Pinocchio model once into plain
arrays (:class:`ChainParameters`), which the fast simulator (:mod:`dynshape.simulation.numba_engine`) and the
planar closed forms (:mod:`dynshape.dynamics.planar`) both build on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import ModelError
from dynshape.model import Arm

__all__ = ["JOINT_DYNAMICS_ROWS", "PLANAR_ROWS", "ChainParameters", "chain_parameters"]

Array = NDArray[np.float64]
_TOL = 1e-12
#: Rows of the planar table, the one parameter layout of a planar chain (n columns, one per joint):
#: 0 placement angle theta_i [rad]; 1-2 the link vector to the next joint (x, y) [m] in the joint
#: frame (zero for the last joint); 3-4 the centre of mass (x, y) [m] in the joint frame; 5 mass
#: [kg]; 6 the constant part of the composite inertia K_i = I_zz + m |c|^2 + M_{i+1} |l|^2
#: [kg m^2]; 7 the composite mass of the joints after i, M_{i+1} [kg]; 8-9 the first joint's origin
#: (x, y) [m] in the world (column 0 only); 10 I_zz about the centre of mass [kg m^2]; then the
#: joint dynamics (:data:`JOINT_DYNAMICS_ROWS`): 11 armature [kg m^2], 12 viscous friction b
#: [N m s/rad], 13 Coulomb friction f [N m], 14 its velocity scale v_s [rad/s]
#: (:mod:`dynshape.dynamics.friction`).
PLANAR_ROWS = 15
#: The first of the planar table's four joint-dynamics rows (armature, b, f, v_s).
JOINT_DYNAMICS_ROWS = 11


@dataclass(frozen=True)
class ChainParameters:
    """A serial chain as the kernels read it (n joints, joint i's parent is joint i - 1).

    Attributes
    ----------
    kind
        (n,) 0 = revolute, 1 = prismatic.
    rotation, translation
        Joint placement in the parent joint's frame (world for joint 0): (n, 3, 3), (n, 3) [m].
    axis
        Joint axis (n, 3), unit, in the joint's frame.
    mass, com, inertia
        Body mass (n,) [kg], centre of mass (n, 3) [m] in the joint frame, inertia about the centre
        of mass (n, 3, 3) [kg m^2] in the joint frame.
    gravity
        (3,) [m/s^2] in the world frame.
    tip
        (4,): the task frame's parent joint index, then its origin (3,) [m] in that joint's frame.
    planar
        Whether the closed-form planar path applies.
    drive
        (n, 4) the joint dynamics, one row per joint: armature [kg m^2] (reflected rotor inertia, on
        M's diagonal), viscous friction b [N m s/rad], Coulomb friction f [N m] and its velocity
        scale v_s [rad/s] (:mod:`dynshape.dynamics.friction`). Zero rows (v_s aside) for an arm
        without them, which every kernel then computes bit for bit as without the columns.
        Joint axis first: a per-trial plant (a model-error ensemble) adds its trial axis last.
    """

    kind: NDArray[np.int64]
    rotation: Array
    translation: Array
    axis: Array
    mass: Array
    com: Array
    inertia: Array
    gravity: Array
    tip: Array
    planar: bool
    drive: Array

    @property
    def has_drive(self) -> bool:
        """Whether any joint has armature or friction."""
        return bool(np.any(self.drive[:, :3] != 0.0))

    def lanes(self) -> tuple:
        """The chain tuple of the lane kernels (:func:`~dynshape.dynamics.chain_lanes.fd_core`):
        (kind, rotation, translation, axis, mass, com, inertia, drive), contiguous."""
        return (self.kind, self.rotation, self.translation, np.ascontiguousarray(self.axis), self.mass,
                self.com, self.inertia, np.ascontiguousarray(self.drive))

    def planar_table(self) -> Array:
        """The planar table (:data:`PLANAR_ROWS`, n) that every planar kernel reads."""
        n = self.mass.size
        P = np.zeros((PLANAR_ROWS, n))
        P[0] = np.arctan2(self.rotation[:, 1, 0], self.rotation[:, 0, 0])
        P[1:3, :-1] = self.translation[1:, :2].T
        P[3:5] = self.com[:, :2].T
        P[5] = self.mass
        after = np.concatenate([np.cumsum(self.mass[::-1])[::-1][1:], [0.0]])
        P[6] = self.inertia[:, 2, 2] + self.mass * np.sum(self.com[:, :2] ** 2, axis=1)
        P[6] += after * np.sum(P[1:3] ** 2, axis=0)
        P[7] = after
        P[8:10, 0] = self.translation[0, :2]
        P[10] = self.inertia[:, 2, 2]
        P[JOINT_DYNAMICS_ROWS:JOINT_DYNAMICS_ROWS + 4] = self.drive.T
        return P

    def planar_tip(self) -> Array:
        """(4,): tip joint, tip (x, y) in its frame, and the constant world z of the task point."""
        tj = int(self.tip[0])
        return np.array([tj, self.tip[1], self.tip[2], self.translation[: tj + 1, 2].sum() + self.tip[3]])


def chain_parameters(arm: Arm) -> ChainParameters:
    """Read the serial chain of ``arm``'s Pinocchio model for the kernels."""
    model = arm.model
    n = arm.n
    if any(model.parents[j] != j - 1 for j in range(1, model.njoints)):
        raise ModelError(f"the fast engine needs a serial chain; parents are {list(model.parents)}")
    kind = np.zeros(n, dtype=np.int64)
    axis = np.zeros((n, 3))
    q0 = np.zeros(model.nq)
    for i in range(n):
        joint = model.joints[i + 1]
        jdata = joint.createData()
        joint.calc(jdata, q0)
        s = np.asarray(jdata.S, dtype=float).reshape(6, -1)[:, 0]  # (linear, angular)
        lin, ang = s[:3], s[3:]
        if np.linalg.norm(lin) < _TOL and abs(np.linalg.norm(ang) - 1) < 1e-9:
            kind[i], axis[i] = 0, ang
        elif np.linalg.norm(ang) < _TOL and abs(np.linalg.norm(lin) - 1) < 1e-9:
            kind[i], axis[i] = 1, lin
        else:
            raise ModelError(
                f"joint '{model.names[i + 1]}' ({joint.shortname()}) is neither revolute nor prismatic"
            )
    rot = np.array([np.asarray(model.jointPlacements[j].rotation) for j in range(1, n + 1)])
    trans = np.array([np.asarray(model.jointPlacements[j].translation) for j in range(1, n + 1)])
    mass = np.array([model.inertias[j].mass for j in range(1, n + 1)], dtype=float)
    com = np.array([np.asarray(model.inertias[j].lever) for j in range(1, n + 1)])
    inertia = np.array([np.asarray(model.inertias[j].inertia) for j in range(1, n + 1)])
    frame = model.frames[model.getFrameId(arm.tip_frame)]
    if frame.parentJoint < 1:
        raise ModelError(f"the task frame '{arm.tip_frame}' does not move with any joint")
    tip = np.concatenate([[frame.parentJoint - 1], np.asarray(frame.placement.translation, dtype=float)])
    planar = bool(
        np.all(kind == 0)
        and np.allclose(axis, [0.0, 0.0, 1.0], atol=_TOL)
        and np.allclose(rot[:, 2, :], [0.0, 0.0, 1.0], atol=_TOL)
        and np.allclose(rot[:, :2, 2], 0.0, atol=_TOL)
    )
    return ChainParameters(
        kind=kind, rotation=np.ascontiguousarray(rot), translation=np.ascontiguousarray(trans),
        axis=axis, mass=mass, com=np.ascontiguousarray(com), inertia=np.ascontiguousarray(inertia),
        gravity=arm.gravity, tip=tip, planar=planar, drive=joint_drive(arm),
    )


def joint_drive(arm: Arm) -> Array:
    """The (n, 4) joint-dynamics rows of ``arm`` (armature, b, f, v_s): see :class:`ChainParameters`."""
    vs = np.full(arm.n, arm.friction_velocity_scale, dtype=float)
    return np.ascontiguousarray(np.stack([arm.joint_armature, arm.joint_damping, arm.joint_friction, vs],
                                         axis=1))
