"""The bat-and-ball experiment's geometry and the fast, contact-free hit evaluator.

The bat is a thin plate, ``bat_width`` wide (24 mm) and ``bat_thickness`` thick, rigid on the link
that carries the task frame. Its front face passes through the task point, and at the hitting
configuration its face normal points along the desired hitting direction ``u_t``. The ball, of
diameter 10 mm, rests with its centre at the target.

Planar tasks (two task coordinates, the paper's experiment): the bat is a plate seen edge-on, the
ball a disc in the task plane. 3-D tasks (three task coordinates, DESIGN §7): the bat is a square
paddle ``bat_width`` x ``bat_width`` x ``bat_thickness``, the ball a sphere. The paddle's frame is
(face, side, normal), right-handed: ``face`` the first in-face axis, ``side = normal x face`` the
second (see :func:`bat_and_ball` for how the face axis is chosen).

The evaluator works in the bat's own frame: for every simulation interval it follows the ball
centre relative to the bat, linearly between the samples, against the bat grown by the ball radius
(a rounded rectangle in the plane; in 3-D a box grown by a sphere: face slabs, edge cylinders and
corner spheres). The first entry is the contact: continuous in time, not only at the samples. The
ball leaves along the contact normal, from the nearest point of the bat to the ball centre (along
the bat normal on the face, from the edge or corner elsewhere), as a frictionless impulse would
send it.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import paper
from dynshape.analysis._paddle import _ball_interval, box_sphere_entry, slab_interval, world_vectors
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.validation import as_array, as_positive, as_vector

__all__ = ["BatBall", "HitOutcome", "bat_and_ball", "bat_frames", "evaluate_hits"]

Array = NDArray[np.float64]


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
    """

    target: Array
    direction: Array
    ball_radius: float
    bat_width: float
    bat_thickness: float
    normal_local: Array
    axis_local: Array

    def __post_init__(self) -> None:
        m = np.asarray(self.target).size
        if m not in (2, 3):
            raise InvalidInputError(f"`target` must have 2 (planar) or 3 (3-D) coordinates, got {m}")
        for name, size in (("target", m), ("direction", m), ("normal_local", 3), ("axis_local", 3)):
            as_vector(name, getattr(self, name), size)

    @property
    def dim(self) -> int:
        """Number of task coordinates m: 2 (planar bat and disc) or 3 (square paddle and sphere)."""
        return int(np.asarray(self.target).size)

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
    ball_diameter: float = 0.010,
    bat_width: float = paper.BAT_WIDTH,
    bat_thickness: float = 0.002,
) -> BatBall:
    """The bat fixed on the task link so that its normal is ``direction`` at ``q_hit``.

    ``direction`` (m,) need not be unit; ``target`` (m,) in [m] is the ball centre; m = ``arm.m``,
    2 or 3. Planar: the face axis is the task plane's normal crossed with the bat normal. 3-D: the
    face axis is the task frame axis (x, y or z, the first on a tie) most orthogonal to u_t at
    ``q_hit``, projected into the face plane and normalised; the second in-face axis is
    ``normal x face``.
    """
    if arm.m == 3:
        return _paddle_and_ball(arm, q_hit, direction, target=target, ball_diameter=ball_diameter,
                                bat_width=bat_width, bat_thickness=bat_thickness)
    if arm.m != 2:
        raise InvalidInputError(
            f"the bat-and-ball experiment needs 2 (planar) or 3 (3-D) task axes, the arm has {arm.m}"
        )
    q = arm.check_q(q_hit, "q_hit")
    d2 = as_vector("direction", direction, 2)
    if np.linalg.norm(d2) == 0:
        raise InvalidInputError("`direction` must be non-zero")
    u_t = d2 / np.linalg.norm(d2)
    normal_world = np.zeros(3)
    normal_world[list(arm.task_axes)] = u_t
    plane_normal = np.cross(*[np.eye(3)[a] for a in arm.task_axes])
    axis_world = np.cross(plane_normal, normal_world)
    rot = arm.rotation(q)
    return BatBall(
        target=as_vector("target", target, 2),
        direction=u_t,
        ball_radius=as_positive("ball_diameter", ball_diameter) / 2,
        bat_width=as_positive("bat_width", bat_width),
        bat_thickness=as_positive("bat_thickness", bat_thickness),
        normal_local=rot.T @ normal_world,
        axis_local=rot.T @ axis_world,
    )


