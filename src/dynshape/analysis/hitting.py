"""The fast, contact-free hit evaluator: which trials of a swing hit the ball, and where it goes.

The bat and the ball are :mod:`dynshape.analysis.bat`'s (:class:`~dynshape.analysis.bat.BatBall`).
The evaluator works in the bat's own frame: for every simulation interval, from the swing's first
sample on, it follows the ball centre relative to the bat, linearly between the samples, against
the bat grown by the ball radius (a rounded rectangle in the plane; in 3-D a box grown by a
sphere: face slabs, edge cylinders and corner spheres). The ball is where it is at each sample
time: ``ball(t) = target + ball_velocity (t - hit_time)`` (at rest by default). The first entry is
the first contact: continuous in time, not only at the samples.

**A sound hit** (docs/design.md §8). Only the first contact counts, and a trial is a *hit* only if
that first contact is a strike by the bat's front:

- the bat and the ball do not already overlap at the first sample, and
- the outward contact normal (from the nearest point of the bat to the ball centre) does not point
  behind the bat: it is not within 45° of the bat's backward normal (its component along the bat
  normal is above -cos 45°). The ball is touched by the front face, a rounded edge or corner, or the
  bat's side.

Any other first contact is a *foul* (:attr:`HitOutcome.foul`), a miss: the swing started on the
ball, or touched it first from behind (the back face, or a rounded back edge within 45° of it).
A swing that brushes the ball before its planned hit is judged by that brush: a touch from behind
is a foul; a touch by the front or the side is the contact, and where it sends the ball (sideways,
for the side) is for the success criterion (:meth:`HitOutcome.success`) to judge. (A touch by the
side counts as contact so that the paper's own counts, whose few side touches send the ball 80-90°
off, are unchanged: they are contacts and never successes.)

The ball leaves along the contact normal of a hit (along the bat normal on the face, from the edge
or corner elsewhere), as a frictionless impulse would send it: the direction of the ball's change
of velocity (for a moving ball the outgoing velocity adds its incoming one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import paper
from dynshape.analysis._paddle import _ball_interval, box_sphere_entry, slab_interval
from dynshape.analysis.bat import BatBall
from dynshape.errors import InvalidInputError
from dynshape.validation import as_array, as_vector

#: A first contact whose unit contact normal has a component along the bat normal at or below this
#: (within 45° of the backward normal) is a touch from behind: a foul.
BEHIND = -float(np.sqrt(0.5))

__all__ = ["BEHIND", "DEFAULT_DIRECTION_TOLERANCE", "HitOutcome", "evaluate_hits"]

Array = NDArray[np.float64]
#: The success criterion's default angle [rad]: the ball within ±10° of the hitting direction (the
#: paper's band; :class:`dynshape.task.HitTask`'s default).
DEFAULT_DIRECTION_TOLERANCE = float(np.deg2rad(paper.RESULTS["direction_band_deg"]))


@dataclass(frozen=True)
class HitOutcome:
    """Per-trial outcome of the experiment; B trials.

    Attributes
    ----------
    hit
        (B,) bool, the bat's first contact with the ball is a strike by its front (module docs).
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
    foul
        (B,) bool, the bat touched the ball but not as a hit: it started on the ball, or its first
        contact was from behind or from the side (a miss). ``hit | foul`` is any contact.
    """

    hit: NDArray[np.bool_]
    contact_time: Array
    ball_direction: Array
    ball_angle: Array
    lateral_offset: Array
    pass_time: Array
    foul: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        if self.foul is None:
            object.__setattr__(self, "foul", np.zeros_like(np.asarray(self.hit, dtype=bool)))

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
    def fouls(self) -> int:
        return int(np.count_nonzero(self.foul))

    @property
    def contact(self) -> NDArray[np.bool_]:
        """(B,) bool, any touch of the ball (a hit or a foul)."""
        return self.hit | self.foul

    def success(self, tolerance: float) -> NDArray[np.bool_]:
        """(B,) bool: a hit whose ball leaves within ``tolerance`` [rad] of the desired direction
        (``|ball_angle| <= tolerance``; docs/design.md §8)."""
        tol = float(tolerance)
        if not 0 < tol <= np.pi:
            raise InvalidInputError(f"`tolerance` must be in (0, pi] rad, got {tolerance!r}")
        with np.errstate(invalid="ignore"):
            return self.hit & (np.abs(np.nan_to_num(self.ball_angle, nan=np.inf)) <= tol)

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


def _unit_component(vectors: Array, axis: int) -> Array:
    """The component ``axis`` of each row of ``vectors`` once made unit (0 for a zero row)."""
    length = np.linalg.norm(vectors, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0, vectors[:, axis] / np.where(length > 0, length, 1.0), 0.0)


def _judge(touch: NDArray[np.bool_], k_first: NDArray[np.int64], tau_first: Array, out_normal: Array
           ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(hit, foul) (B,) from the first contact: ``touch`` whether there is one, in interval
    ``k_first`` at parameter ``tau_first``, with ``out_normal`` the outward contact normal's
    (unnormalised) component along the bat normal. A hit: not at the first sample (the swing did not
    start on the ball) and a contact normal not within 45° of the bat's backward normal (not from
    behind, :data:`BEHIND`); every other touch is a foul. ``out_normal`` is the unit normal's component."""
    at_start = (k_first == 0) & (tau_first <= 0.0)
    hit = touch & ~at_start & (out_normal > BEHIND)
    return hit, touch & ~hit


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
    rel = geometry.ball_at(ta)[None] - pos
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
    touch = touched.any(axis=1)
    k_first = np.argmax(touched, axis=1)
    rows = np.arange(pos.shape[0])
    tau_first = np.where(touch, tau[rows, k_first], 0.0)
    dt = np.diff(ta)
    # Contact point in bat coordinates and the contact normal (also in bat coordinates).
    c_local = p0[rows, k_first] + tau_first[:, None] * (p1[rows, k_first] - p0[rows, k_first])
    nearest = np.stack([np.clip(c_local[:, 0], -w, w), np.clip(c_local[:, 1], -th, 0.0)], axis=-1)
    out_local = c_local - nearest
    hit, foul = _judge(touch, k_first, tau_first, _unit_component(out_local, 1))
    contact_time = np.where(hit, ta[k_first] + tau_first * dt[k_first], np.nan)
    out_local[~hit] = np.array([0.0, 1.0])  # no direction for a miss (NaN below)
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
        foul=foul,
    )


