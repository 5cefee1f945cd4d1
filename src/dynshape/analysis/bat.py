"""The bat and the ball of the hitting experiment: their sizes, where the bat sits, how it turns.

The bat is a thin plate, ``bat_width`` wide (the paper's 24 mm) and ``bat_thickness`` thick, rigid
on the link that carries the task frame. Its front face passes through the task point, and at the
hitting configuration its face normal points along the desired hitting direction ``u_t``. The ball,
of diameter ``ball_diameter`` (the paper's 10 mm), has its centre at the target at the nominal hit
time ``hit_time`` and moves at the constant ``ball_velocity`` (zero by default: a ball at rest),
``ball(t) = target + ball_velocity (t - hit_time)`` (docs/design.md §8).
:class:`BatSize` holds the three sizes, checked once.

Planar tasks (two task coordinates, the paper's experiment): the bat is a plate seen edge-on, the
ball a disc in the task plane. 3-D tasks (three task coordinates, docs/design.md §7): the bat is a
square paddle ``bat_width`` x ``bat_width`` x ``bat_thickness``, the ball a sphere. The paddle's
frame is (face, side, normal), right-handed: ``face`` the first in-face axis, ``side = normal x
face`` the second (see :func:`bat_and_ball` for how the face axis is chosen).

:func:`bat_and_ball` mounts the bat, :func:`plan_bat` mounts it for a planned swing, and
:func:`bat_frames` turns it with the arm; :func:`~dynshape.analysis.hitting.evaluate_hits` judges
the hits.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import paper
from dynshape.analysis._hit_kernel import plane_frames
from dynshape.analysis._paddle import task_frames
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.validation import as_positive, as_vector

__all__ = ["BatBall", "BatSize", "bat_and_ball", "bat_frames", "plan_bat"]

Array = NDArray[np.float64]


#: The smallest and largest bat or ball size accepted [m] (issue 26: 1e308 overflowed to P(hit) 100 %).
MIN_SIZE, MAX_SIZE = 1e-6, 10.0


@dataclass(frozen=True)
class BatSize:
    """The bat's and the ball's sizes in [m], each checked positive and finite once, here.

    Attributes
    ----------
    bat_width
        The bat's face width l_b [m] (the paper's 24 mm).
    ball_diameter
        The ball's diameter D_t [m] (the paper's 10 mm).
    bat_thickness
        The 3-D paddle's thickness [m] (2 mm; unused by a planar bat).
    """

    bat_width: float = paper.BAT_WIDTH
    ball_diameter: float = paper.BALL_DIAMETER
    bat_thickness: float = paper.PADDLE_THICKNESS

    def __post_init__(self) -> None:
        for name in ("bat_width", "ball_diameter", "bat_thickness"):
            value = as_positive(name, getattr(self, name))
            if not MIN_SIZE <= value <= MAX_SIZE:
                raise InvalidInputError(f"`{name}` must be from {MIN_SIZE:g} to {MAX_SIZE:g} m (a bat or a "
                                        f"ball one can hold), got {value:g} m")
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class BatBall:
    """Geometry of the experiment, in task coordinates: planar (m = 2) or 3-D (m = 3).

    Attributes
    ----------
    target
        Ball centre (m,) in [m]; its size m (2 or 3) decides the kind of experiment.
    direction
        Desired hitting direction u_t (m,), unit.
    ball_radius, bat_width, bat_thickness
        In [m]. In 3-D the paddle is ``bat_width`` x ``bat_width`` x ``bat_thickness``.
    normal_local, axis_local
        The bat face normal and the (first) direction along the face (3,), unit and orthogonal, in
        the task frame's coordinates. In 3-D the second in-face axis is their cross product
        (:attr:`side_local`).
    ball_velocity
        The ball's constant velocity (m,) [m/s]; default zero (a ball at rest).
    hit_time
        When the ball's centre is at ``target`` [s] (the nominal hit, counted from the swing's
        start); only a moving ball needs it (default 0).
    """

    target: Array
    direction: Array
    ball_radius: float
    bat_width: float
    bat_thickness: float
    normal_local: Array
    axis_local: Array
    ball_velocity: Array | None = None
    hit_time: float = 0.0

    def __post_init__(self) -> None:
        m = np.asarray(self.target).size
        if m not in (2, 3):
            raise InvalidInputError(f"`target` must have 2 (planar) or 3 (3-D) coordinates, got {m}")
        for name, size in (("target", m), ("direction", m), ("normal_local", 3), ("axis_local", 3)):
            as_vector(name, getattr(self, name), size)
        velocity = (np.zeros(m) if self.ball_velocity is None
                    else as_vector("ball_velocity", self.ball_velocity, m))
        object.__setattr__(self, "ball_velocity", velocity)
        hit_time = float(self.hit_time) if np.isscalar(self.hit_time) else float("nan")
        if not np.isfinite(hit_time):
            raise InvalidInputError(f"`hit_time` must be a finite time in [s], got {self.hit_time!r}")
        object.__setattr__(self, "hit_time", hit_time)

    @property
    def moving(self) -> bool:
        """Whether the ball moves (a non-zero :attr:`ball_velocity`)."""
        return bool(np.any(self.ball_velocity != 0))

    def ball_at(self, t: ArrayLike) -> Array:
        """The ball's centre (..., m) [m] at times t (...,) [s]: ``target + ball_velocity (t - hit_time)``
        (exactly ``target`` for a ball at rest)."""
        ta = np.asarray(t, dtype=float)
        if not self.moving:
            return np.broadcast_to(self.target, (*ta.shape, self.dim)).copy()
        return self.target + self.ball_velocity * (ta[..., None] - self.hit_time)

    @property
    def dim(self) -> int:
        """Number of task coordinates m: 2 (planar bat and disc) or 3 (square paddle and sphere)."""
        return int(np.asarray(self.target).size)

    @property
    def size(self) -> BatSize:
        """The bat's and the ball's sizes, as :func:`bat_and_ball` takes them."""
        return BatSize(bat_width=self.bat_width, ball_diameter=2 * self.ball_radius,
                       bat_thickness=self.bat_thickness)

    @property
    def side_local(self) -> Array:
        """The paddle's second in-face axis ``normal_local x axis_local`` (3,) in the task frame."""
        return np.cross(self.normal_local, self.axis_local)