def _paddle_and_ball(arm: Arm, q_hit: ArrayLike, direction: ArrayLike, *, target: ArrayLike,
                     ball_diameter: float, bat_width: float, bat_thickness: float) -> BatBall:
    """:func:`bat_and_ball` for a 3-D task: the square paddle and the sphere."""
    axes = list(arm.task_axes)
    if sorted(axes) != [0, 1, 2]:
        raise InvalidInputError(f"a 3-D bat needs the task axes x, y and z, the arm has {tuple(axes)}")
    q = arm.check_q(q_hit, "q_hit")
    d3 = as_vector("direction", direction, 3)
    if np.linalg.norm(d3) == 0:
        raise InvalidInputError("`direction` must be non-zero")
    u_t = d3 / np.linalg.norm(d3)
    normal_world = np.zeros(3)
    normal_world[axes] = u_t
    rot = arm.rotation(q)
    pick = int(np.argmin(np.abs(rot.T @ normal_world)))  # the frame axis most orthogonal to u_t
    face_world = rot[:, pick] - (rot[:, pick] @ normal_world) * normal_world
    face_world /= np.linalg.norm(face_world)
    return BatBall(
        target=as_vector("target", target, 3),
        direction=u_t,
        ball_radius=as_positive("ball_diameter", ball_diameter) / 2,
        bat_width=as_positive("bat_width", bat_width),
        bat_thickness=as_positive("bat_thickness", bat_thickness),
        normal_local=rot.T @ normal_world,
        axis_local=rot.T @ face_world,
    )


def bat_frames(arm: Arm, geometry: BatBall, q: ArrayLike) -> tuple[Array, Array]:
    """Bat normal and face direction in task coordinates for configurations q (..., n): (..., m) each.

    For a chain that turns only about the task plane's normal (the reference arm), the task
    frame's in-plane angle is the sum of the joint angles plus a constant; that closed form is used
    after checking it against Pinocchio at a few configurations. Otherwise (and in 3-D) the task
    frame's orientation is evaluated at every configuration (NumPy over the batch for a serial
    chain). In 3-D the paddle's second in-face axis is ``np.cross(normal, face)``.
    """
    if geometry.dim != arm.m:
        raise InvalidInputError(f"the geometry has {geometry.dim} task coordinates, the arm has {arm.m}")
    qs = np.asarray(q, dtype=float)
    flat = qs.reshape(-1, arm.n)
    axes = list(arm.task_axes)
    if geometry.dim == 3:
        world = world_vectors(arm, flat, np.stack([geometry.normal_local, geometry.axis_local]))
        shape3 = (*qs.shape[:-1], 3)
        return world[:, 0][:, axes].reshape(shape3), world[:, 1][:, axes].reshape(shape3)
    shape = (*qs.shape[:-1], 2)
    bases = _plane_bases(arm, geometry)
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


@dataclass(frozen=True)
class HitOutcome:
    """Per-trial outcome of the experiment; B trials.

    Attributes
    ----------
    hit
        (B,) bool, the bat touched the ball.
    contact_time
        (B,) in [s]; NaN for a miss.
    ball_direction
        (B, m) unit outgoing direction of the ball in task coordinates; NaN for a miss.
    ball_angle
        (B,) angle in [rad] of the ball direction from the desired direction; NaN for a miss.
        Planar: signed (counter-clockwise in the task plane positive), in (-pi, pi]. 3-D: unsigned,
        in [0, pi].
    lateral_offset
        In [m], the ball centre's offset on the bat face when the bat's front face reaches the ball's
        centre plane (0 = centred); NaN if the bat never gets there. Planar: (B,), along the face
        (|offset| > width/2 + radius is a clear miss). 3-D: (B, 2), along (face, side)
        (either |component| > width/2 + radius is a clear miss).
    pass_time
        (B,) in [s], when the bat's front face reaches the ball's plane (the ``after-hit`` braking
        trigger for a miss); NaN if it never does.
    """

    hit: NDArray[np.bool_]
    contact_time: Array
    ball_direction: Array
    ball_angle: Array
    lateral_offset: Array
    pass_time: Array

    @property
    def trials(self) -> int:
        return int(self.hit.shape[0])

    @property
    def hits(self) -> int:
        return int(np.count_nonzero(self.hit))

    @property
    def hit_rate(self) -> float:
        return self.hits / self.trials if self.trials else float("nan")

    @property
    def trigger_time(self) -> Array:
        """The ``after-hit`` braking trigger (B,) [s]: contact, else passing the ball; NaN if neither."""
        return np.where(self.hit, self.contact_time, self.pass_time)


