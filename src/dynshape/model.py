"""The robot model: :class:`Arm`, one serial arm loaded from a URDF through Pinocchio.

An :class:`Arm` is a thin, well-named layer over a ``pinocchio.Model`` (what the robot is) and one
``pinocchio.Data`` (scratch space for one evaluation). Because it caches that ``Data``, an ``Arm`` is
**not thread-safe**: give each thread its own copy with :meth:`Arm.clone`.

Units are SI throughout: angles in [rad], lengths in [m], torques in [N m].
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError, ModelError, UnknownFrameError
from dynshape.validation import as_array, as_vector

__all__ = ["MAX_ABS_Q", "MAX_GRAVITY", "REFERENCE_TIP", "Arm", "LinkParameters", "reference_arm",
           "reference_urdf_path"]

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

#: Name of the reference arm's task frame (the bat centre, the tip of link 3).
REFERENCE_TIP = "tip"
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Largest gravity magnitude an :class:`Arm` accepts [m/s^2] (about 100 g).
MAX_GRAVITY = 1e3
#: Largest |q| a configuration may have [rad] (about 160 turns; beyond, angles lose their digits).
MAX_ABS_Q = 1e3


@dataclass(frozen=True)
class LinkParameters:
    """Inertial parameters of the body that one joint moves.

    Attributes: ``joint`` name, ``mass`` in [kg], ``com`` (3,) in [m] in the joint frame,
    ``inertia`` (3, 3) about the centre of mass in [kg m^2], and ``offset`` (3,) in [m], the
    joint's origin in its parent joint's frame (the previous link's length for a planar chain).
    """

    joint: str
    mass: float
    com: Vector
    inertia: Matrix
    offset: Vector


def reference_urdf_path() -> Path:
    """Path of the reference arm's URDF shipped inside the package (the paper's Fig. 2 arm)."""
    return Path(str(resources.files("dynshape") / "robots" / "reference_arm.urdf"))


def reference_arm(*, vertical: bool = False) -> Arm:
    """The paper's three-revolute-joint planar arm (DESIGN.md section 3) as an :class:`Arm`.

    It moves in the horizontal x-y plane, so it has no gravity, as in the paper. With
    ``vertical=True`` the same arm hangs in a vertical plane (gravity 9.81 m/s^2 along -y),
    which is useful to exercise the gravity terms of the analysis.
    """
    gravity = (0.0, -9.81, 0.0) if vertical else (0.0, 0.0, 0.0)
    return Arm(reference_urdf_path(), REFERENCE_TIP, task_axes=(0, 1), gravity=gravity)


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


def _floats(text: str | None, count: int, default: float = 0.0) -> list[float] | None:
    if text is None:
        return [default] * count
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        return None
    return values if len(values) == count else None


def _check_urdf_text(path: Path) -> None:
    """Physical sense of the URDF's numbers, link by link and joint by joint (raises ModelError)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ModelError(f"malformed URDF '{path}': {exc}") from None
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
    for joint in root.iter("joint"):
        name, kind = joint.get("name", "?"), joint.get("type", "")
        if kind not in ("revolute", "prismatic", "continuous"):
            continue
        axis_el = joint.find("axis")
        axis = _floats(None if axis_el is None else axis_el.get("xyz"), 3, 0.0) if axis_el is not None \
            else [1.0, 0.0, 0.0]
        if axis is None or not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0:
            shown = axis_el.get("xyz") if axis_el is not None else None
            raise ModelError(f"URDF '{path}': joint '{name}' has axis {shown!r}; "
                             "an axis must be a non-zero vector of 3 numbers")
        limit = joint.find("limit")
        if limit is None:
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