def bat_and_ball(
    arm: Arm,
    q_hit: ArrayLike,
    direction: ArrayLike,
    *,
    target: ArrayLike,
    size: BatSize | None = None,
    ball_diameter: float | None = None,
    bat_width: float | None = None,
    bat_thickness: float | None = None,
    ball_velocity: ArrayLike | None = None,
    hit_time: float = 0.0,
) -> BatBall:
    """The bat fixed on the task link so that its normal is ``direction`` at ``q_hit``.

    ``direction`` (m,) need not be unit; ``target`` (m,) in [m] is the ball centre at ``hit_time``
    [s], ``ball_velocity`` (m,) [m/s] its constant velocity (default zero); m = ``arm.m``,
    2 or 3. ``size``: the bat's and the ball's sizes (default :class:`BatSize`'s, the paper's);
    ``ball_diameter``, ``bat_width`` and ``bat_thickness`` [m] are the same sizes one by one, the
    others the paper's (give either ``size`` or these). Planar: the face axis is the task plane's
    normal crossed with the bat normal. 3-D: the face axis is the task frame axis (x, y or z, the
    first on a tie) most orthogonal to u_t at ``q_hit``, projected into the face plane and
    normalised; the second in-face axis is ``normal x face``.
    """
    size = _size(size, ball_diameter=ball_diameter, bat_width=bat_width, bat_thickness=bat_thickness)
    m, axes = arm.m, list(arm.task_axes)
    if m not in (2, 3):
        raise InvalidInputError(
            f"the bat-and-ball experiment needs 2 (planar) or 3 (3-D) task axes, the arm has {m}"
        )
    if m == 3 and sorted(axes) != [0, 1, 2]:
        raise InvalidInputError(f"a 3-D bat needs the task axes x, y and z, the arm has {tuple(axes)}")
    q = arm.check_q(q_hit, "q_hit")
    d = as_vector("direction", direction, m)
    if np.linalg.norm(d) == 0:
        raise InvalidInputError("`direction` must be non-zero")
    u_t = d / np.linalg.norm(d)
    normal_world = np.zeros(3)
    normal_world[axes] = u_t
    rot = arm.rotation(q)
    if m == 2:  # the task plane's normal crossed with the bat normal
        face_world = np.cross(np.cross(*[np.eye(3)[a] for a in axes]), normal_world)
    else:  # the frame axis most orthogonal to u_t, projected into the face plane
        pick = int(np.argmin(np.abs(rot.T @ normal_world)))
        face_world = rot[:, pick] - (rot[:, pick] @ normal_world) * normal_world
        face_world /= np.linalg.norm(face_world)
    return BatBall(
        target=as_vector("target", target, m),
        direction=u_t,
        ball_radius=size.ball_diameter / 2,
        bat_width=size.bat_width,
        bat_thickness=size.bat_thickness,
        normal_local=rot.T @ normal_world,
        axis_local=rot.T @ face_world,
        ball_velocity=None if ball_velocity is None else as_vector("ball_velocity", ball_velocity, m),
        hit_time=hit_time,
    )