def _rect_entry(p0, p1, box):
    """First parameter in [0, 1] at which the path p0 -> p1 (..., 2) is in the box, else inf."""
    (alo, ahi), (dlo, dhi) = box
    e1, l1 = slab_interval(p0[..., 0], p1[..., 0], alo, ahi)
    e2, l2 = slab_interval(p0[..., 1], p1[..., 1], dlo, dhi)
    enter = np.maximum(np.maximum(e1, e2), 0.0)
    leave = np.minimum(np.minimum(l1, l2), 1.0)
    return np.where(enter <= leave, enter, np.inf)


def _disc_entry(p0, p1, centre, radius):
    """First parameter in [0, 1] at which the path is within ``radius`` of ``centre``, else inf
    (0 where it starts inside)."""
    enter, leave = _ball_interval(p0, p1, centre, radius)
    return np.where((enter <= 1) & (leave >= 0), np.maximum(enter, 0.0), np.inf)


def evaluate_hits(
    t: ArrayLike, position: ArrayLike, normal: ArrayLike, face: ArrayLike, geometry: BatBall
) -> HitOutcome:
    """Hits and ball directions of B trials sampled at K times.

    Parameters
    ----------
    t
        Sample times (K,) in [s].
    position
        Task point (B, K, m) in [m], m = ``geometry.dim``.
    normal, face
        Bat normal and face direction (B, K, m), unit and orthogonal (see :func:`bat_frames`); in
        3-D the paddle's second in-face axis is ``normal x face``.
    geometry
        The experiment.
    """
    ta = as_vector("t", t)
    pos = as_array("position", position, shape=(None, ta.size, geometry.dim))
    nrm = as_array("normal", normal, shape=pos.shape)
    fce = as_array("face", face, shape=pos.shape)
    if geometry.dim == 3:
        return _evaluate_paddle(ta, pos, nrm, fce, geometry)
    return _evaluate_planar(ta, pos, nrm, fce, geometry)