def _check_model(model: pin.Model, path: Path, tip_frame: str) -> None:
    """A serial chain of joints, each moving a body with mass, to a tip frame that the last one moves."""
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise ModelError(f"URDF '{path}' is not a serial chain: joint '{model.names[i]}' hangs from "
                             f"'{model.names[model.parents[i]]}', not from '{model.names[i - 1]}'")
        mass = float(model.inertias[i].mass)
        if not mass > 0:
            raise ModelError(f"URDF '{path}': joint '{model.names[i]}' moves no mass ({mass:g} kg)")
    matches = [f for f in model.frames if f.name == tip_frame]
    if len(matches) > 1:
        raise ModelError(f"URDF '{path}': {len(matches)} frames are called '{tip_frame}'; the task frame "
                         "must be unambiguous (rename one)")
    if matches:
        parent = matches[0].parentJoint
        if parent == 0:
            raise ModelError(f"task frame '{tip_frame}' in '{path}' is fixed to the world; no joint moves it")
        if parent != model.njoints - 1:
            raise ModelError(f"task frame '{tip_frame}' in '{path}' hangs on joint '{model.names[parent]}', "
                             f"not at the end of the chain ('{model.names[model.njoints - 1]}'); the joints "
                             "after it would not move it")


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

    Notes
    -----
    Methods take one configuration ``q`` (n,) in [rad]; the ``*_batch`` helpers take a batch
    (K, n), batch axis first. The instance caches one ``pinocchio.Data`` and is not thread-safe;
    use :meth:`clone` to give each thread its own.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        tip_frame: str,
        *,
        task_axes: Sequence[int] = (0, 1, 2),
        gravity: ArrayLike = (0.0, 0.0, -9.81),
    ) -> None:
        path = Path(urdf_path)
        if not path.is_file():
            raise ModelError(f"URDF file not found: '{path}' (give the path of an existing .urdf file)")
        _check_urdf_text(path)
        try:
            with _captured_stderr() as said:
                model = pin.buildModelFromUrdf(str(path))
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
                f"URDF '{path}' has joints with more than one coordinate (continuous or floating); "
                "only revolute and prismatic joints are supported"
            )
        _check_model(model, path, tip_frame)
        if not model.existFrame(tip_frame):
            frames = ", ".join(f.name for f in model.frames if f.name != "universe")
            raise UnknownFrameError(
                f"unknown task frame '{tip_frame}' in '{path}'; the frames are: {frames}"
            )
        axes = tuple(int(a) for a in task_axes)
        if not 1 <= len(axes) <= 3 or len(set(axes)) != len(axes) or any(a not in (0, 1, 2) for a in axes):
            raise InvalidInputError(
                f"`task_axes` must be 1 to 3 distinct axes from 0, 1, 2 (x, y, z), got {tuple(task_axes)}"
            )
        g = as_vector("gravity", gravity, 3)
        if np.max(np.abs(g)) > MAX_GRAVITY or np.linalg.norm(g) > MAX_GRAVITY:  # max first: no overflow
            raise InvalidInputError(
                f"`gravity` {g.tolist()} m/s^2 is too strong; its magnitude may be at most "
                f"{MAX_GRAVITY:g} m/s^2"
            )
        if model.nv < len(axes):
            raise ModelError(f"URDF '{path}' has {model.nv} joint(s); a task of {len(axes)} coordinates "
                             f"({''.join('xyz'[a] for a in axes)}) needs at least {len(axes)}")
        model.gravity.linear = g
        self._urdf_path = path
        self._tip = tip_frame
        self._axes = axes
        self._model = model
        self._data = model.createData()
        self._fid = model.getFrameId(tip_frame)

    # -- identity ---------------------------------------------------------------------------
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
        """Lower joint limits (n,) in [rad] (or [m] for prismatic joints)."""
        return np.array(self._model.lowerPositionLimit, dtype=float)

    @property
    def upper_limits(self) -> Vector:
        """Upper joint limits (n,) in [rad] (or [m] for prismatic joints)."""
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
        out = []
        for j in range(1, self._model.njoints):
            inertia = self._model.inertias[j]
            out.append(
                LinkParameters(
                    joint=self._model.names[j],
                    mass=float(inertia.mass),
                    com=np.array(inertia.lever, dtype=float),
                    inertia=np.array(inertia.inertia, dtype=float),
                    offset=np.array(self._model.jointPlacements[j].translation, dtype=float),
                )
            )
        return tuple(out)

    def __repr__(self) -> str:
        return (
            f"Arm('{self._urdf_path.name}', tip='{self._tip}', n={self.n}, "
            f"task_axes={self._axes}, gravity={self.gravity.tolist()})"
        )

    # -- validation -------------------------------------------------------------------------
    def check_q(self, q: ArrayLike, name: str = "q") -> Vector:
        """Return ``q`` as a finite (n,) float64 vector, or raise naming what is wrong."""
        size = np.size(q) if np.ndim(q) == 1 else None
        if size is not None and size != self.n:
            raise InvalidInputError(
                f"`{name}` needs {self.n} values, one per joint ({', '.join(self.joint_names)}), got {size}"
            )
        qv = as_vector(name, q, self.n)
        if np.any(np.abs(qv) > MAX_ABS_Q):
            raise InvalidInputError(f"`{name}` must have |q| <= {MAX_ABS_Q:g} per joint, got {qv.tolist()}")
        return qv

    def check_q_batch(self, q: ArrayLike, name: str = "q") -> Matrix:
        """Return ``q`` as a finite (K, n) float64 array, or raise naming what is wrong."""
        qb = as_array(name, q, shape=(None, self.n))
        if np.any(np.abs(qb) > MAX_ABS_Q):
            raise InvalidInputError(f"`{name}` must have |q| <= {MAX_ABS_Q:g} per joint")
        return qb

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
        return np.array(
            pin.computeGeneralizedGravityDerivatives(self._model, self._data, qv), dtype=float
        )

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> Vector:
        """Torque tau = M qdd + h + g (n,) in [N m] that produces acceleration ``qdd``."""
        qv, qdv = self.check_q(q), as_vector("qd", qd, self.n)
        qddv = as_vector("qdd", qdd, self.n)
        return np.array(pin.rnea(self._model, self._data, qv, qdv, qddv), dtype=float)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> Vector:
        """Joint acceleration qdd (n,) in [rad/s^2] under torque ``tau`` (n,) in [N m]."""
        qv, qdv = self.check_q(q), as_vector("qd", qd, self.n)
        tv = as_vector("tau", tau, self.n)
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
        return np.array(
            [self.inverse_dynamics(a, b, c) for a, b, c in zip(qs, qds, qdds)]
        ).reshape(qs.shape)

    def mass_matrix_diagonal_maxima(self, *, samples: int = 512, seed: int = 0) -> Vector:
        """Largest value of each diagonal element of M(q) over the joint range (n,) in [kg m^2].

        A seeded sample of the joint box, then a bounded local refinement from the best sample
        of each element.
        """
        from scipy.optimize import minimize

        lo = np.maximum(self.lower_limits, -np.pi)
        hi = np.minimum(self.upper_limits, np.pi)
        rng = np.random.default_rng(seed)
        qs = rng.uniform(lo, hi, size=(samples, self.n))
        qs = np.vstack([qs, np.clip(np.zeros(self.n), lo, hi)])
        diag = np.array([np.diag(self.mass_matrix(q)) for q in qs])
        out = np.empty(self.n)
        for i in range(self.n):
            start = qs[int(np.argmax(diag[:, i]))]
            res = minimize(
                lambda x, i=i: -self.mass_matrix(x)[i, i],
                start,
                bounds=list(zip(lo, hi)),
                method="L-BFGS-B",
            )
            out[i] = max(float(diag[:, i].max()), float(-res.fun))
        return out