def plan_bat(arm: Arm, q_hit: ArrayLike, direction: ArrayLike, target: ArrayLike,
             size: BatSize | None = None, *, ball_velocity: ArrayLike | None = None,
             hit_time: float = 0.0) -> BatBall:
    """The bat a planned swing hits with: facing the hitting ``direction`` (m,) at the swing's own
    hitting configuration ``q_hit`` (n,), the ball at ``target`` (m,) [m] at ``hit_time`` [s] and
    moving at ``ball_velocity`` (m,) [m/s] (default zero: at rest).

    For a plan, ``plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target, size,
    ball_velocity=v_b, hit_time=plan.t_hit)`` (what :meth:`HittingPlan.bat
    <dynshape.planning.result.HittingPlan.bat>` does); a comparison trajectory of the same task
    takes its own ``q_hit`` and the task's direction and target. ``size``: as in
    :func:`bat_and_ball` (default the paper's).
    """
    return bat_and_ball(arm, q_hit, direction, target=target, size=size, ball_velocity=ball_velocity,
                        hit_time=hit_time)


def _size(size: BatSize | None, **sizes: float | None) -> BatSize:
    """``size``, or a :class:`BatSize` of the sizes given one by one (the paper's for the others)."""
    given = {name: value for name, value in sizes.items() if value is not None}
    if size is None:
        return BatSize(**given)
    if not isinstance(size, BatSize):
        raise InvalidInputError(f"`size` must be a BatSize, got {type(size).__name__}")
    if given:
        raise InvalidInputError(f"give either `size` or {', '.join(map(repr, given))}, not both")
    return size


