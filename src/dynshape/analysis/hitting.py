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

The evaluation runs in compiled kernels (:mod:`dynshape.analysis._hit_kernel`), one pass per trial
that stops once the first contact and the crossing of the ball's plane are known;
:func:`evaluate_hits_at` takes the joint positions and computes the bat frames there, only where
they are needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape import ahead, paper
from dynshape.analysis import _hit_kernel
from dynshape.analysis._paddle import _chain
from dynshape.analysis.bat import BatBall, _plane_bases, bat_frames
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.validation import as_array, as_vector

#: A first contact whose unit contact normal has a component along the bat normal at or below this
#: (within 45° of the backward normal) is a touch from behind: a foul.
BEHIND = -float(np.sqrt(0.5))

__all__ = ["BEHIND", "DEFAULT_DIRECTION_TOLERANCE", "HitOutcome", "evaluate_hits", "evaluate_hits_at"]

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


def evaluate_hits(
    t: ArrayLike, position: ArrayLike, normal: ArrayLike, face: ArrayLike, geometry: BatBall
) -> HitOutcome:
    """Hits and ball directions of B trials sampled at K times.

    Parameters
    ----------
    t
        Sample times (K,) in [s], K >= 2.
    position
        Task point (B, K, m) in [m], m = ``geometry.dim``.
    normal, face
        Bat normal and face direction (B, K, m), unit and orthogonal (see :func:`bat_frames`); in
        3-D the paddle's second in-face axis is ``normal x face``.
    geometry
        The experiment.
    """
    ta = _times(t)
    pos = as_array("position", position, shape=(None, ta.size, geometry.dim))
    nrm = as_array("normal", normal, shape=pos.shape)
    fce = as_array("face", face, shape=pos.shape)
    unused_q = np.zeros((1, 1, 1))
    if geometry.dim == 3:
        return _run(_hit_kernel.paddle_hits, ta, pos, geometry,
                    (unused_q, _NO_CHAIN, _c(nrm), _c(fce), False))
    return _run(_hit_kernel.planar_hits, ta, pos, geometry,
                (unused_q, np.zeros((2, 2)), _c(nrm), _c(fce), False))


def evaluate_hits_at(arm: Arm, geometry: BatBall, t: ArrayLike, q: ArrayLike, position: ArrayLike
                     ) -> HitOutcome:
    """:func:`evaluate_hits` of B trials given by their joint positions q (B, K, n) [rad] and task
    points (B, K, m) [m] at times t (K,) [s] (an ensemble's ``t``, ``q`` and ``position``).

    The same verdicts as ``evaluate_hits(t, position, *bat_frames(arm, geometry, q), geometry)``;
    where the bat frames have a compiled form (the planar closed form of :func:`bat_frames`, a serial
    chain's rotations in 3-D) the kernel computes them trial by trial instead of holding them as
    (B, K, m) arrays.
    """
    ta = _times(t)
    qs = as_array("q", q, shape=(None, ta.size, arm.n))
    pos = as_array("position", position, shape=(qs.shape[0], ta.size, geometry.dim))
    if geometry.dim != arm.m:
        raise InvalidInputError(f"the geometry has {geometry.dim} task coordinates, the arm has {arm.m}")
    if geometry.dim == 2:
        bases = _plane_bases(arm, geometry)
        if bases is not None and arm.n < 8:  # NumPy sums fewer than 8 angles in order (pairwise beyond)
            scratch = np.empty((1, ta.size, 2))
            return _run(_hit_kernel.planar_hits, ta, pos, geometry,
                        (_c(qs), _c(bases), scratch, scratch.copy(), True))
    else:
        chain = _chain(arm)
        if chain is not None:
            revolute, rot, axis, tip_rot = chain
            start = np.stack([geometry.normal_local, geometry.axis_local]) @ tip_rot.T
            axes = np.array(arm.task_axes, dtype=np.int64)
            scratch, chain_args = np.empty((1, ta.size, 3)), (revolute, _c(rot), _c(axis), _c(start), axes)
            return _run(_hit_kernel.paddle_hits, ta, pos, geometry,
                        (_c(qs), chain_args, scratch, scratch.copy(), True))
    normal, face = bat_frames(arm, geometry, qs)
    return evaluate_hits(ta, pos, normal, face, geometry)


#: The chain argument of the paddle kernel where the frames are given (unused there).
_NO_CHAIN = (np.zeros(0, dtype=np.bool_), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((2, 3)),
             np.zeros(3, dtype=np.int64))


def _times(t: ArrayLike) -> Array:
    ta = as_vector("t", t)
    if ta.size < 2:
        raise InvalidInputError(f"`t` must hold at least 2 sample times (one interval), got {ta.size}")
    return ta


def _c(a: Array) -> Array:  # writable too: a read-only array is another type, another compile
    return np.require(a, dtype=float, requirements=["C", "W"])


def _run(kernel, ta: Array, pos: Array, geometry: BatBall, frames: tuple) -> HitOutcome:
    """Call a kernel of :mod:`~dynshape.analysis._hit_kernel` (t, ball, position, *frames, prm,
    outputs; ``frames``: q, the frame source, normal, face and the lazy flag) and wrap its outputs."""
    B, m = pos.shape[0], geometry.dim
    r = float(geometry.ball_radius)
    prm = np.array([r, r**2, geometry.bat_width / 2, geometry.bat_thickness, BEHIND, *geometry.direction])
    hit, foul = np.empty(B, dtype=np.bool_), np.empty(B, dtype=np.bool_)
    contact_time, angle, pass_time = np.empty(B), np.empty(B), np.empty(B)
    direction = np.empty((B, m))
    lateral = np.empty(B) if m == 2 else np.empty((B, 2))
    ball = _c(geometry.ball_at(ta))
    ahead.wait_for(ahead.CROSSING)  # a process compiling the kernels ahead (dynshape.ahead.build)
    outputs = (hit, foul, contact_time, direction, angle, lateral, pass_time)
    kernel(_c(ta), ball, _c(pos), *frames, prm, outputs)
    return HitOutcome(hit=hit, contact_time=contact_time, ball_direction=direction, ball_angle=angle,
                      lateral_offset=lateral, pass_time=pass_time, foul=foul)