def _evaluate_planar(ta: Array, pos: Array, nrm: Array, fce: Array, geometry: BatBall) -> HitOutcome:
    """:func:`evaluate_hits` for a planar task (inputs validated)."""
    rel = geometry.target[None, None, :] - pos
    # Ball centre in bat coordinates: (along the face, along the normal).
    local = np.stack([np.sum(rel * fce, axis=-1), np.sum(rel * nrm, axis=-1)], axis=-1)
    p0, p1 = local[:, :-1], local[:, 1:]
    r, w, th = geometry.ball_radius, geometry.bat_width / 2, geometry.bat_thickness
    candidates = [
        _rect_entry(p0, p1, ((-w, w), (-th - r, r))),
        _rect_entry(p0, p1, ((-w - r, w + r), (-th, 0.0))),
    ] + [_disc_entry(p0, p1, np.array(c), r) for c in ((-w, 0.0), (w, 0.0), (-w, -th), (w, -th))]
    tau = np.min(np.stack(candidates), axis=0)  # (B, K-1)
    touched = np.isfinite(tau)
    hit = touched.any(axis=1)
    k_first = np.argmax(touched, axis=1)
    rows = np.arange(pos.shape[0])
    tau_first = tau[rows, k_first]
    dt = np.diff(ta)
    contact_time = np.where(hit, ta[k_first] + np.where(hit, tau_first, 0) * dt[k_first], np.nan)
    # Contact point in bat coordinates and the contact normal (also in bat coordinates).
    c_local = p0[rows, k_first] + np.where(hit, tau_first, 0)[:, None] * (
        p1[rows, k_first] - p0[rows, k_first]
    )
    nearest = np.stack([np.clip(c_local[:, 0], -w, w), np.clip(c_local[:, 1], -th, 0.0)], axis=-1)
    out_local = c_local - nearest
    inside = np.linalg.norm(out_local, axis=-1) < 1e-12
    out_local[inside] = np.array([0.0, 1.0])  # started overlapping: push along the normal
    out_local /= np.linalg.norm(out_local, axis=-1, keepdims=True)
    # Interpolate the bat frame at the contact and map the direction to task coordinates.
    s = np.where(hit, tau_first, 0)[:, None]
    n_c = (1 - s) * nrm[rows, k_first] + s * nrm[rows, k_first + 1]
    f_c = (1 - s) * fce[rows, k_first] + s * fce[rows, k_first + 1]
    direction = out_local[:, :1] * f_c + out_local[:, 1:] * n_c
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    direction[~hit] = np.nan
    u_t = geometry.direction
    angle = np.arctan2(u_t[0] * direction[:, 1] - u_t[1] * direction[:, 0], direction @ u_t)
    # Where the front face crosses the ball's centre plane (normal coordinate falls through 0).
    d0, d1 = p0[..., 1], p1[..., 1]
    crossing = (d0 > 0) & (d1 <= 0)
    passed = crossing.any(axis=1)
    k_pass = np.argmax(crossing, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = d0[rows, k_pass] / (d0[rows, k_pass] - d1[rows, k_pass])
    frac = np.where(passed, frac, 0.0)
    a_pass = (1 - frac) * p0[rows, k_pass, 0] + frac * p1[rows, k_pass, 0]
    return HitOutcome(
        hit=hit,
        contact_time=contact_time,
        ball_direction=direction,
        ball_angle=np.where(hit, angle, np.nan),
        lateral_offset=np.where(passed, a_pass, np.nan),
        pass_time=np.where(passed, ta[k_pass] + frac * dt[k_pass], np.nan),
    )


def _evaluate_paddle(ta: Array, pos: Array, nrm: Array, fce: Array, geometry: BatBall) -> HitOutcome:
    """:func:`evaluate_hits` for a 3-D task (inputs validated): the square paddle and the sphere."""
    side = np.cross(nrm, fce)
    rel = geometry.target[None, None, :] - pos
    # Ball centre in paddle coordinates: (along the face, along the side, along the normal).
    local = np.stack([np.sum(rel * fce, axis=-1), np.sum(rel * side, axis=-1), np.sum(rel * nrm, axis=-1)],
                     axis=-1)
    p0, p1 = local[:, :-1], local[:, 1:]
    r, w, th = geometry.ball_radius, geometry.bat_width / 2, geometry.bat_thickness
    lo, hi = np.array([-w, -w, -th]), np.array([w, w, 0.0])
    tau = box_sphere_entry(p0, p1, lo, hi, r)  # (B, K-1)
    touched = np.isfinite(tau)
    hit = touched.any(axis=1)
    k_first = np.argmax(touched, axis=1)
    rows = np.arange(pos.shape[0])
    s = np.where(hit, tau[rows, k_first], 0.0)
    dt = np.diff(ta)
    contact_time = np.where(hit, ta[k_first] + s * dt[k_first], np.nan)
    # Contact point and normal (from the nearest paddle point to the ball centre), paddle coordinates.
    c_local = p0[rows, k_first] + s[:, None] * (p1[rows, k_first] - p0[rows, k_first])
    out_local = c_local - np.clip(c_local, lo, hi)
    length = np.linalg.norm(out_local, axis=-1)
    out_local[length < 1e-12] = np.array([0.0, 0.0, 1.0])  # started overlapping: push along the normal
    out_local /= np.linalg.norm(out_local, axis=-1, keepdims=True)
    # The paddle frame at the contact (interpolated) maps the direction to task coordinates.
    n_c = (1 - s[:, None]) * nrm[rows, k_first] + s[:, None] * nrm[rows, k_first + 1]
    f_c = (1 - s[:, None]) * fce[rows, k_first] + s[:, None] * fce[rows, k_first + 1]
    direction = out_local[:, :1] * f_c + out_local[:, 1:2] * np.cross(n_c, f_c) + out_local[:, 2:] * n_c
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    direction[~hit] = np.nan
    u_t = geometry.direction
    angle = np.arctan2(np.linalg.norm(np.cross(u_t, direction), axis=-1), direction @ u_t)
    # Where the front face crosses the ball's centre plane (normal coordinate falls through 0).
    d0, d1 = p0[..., 2], p1[..., 2]
    crossing = (d0 > 0) & (d1 <= 0)
    passed = crossing.any(axis=1)
    k_pass = np.argmax(crossing, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = d0[rows, k_pass] / (d0[rows, k_pass] - d1[rows, k_pass])
    frac = np.where(passed, frac, 0.0)[:, None]
    ab_pass = (1 - frac) * p0[rows, k_pass, :2] + frac * p1[rows, k_pass, :2]
    return HitOutcome(
        hit=hit,
        contact_time=contact_time,
        ball_direction=direction,
        ball_angle=np.where(hit, angle, np.nan),
        lateral_offset=np.where(passed[:, None], ab_pass, np.nan),
        pass_time=np.where(passed, ta[k_pass] + frac[:, 0] * dt[k_pass], np.nan),
    )
