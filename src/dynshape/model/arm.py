"""The :class:`Arm`: one serial arm loaded from a URDF through Pinocchio, and its :class:`ArmSpec`.

An :class:`Arm` is a thin, well-named layer over a ``pinocchio.Model`` (what the robot is) and one
``pinocchio.Data`` (scratch space for one evaluation). Because it caches that ``Data``, an ``Arm`` is
**not thread-safe**: give each thread its own copy with :meth:`Arm.clone`.

Units are SI throughout: angles in [rad], lengths in [m], torques in [N m].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError
from dynshape.model.checks import (
    MAX_ABS_Q,
    MAX_GRAVITY,
    checked_drive,
    checked_gravity,
    checked_model,
    checked_q,
    checked_q_batch,
    checked_task_axes,
    read_urdf,
)
from dynshape.model.friction import FRICTION_VELOCITY_SCALE, joint_friction_torque
from dynshape.model.inertia import LinkParameters, diagonal_maxima, link_parameters
from dynshape.validation import as_array, as_vector

__all__ = ["FRICTION_VELOCITY_SCALE", "MAX_ABS_Q", "MAX_GRAVITY", "Arm", "ArmSpec"]

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class ArmSpec:
    """What an :class:`Arm` is built from, as plain values (a plan file records it).

    Attributes
    ----------
    urdf_text
        The robot description as given (before locks and rewriting).
    name
        The file it came from (for messages).
    tip_frame, task_axes, lock, joint_dynamics
        As for :class:`Arm`; ``lock`` as given (joint name -> value in [rad] or [m]).
    gravity
        Gravity in the world frame (3,) in [m/s^2].
    drive
        The joint dynamics given explicitly (:meth:`Arm.with_joint_dynamics`), as
        ``(damping, friction, armature)``, each a tuple of n values or ``None`` (kept from the URDF,
        armature 0); ``None`` for none given.
    """

    urdf_text: str
    name: str
    tip_frame: str
    task_axes: tuple[int, ...]
    gravity: tuple[float, ...]
    lock: dict[str, float]
    joint_dynamics: str
    drive: tuple[tuple[float, ...] | None, tuple[float, ...] | None, tuple[float, ...] | None] | None = None

    def build(self) -> Arm:
        """The arm again, from these values."""
        arm = Arm.from_text(self.urdf_text, self.tip_frame, name=self.name, task_axes=self.task_axes,
                            gravity=self.gravity, lock=self.lock, joint_dynamics=self.joint_dynamics)
        if self.drive is None:
            return arm
        damping, friction, armature = self.drive
        return arm.with_joint_dynamics(damping=damping, friction=friction, armature=armature)


class Arm:
    """A serial arm of revolute or prismatic joints, with a task point and task coordinates.

    Parameters
    ----------
    urdf_path
        The robot description.
    tip_frame
        Name of the frame whose origin is the task point (e.g. the bat centre).
    task_axes
        Which world coordinates of the task point count as the task: ``(0, 1)`` for planar x, y,
        ``(0, 1, 2)`` for a 3-D task. One to three distinct axes out of 0, 1, 2.
    gravity
        Gravity vector in the world frame in [m/s^2]. Default: 9.81 along -z.
    lock
        Joints held fixed, by URDF joint name, at a value in [rad] (revolute, continuous) or [m]
        (prismatic) within the joint's limits: grippers, fingers, a joint the task does not need.
        A joint that mimics (``<mimic>``) a locked joint is locked with it. Default: none.
    joint_dynamics
        What to do with URDF joint damping and friction (``<dynamics damping friction>``):
        ``'model'`` (default: every engine models them, as :attr:`joint_damping` and
        :attr:`joint_friction`), ``'refuse'`` (a :class:`~dynshape.errors.ModelError` if any is
        non-zero, naming the joints) or ``'ignore'`` (dropped in every engine alike, MuJoCo included).
        Armature (reflected rotor inertia) is not in URDF: give it with :meth:`with_joint_dynamics`,
        which also replaces the damping and friction (``docs/design.md §8``).

    Notes
    -----
    The arm is built from its *effective URDF* (:attr:`urdf_text`, :func:`dynshape.urdf.effective_urdf`):
    locked joints are fixed joints there, continuous joints revolute ones with the range ±inf
    (:attr:`continuous`), and mimic joints must be locked. The MuJoCo plant builds from the same
    text, so the engines see the same joints. A URDF that cannot be used raises one
    :class:`~dynshape.errors.ModelError` listing all its problems, each with the flag that fixes it.

    Methods take one configuration ``q`` (n,) in [rad]; the ``*_batch`` helpers take a batch
    (K, n), batch axis first. The instance caches one ``pinocchio.Data`` and is not thread-safe;
    use :meth:`clone` to give each thread its own.
    """

    def __init__(self, urdf_path: str | Path, tip_frame: str, *, task_axes: Sequence[int] = (0, 1, 2),
                 gravity: ArrayLike = (0.0, 0.0, -9.81), lock: Mapping[str, float] | None = None,
                 joint_dynamics: str = "model") -> None:
        path = Path(urdf_path)
        source = read_urdf(path)
        self._build(path, source, tip_frame, task_axes=task_axes, gravity=gravity, lock=lock,
                    joint_dynamics=joint_dynamics)

    @classmethod
    def from_text(cls, urdf_text: str, tip_frame: str, *, name: str = "<urdf text>",
                  task_axes: Sequence[int] = (0, 1, 2), gravity: ArrayLike = (0.0, 0.0, -9.81),
                  lock: Mapping[str, float] | None = None, joint_dynamics: str = "model") -> Arm:
        """The arm of a robot description given as text (``name`` stands for its file in messages
        and in :attr:`urdf_path`); the other parameters as for :class:`Arm`."""
        if not isinstance(urdf_text, str):
            raise InvalidInputError(f"`urdf_text` must be a string, got {type(urdf_text).__name__}")
        arm = object.__new__(cls)
        arm._build(Path(name), urdf_text, tip_frame, task_axes=task_axes, gravity=gravity, lock=lock,
                   joint_dynamics=joint_dynamics)
        return arm

    def _build(self, path: Path, source: str, tip_frame: str, *, task_axes: Sequence[int],
               gravity: ArrayLike, lock: Mapping[str, float] | None, joint_dynamics: str) -> None:
        axes, g = checked_task_axes(task_axes), checked_gravity(gravity)
        model, urdf, fid = checked_model(path, source, tip_frame, task_axes=axes, lock=lock,
                                         joint_dynamics=joint_dynamics)
        continuous = tuple(name in urdf.continuous for name in model.names[1:])
        model.gravity.linear = g
        self._source = source
        self._lock_given = {str(k): float(v) for k, v in (lock or {}).items()}
        self._urdf_path = path
        self._urdf = urdf
        self._continuous = continuous
        self._tip = tip_frame
        self._axes = axes
        self._model = model
        self._data = model.createData()
        self._fid = fid
        self._drive_given: tuple | None = None
        names = model.names[1:]
        self._set_drive(np.array([urdf.dynamics.get(j, (0.0, 0.0))[0] for j in names], dtype=float),
                        np.array([urdf.dynamics.get(j, (0.0, 0.0))[1] for j in names], dtype=float),
                        np.zeros(len(names)))

    def _set_drive(self, damping: Vector, friction: Vector, armature: Vector) -> None:
        """Set the joint dynamics (on this arm's own model: Pinocchio's crba, rnea and aba read its
        armature; the damping and friction fields are recorded there too, which they do not read)."""
        self._damping, self._friction, self._armature = damping, friction, armature
        for arr in (damping, friction, armature):
            arr.setflags(write=False)
        self._model.damping = damping.copy()
        self._model.friction = friction.copy()
        self._model.armature = armature.copy()
        self._has_friction = bool(np.any(damping != 0.0) or np.any(friction != 0.0))

    def with_joint_dynamics(self, *, damping: ArrayLike | None = None, friction: ArrayLike | None = None,
                            armature: ArrayLike | None = None) -> Arm:
        """A new :class:`Arm`, the same but for its joint dynamics (``docs/design.md §8``).

        Parameters
        ----------
        damping
            Viscous friction b (n,) [N m s/rad], >= 0; ``None`` keeps this arm's.
        friction
            Coulomb friction level f (n,) [N m], >= 0 (the smooth law of
            :mod:`dynshape.dynamics.friction`); ``None`` keeps this arm's.
        armature
            Reflected rotor inertia (n,) [kg m^2], >= 0, added to M's diagonal; ``None`` keeps
            this arm's.

        Returns
        -------
        Arm
            The new arm; this one is left as it is.

        Notes
        -----
        Plan with one arm and simulate or predict with another to study a model mismatch: the
        engines and the prediction read the arm they are given.
        """
        values = checked_drive({"damping": damping, "friction": friction, "armature": armature},
                               (self._damping, self._friction, self._armature), self.joint_names)
        other = object.__new__(Arm)
        other.__dict__.update(self.__dict__)
        other._model = self._model.copy()
        other._data = other._model.createData()
        other._set_drive(*values)
        other._drive_given = tuple(tuple(float(x) for x in v) for v in values)
        return other

    def clone(self) -> Arm:
        """A new :class:`Arm` on the same model with its own scratch data (one per thread)."""
        other = object.__new__(Arm)
        other.__dict__.update(self.__dict__)
        other._data = self._model.createData()
        return other

    @property
    def model(self) -> pin.Model:
        """The underlying ``pinocchio.Model`` (read it, do not modify it)."""
        return self._model

    @property
    def urdf_path(self) -> Path:
        """The URDF this arm was loaded from."""
        return self._urdf_path

    @property
    def spec(self) -> ArmSpec:
        """What this arm was built from: its URDF text as given and its construction parameters
        (:meth:`ArmSpec.build` builds the same arm again; a plan file records it)."""
        return ArmSpec(urdf_text=self._source, name=str(self._urdf_path), tip_frame=self._tip,
                       task_axes=self._axes, gravity=tuple(float(v) for v in self._model.gravity.linear),
                       lock=dict(self._lock_given), joint_dynamics=self._urdf.joint_dynamics,
                       drive=self._drive_given)

    @property
    def urdf_text(self) -> str:
        """The effective URDF every engine builds from (locks applied, continuous joints revolute
        with the placeholder range ``±dynshape.urdf.CONTINUOUS_RANGE``; see :mod:`dynshape.urdf`)."""
        return self._urdf.text

    @property
    def locked(self) -> Mapping[str, float]:
        """Locked joints by URDF name with their values in [rad] or [m] (read-only; mimic joints of
        locked joints included)."""
        return MappingProxyType(self._urdf.locked)

    @property
    def continuous(self) -> tuple[bool, ...]:
        """Per joint (n,), in the order of q: whether it is continuous (unbounded, limits ±inf)."""
        return self._continuous

    @property
    def joint_dynamics(self) -> str:
        """``'model'``, ``'refuse'`` or ``'ignore'``: what was done with URDF joint damping and friction."""
        return self._urdf.joint_dynamics

    @property
    def joint_damping(self) -> Vector:
        """Viscous joint friction b (n,) [N m s/rad] (read-only): the friction torque is
        -b q' - f tanh(q'/v_s) (:mod:`dynshape.dynamics.friction`)."""
        return self._damping

    @property
    def joint_friction(self) -> Vector:
        """Coulomb joint friction level f (n,) [N m] (read-only)."""
        return self._friction

    @property
    def joint_armature(self) -> Vector:
        """Armature (n,) [kg m^2] (read-only): reflected rotor inertia, on M's diagonal."""
        return self._armature

    @property
    def friction_velocity_scale(self) -> float:
        """v_s [rad/s] of the smooth Coulomb friction (:data:`FRICTION_VELOCITY_SCALE`)."""
        return FRICTION_VELOCITY_SCALE

    @property
    def has_joint_dynamics(self) -> bool:
        """Whether any joint has friction or armature."""
        return self._has_friction or bool(np.any(self._armature != 0.0))

    def friction_torque(self, qd: ArrayLike) -> Vector:
        """The friction torque -b q' - f tanh(q'/v_s) (n,) or (K, n) [N m] at joint rates ``qd``."""
        return joint_friction_torque(qd, self._damping, self._friction)

    @property
    def ignored_joint_dynamics(self) -> Mapping[str, tuple[float, float]]:
        """Non-zero ``(damping [N m s/rad], friction [N m])`` by joint that every engine ignores
        (empty unless ``joint_dynamics='ignore'``)."""
        return MappingProxyType(self._urdf.ignored)

    @property
    def tip_frame(self) -> str:
        """Name of the task frame."""
        return self._tip

    @property
    def task_axes(self) -> tuple[int, ...]:
        """World axes of the task coordinates, e.g. ``(0, 1)`` for planar x, y."""
        return self._axes

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self._model.nv)

    @property
    def m(self) -> int:
        """Number of task coordinates."""
        return len(self._axes)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable joints in the order of q."""
        return tuple(self._model.names[1:])

    @property
    def gravity(self) -> Vector:
        """Gravity vector (3,) in the world frame in [m/s^2]."""
        return np.array(self._model.gravity.linear, dtype=float)

    @property
    def has_gravity(self) -> bool:
        """Whether gravity is non-zero."""
        return bool(np.any(self.gravity != 0.0))

    @property
    def lower_limits(self) -> Vector:
        """Lower joint limits (n,) in [rad] (or [m] for prismatic joints); -inf for continuous joints."""
        return np.array(self._model.lowerPositionLimit, dtype=float)

    @property
    def upper_limits(self) -> Vector:
        """Upper joint limits (n,) in [rad] (or [m] for prismatic joints); +inf for continuous joints."""
        return np.array(self._model.upperPositionLimit, dtype=float)

    @property
    def torque_limits(self) -> Vector:
        """Torque limits (n,) in [N m] (URDF ``effort``)."""
        return np.array(self._model.effortLimit, dtype=float)

    @property
    def velocity_limits(self) -> Vector:
        """Joint velocity limits (n,) in [rad/s] (URDF ``velocity``)."""
        return np.array(self._model.velocityLimit, dtype=float)

    def link_parameters(self) -> tuple[LinkParameters, ...]:
        """The inertial parameters of each moving body, in joint order."""
        return link_parameters(self._model)

    def __repr__(self) -> str:
        extra = f", lock={dict(self.locked)}" if self.locked else ""
        if self.joint_dynamics != "model":
            extra += f", joint_dynamics='{self.joint_dynamics}'"
        if self._drive_given is not None:
            extra += ", with_joint_dynamics(...)"
        return (f"Arm('{self._urdf_path.name}', tip='{self._tip}', n={self.n}, "
                f"task_axes={self._axes}, gravity={self.gravity.tolist()}{extra})")

    # -- validation -------------------------------------------------------------------------
    def check_q(self, q: ArrayLike, name: str = "q") -> Vector:
        """Return ``q`` as a finite (n,) float64 vector, or raise naming what is wrong."""
        return checked_q(q, self.joint_names, name)

    def check_q_batch(self, q: ArrayLike, name: str = "q") -> Matrix:
        """Return ``q`` as a finite (K, n) float64 array, or raise naming what is wrong."""
        return checked_q_batch(q, self.n, name)

    @property
    def range_middle(self) -> Vector:
        """The middle of every joint range (n,) [rad or m]; 0 for an unbounded (continuous) joint."""
        lo, hi = self.lower_limits, self.upper_limits
        bounded = np.isfinite(lo) & np.isfinite(hi)
        return np.where(bounded, (np.where(bounded, lo, 0.0) + np.where(bounded, hi, 0.0)) / 2, 0.0)

    def within_limits(self, q: ArrayLike, *, tol: float = 1e-9) -> bool:
        """Whether the configuration (n,) or every row of a batch (K, n) is inside the joint limits."""
        qa = np.asarray(q, dtype=float)
        return bool(np.all(qa >= self.lower_limits - tol) and np.all(qa <= self.upper_limits + tol))

    # -- kinematics -------------------------------------------------------------------------
    def position(self, q: ArrayLike) -> Vector:
        """Task-point position (m,) in [m] at configuration ``q`` (n,)."""
        qv = self.check_q(q)
        pin.framesForwardKinematics(self._model, self._data, qv)
        return np.array(self._data.oMf[self._fid].translation[list(self._axes)], dtype=float)

    def position_3d(self, q: ArrayLike) -> Vector:
        """Full 3-D task-point position (3,) in [m]."""
        qv = self.check_q(q)
        pin.framesForwardKinematics(self._model, self._data, qv)
        return np.array(self._data.oMf[self._fid].translation, dtype=float)

    def rotation(self, q: ArrayLike) -> Matrix:
        """Orientation (3, 3) of the task frame in the world frame."""
        qv = self.check_q(q)
        pin.framesForwardKinematics(self._model, self._data, qv)
        return np.array(self._data.oMf[self._fid].rotation, dtype=float)

    def joint_origins(self, q: ArrayLike) -> Matrix:
        """World positions (n + 1, 3) [m] of every joint origin, then the task point."""
        qv = self.check_q(q)
        pin.framesForwardKinematics(self._model, self._data, qv)
        joints = [np.asarray(self._data.oMi[j].translation) for j in range(1, self._model.njoints)]
        joints.append(np.asarray(self._data.oMf[self._fid].translation))
        return np.array(joints, dtype=float)

    def joint_positions(self, q: ArrayLike) -> Matrix:
        """Task coordinates (n + 1, m) [m] of every joint origin, then the task point (to draw the arm)."""
        return self.joint_origins(q)[:, list(self._axes)]

    def reach(self) -> tuple[Vector, float]:
        """(base (m,) [m], radius [m]): the first joint's task coordinates and an upper bound on the
        reach (the sum of the distances between successive joint origins and the task point)."""
        pts = self.joint_origins(np.zeros(self.n))
        return pts[0, list(self._axes)], float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))

    def jacobian(self, q: ArrayLike) -> Matrix:
        """Task Jacobian J = dp/dq (m, n) in [m/rad]: task velocity is ``J @ qd``."""
        qv = self.check_q(q)
        jac = pin.computeFrameJacobian(self._model, self._data, qv, self._fid, _LWA)
        return np.array(jac[list(self._axes), :], dtype=float)

    def task_velocity(self, q: ArrayLike, qd: ArrayLike) -> Vector:
        """Task-point velocity (m,) in [m/s]."""
        return self.jacobian(q) @ as_vector("qd", qd, self.n)

    # -- dynamics ---------------------------------------------------------------------------
    def mass_matrix(self, q: ArrayLike) -> Matrix:
        """Joint-space inertia matrix M(q) (n, n) in [kg m^2], symmetric positive definite."""
        qv = self.check_q(q)
        mm = np.array(pin.crba(self._model, self._data, qv), dtype=float)
        return np.triu(mm) + np.triu(mm, 1).T  # Pinocchio fills the upper triangle

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> Vector:
        """Centrifugal and Coriolis torques h(q, qd) (n,) in [N m] (gravity excluded)."""
        qv, qdv = self.check_q(q), as_vector("qd", qd, self.n)
        nle = np.array(pin.nonLinearEffects(self._model, self._data, qv, qdv), dtype=float)
        return nle - self.gravity_torque(qv)

    def gravity_torque(self, q: ArrayLike) -> Vector:
        """Gravity torques g(q) (n,) in [N m] (the term on the left of M qdd + h + g = tau)."""
        qv = self.check_q(q)
        return np.array(pin.computeGeneralizedGravity(self._model, self._data, qv), dtype=float)

    def gravity_derivative(self, q: ArrayLike) -> Matrix:
        """G = dg/dq (n, n) in [N m/rad]."""
        qv = self.check_q(q)
        return np.array(pin.computeGeneralizedGravityDerivatives(self._model, self._data, qv), dtype=float)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> Vector:
        """Torque tau = M qdd + h + g - tau_f(qd) (n,) in [N m] that produces acceleration ``qdd`` (M with
        the armature, tau_f the joint friction)."""
        qv, qdv = self.check_q(q), as_vector("qd", qd, self.n)
        qddv = as_vector("qdd", qdd, self.n)
        tau = np.array(pin.rnea(self._model, self._data, qv, qdv, qddv), dtype=float)
        return tau - self.friction_torque(qdv) if self._has_friction else tau

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> Vector:
        """Joint acceleration qdd (n,) in [rad/s^2] under torque ``tau`` (n,) in [N m], joint friction and
        armature included."""
        qv, qdv = self.check_q(q), as_vector("qd", qd, self.n)
        tv = as_vector("tau", tau, self.n)
        if self._has_friction:
            tv = tv + self.friction_torque(qdv)
        return np.array(pin.aba(self._model, self._data, qv, qdv, tv), dtype=float)

    # -- batches (batch axis first) ---------------------------------------------------------
    def position_batch(self, q: ArrayLike) -> Matrix:
        """Task-point positions (K, m) in [m] for configurations (K, n)."""
        qs = self.check_q_batch(q)
        return np.array([self.position(row) for row in qs]).reshape(len(qs), self.m)

    def jacobian_batch(self, q: ArrayLike) -> NDArray[np.float64]:
        """Task Jacobians (K, m, n) for configurations (K, n)."""
        qs = self.check_q_batch(q)
        return np.array([self.jacobian(row) for row in qs]).reshape(len(qs), self.m, self.n)

    def inverse_dynamics_batch(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> Matrix:
        """Torques (K, n) in [N m] for states and accelerations given as (K, n) arrays each."""
        qs = self.check_q_batch(q)
        qds = as_array("qd", qd, shape=qs.shape)
        qdds = as_array("qdd", qdd, shape=qs.shape)
        return np.array([self.inverse_dynamics(a, b, c) for a, b, c in zip(qs, qds, qdds)]).reshape(qs.shape)

    def mass_matrix_diagonal_maxima(self, *, samples: int = 512, seed: int = 0) -> Vector:
        """Largest value of each diagonal element of M(q) over the joint range (n,) in [kg m^2].

        A seeded sample of the joint box, then a bounded local refinement from the best sample
        of each element. The result depends on the model only; it is computed once per model text,
        ``samples`` and ``seed`` (the planner's settings ask for it on every plan).
        """
        key = self.urdf_text + ("" if not np.any(self._armature) else repr(self._armature.tolist()))
        return diagonal_maxima(key, self.mass_matrix, self.lower_limits, self.upper_limits,
                               samples=samples, seed=seed)