def bat_frames(arm: Arm, geometry: BatBall, q: ArrayLike) -> tuple[Array, Array]:
    """Bat normal and face direction in task coordinates for configurations q (..., n): (..., m) each.

    For a chain that turns only about the task plane's normal (the reference arm), the task
    frame's in-plane angle is the sum of the joint angles plus a constant; that closed form is used
    after checking it against Pinocchio at a few configurations (compiled for fewer than 8
    joints). In 3-D the task frame's orientation is evaluated at every configuration (compiled for
    a serial chain, else Pinocchio's), in the plane otherwise by Pinocchio. In 3-D the paddle's
    second in-face axis is ``np.cross(normal, face)``.
    """
    if geometry.dim != arm.m:
        raise InvalidInputError(f"the geometry has {geometry.dim} task coordinates, the arm has {arm.m}")
    qs = np.asarray(q, dtype=float)
    flat = qs.reshape(-1, arm.n)
    axes = list(arm.task_axes)
    if geometry.dim == 3:
        normals, faces = task_frames(arm, flat, geometry.normal_local, geometry.axis_local)
        shape3 = (*qs.shape[:-1], 3)
        return normals.reshape(shape3), faces.reshape(shape3)
    shape = (*qs.shape[:-1], 2)
    bases = _plane_bases(arm, geometry)
    if bases is not None and arm.n < 8:  # compiled: NumPy's order of the sum (pairwise from 8 on)
        normals, faces = np.empty((len(flat), 2)), np.empty((len(flat), 2))
        plane_frames(np.ascontiguousarray(flat), np.ascontiguousarray(bases), normals, faces)
        return normals.reshape(shape), faces.reshape(shape)
    if bases is not None:
        base_n, base_f = bases
        total = flat.sum(axis=1)
        c, s = np.cos(total)[:, None], np.sin(total)[:, None]
        normals = np.hstack([c * base_n[0] - s * base_n[1], s * base_n[0] + c * base_n[1]])
        faces = np.hstack([c * base_f[0] - s * base_f[1], s * base_f[0] + c * base_f[1]])
        return normals.reshape(shape), faces.reshape(shape)
    normals = np.empty((len(flat), 2))
    faces = np.empty((len(flat), 2))
    for i, row in enumerate(flat):
        rot = arm.rotation(row)
        normals[i] = (rot @ geometry.normal_local)[axes]
        faces[i] = (rot @ geometry.axis_local)[axes]
    return normals.reshape(shape), faces.reshape(shape)


def _plane_bases(arm: Arm, geometry: BatBall) -> Array | None:
    """Planar bat frames in closed form: the bat normal and face direction (2, m) in task coordinates
    at q = 0, which turn by the sum of the joint angles (see :func:`bat_frames`); ``None`` for an arm
    whose task frame does not turn that way (or a 3-D geometry)."""
    if geometry.dim != 2 or not _turns_in_plane(arm):
        return None
    rot0 = _in_plane_rotation0(arm)
    axes = list(arm.task_axes)
    return np.stack([(rot0 @ geometry.normal_local)[axes], (rot0 @ geometry.axis_local)[axes]])


_TURNS: weakref.WeakKeyDictionary[Arm, Array | None] = weakref.WeakKeyDictionary()


def _turns_in_plane(arm: Arm) -> bool:
    """Whether the task frame turns in the task plane by the sum of the joint angles."""
    return _in_plane_rotation0(arm) is not None


def _in_plane_rotation0(arm: Arm) -> Array | None:
    """The task frame's orientation (3, 3) at q = 0 if the task frame turns in the (right-handed)
    task plane by the sum of the joint angles, else ``None`` (checked once per arm against
    Pinocchio, then remembered; read-only)."""
    if arm not in _TURNS:
        rot0 = arm.rotation(np.zeros(arm.n)) if _check_turns_in_plane(arm) else None
        if rot0 is not None:
            rot0.flags.writeable = False
        _TURNS[arm] = rot0
    return _TURNS[arm]


def _check_turns_in_plane(arm: Arm) -> bool:
    if arm.m != 2 or arm.task_axes[0] == arm.task_axes[1]:
        return False
    plane = np.cross(*[np.eye(3)[a] for a in arm.task_axes])
    rot0 = arm.rotation(np.zeros(arm.n))
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, size=(3, arm.n)):
        angle = q.sum()
        c, s = np.cos(angle), np.sin(angle)
        k = np.array([[0, -plane[2], plane[1]], [plane[2], 0, -plane[0]], [-plane[1], plane[0], 0]])
        turn = np.eye(3) + s * k + (1 - c) * k @ k  # Rodrigues: rotation about the plane normal
        if not np.allclose(arm.rotation(q), turn @ rot0, atol=1e-12):
            return False
    return True