def _evaluate_paddle(ta: Array, pos: Array, nrm: Array, fce: Array, geometry: BatBall) -> HitOutcome:
    """:func:`evaluate_hits` for a 3-D task (inputs validated): the square paddle and the sphere."""
    side = np.cross(nrm, fce)
    rel = geometry.ball_at(ta)[None] - pos
    # Ball centre in paddle coordinates: (along the face, along the side, along the normal).
    local = np.stack([np.sum(rel * fce, axis=-1), np.sum(rel * side, axis=-1), np.sum(rel * nrm, axis=-1)],
                     axis=-1)
    p0, p1 = local[:, :-1], local[:, 1:]
    r, w, th = geometry.ball_radius, geometry.bat_width / 2, geometry.bat_thickness
    lo, hi = np.array([-w, -w, -th]), np.array([w, w, 0.0])
    tau = box_sphere_entry(p0, p1, lo, hi, r)  # (B, K-1)
    touched = np.isfinite(tau)
    touch = touched.any(axis=1)
    k_first = np.argmax(touched, axis=1)
    rows = np.arange(pos.shape[0])
    s = np.where(touch, tau[rows, k_first], 0.0)
    dt = np.diff(ta)
    # Contact point and normal (from the nearest paddle point to the ball centre), paddle coordinates.
    c_local = p0[rows, k_first] + s[:, None] * (p1[rows, k_first] - p0[rows, k_first])
    out_local = c_local - np.clip(c_local, lo, hi)
    hit, foul = _judge(touch, k_first, s, _unit_component(out_local, 2))
    s = np.where(hit, s, 0.0)
    contact_time = np.where(hit, ta[k_first] + s * dt[k_first], np.nan)
    out_local[~hit] = np.array([0.0, 0.0, 1.0])  # no direction for a miss (NaN below)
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
        foul=foul,
    )
