"""The hit evaluator's NumPy implementation, the reference the compiled kernels are tested against.

Once :func:`dynshape.analysis.hitting.evaluate_hits` itself (with the segment-box geometry that was
in ``dynshape.analysis._paddle``; :func:`numpy_frames` is the NumPy ``bat_frames`` that fed it): NumPy
over all (B, K - 1) intervals of the trials at once, every candidate shape of the grown bat for every
interval. The library now runs the compiled kernels of ``dynshape.analysis._hit_kernel`` (one pass
per trial, stopping once the first contact and the crossing are known);
``tests/test_hits_compiled.py`` checks them against this copy on real ensembles and
``benchmarks/hit_eval_speed.py`` times them against it. :func:`evaluate_hits` takes the same
arguments as the library's.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis._paddle import world_vectors
from dynshape.analysis.bat import BatBall, _plane_bases, bat_frames
from dynshape.analysis.hitting import BEHIND, HitOutcome
from dynshape.model import Arm
from dynshape.validation import as_array, as_vector

__all__ = ["box_sphere_entry", "evaluate_hits", "numpy_frames", "slab_interval"]

Array = NDArray[np.float64]


def evaluate_hits(t, position, normal, face, geometry: BatBall) -> HitOutcome:
    """The NumPy :func:`dynshape.analysis.hitting.evaluate_hits`."""
    ta = as_vector("t", t)
    pos = as_array("position", position, shape=(None, ta.size, geometry.dim))
    nrm = as_array("normal", normal, shape=pos.shape)
    fce = as_array("face", face, shape=pos.shape)
    if geometry.dim == 3:
        return _evaluate_paddle(ta, pos, nrm, fce, geometry)
    return _evaluate_planar(ta, pos, nrm, fce, geometry)


def numpy_frames(arm: Arm, geometry: BatBall, q: Array) -> tuple[Array, Array]:
    """The NumPy :func:`dynshape.analysis.bat.bat_frames` (what it was before it was compiled)."""
    qs = np.asarray(q, dtype=float)
    flat = qs.reshape(-1, arm.n)
    axes = list(arm.task_axes)
    shape = (*qs.shape[:-1], geometry.dim)
    if geometry.dim == 3:
        world = world_vectors(arm, flat, np.stack([geometry.normal_local, geometry.axis_local]))
        return world[:, 0][:, axes].reshape(shape), world[:, 1][:, axes].reshape(shape)
    bases = _plane_bases(arm, geometry)
    if bases is None:
        return bat_frames(arm, geometry, q)
    base_n, base_f = bases
    total = flat.sum(axis=1)
    c, s = np.cos(total)[:, None], np.sin(total)[:, None]
    normals = np.hstack([c * base_n[0] - s * base_n[1], s * base_n[0] + c * base_n[1]])
    faces = np.hstack([c * base_f[0] - s * base_f[1], s * base_f[0] + c * base_f[1]])
    return normals.reshape(shape), faces.reshape(shape)


def slab_interval(a0: Array, a1: Array, lo: float, hi: float) -> tuple[Array, Array]:
    """Entry and exit parameters (unclipped) of the linear path a0 -> a1 through the slab [lo, hi].

    A path that does not move along the axis is inside for every parameter, or for none.
    """
    da = a1 - a0
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = (lo - a0) / da
        t_hi = (hi - a0) / da
    enter = np.where(da == 0, np.where((a0 >= lo) & (a0 <= hi), -np.inf, np.inf), np.minimum(t_lo, t_hi))
    leave = np.where(da == 0, np.where((a0 >= lo) & (a0 <= hi), np.inf, -np.inf), np.maximum(t_lo, t_hi))
    return enter, leave


def _ball_interval(p0: Array, p1: Array, centre: Array, radius: float) -> tuple[Array, Array]:
    """Parameters (unclipped) between which the path p0 -> p1 (N, d) is within ``radius`` of ``centre``
    (d,); empty as (inf, -inf)."""
    d = p1 - p0
    f = p0 - centre
    a = np.sum(d * d, axis=-1)
    b = 2 * np.sum(f * d, axis=-1)
    c = np.sum(f * f, axis=-1) - radius**2
    disc = b * b - 4 * a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        enter = (-b - root) / (2 * a)
        leave = (-b + root) / (2 * a)
    still = a == 0
    inside = c <= 0
    enter = np.where(still, np.where(inside, -np.inf, np.inf), np.where(disc >= 0, enter, np.inf))
    leave = np.where(still, np.where(inside, np.inf, -np.inf), np.where(disc >= 0, leave, -np.inf))
    return enter, leave


def _first(intervals: list[tuple[Array, Array]]) -> Array:
    """First parameter in [0, 1] inside the intersection of ``intervals``, else inf."""
    enter = np.maximum.reduce([e for e, _ in intervals] + [np.zeros_like(intervals[0][0])])
    leave = np.minimum.reduce([v for _, v in intervals] + [np.ones_like(intervals[0][0])])
    return np.where(enter <= leave, enter, np.inf)


def box_sphere_entry(p0: Array, p1: Array, lo: Array, hi: Array, radius: float) -> Array:
    """First parameter s in [0, 1] at which p0 + s (p1 - p0) is within ``radius`` of the box [lo, hi].

    Parameters
    ----------
    p0, p1
        Segment ends (..., 3).
    lo, hi
        The box's corners (3,), lo <= hi.
    radius
        Of the sphere the box is grown by, > 0.

    Returns
    -------
    (...,) the entry parameter; 0 for a segment that starts inside; inf for one that never enters.
    """
    shape = p0.shape[:-1]
    a0, a1 = p0.reshape(-1, 3), p1.reshape(-1, 3)
    out = np.full(a0.shape[0], np.inf)
    # Only segments whose bounding box overlaps the grown box can touch it.
    near = np.all((np.minimum(a0, a1) <= hi + radius) & (np.maximum(a0, a1) >= lo - radius), axis=1)
    idx = np.flatnonzero(near)
    if idx.size == 0:
        return out.reshape(shape)
    s0, s1 = a0[idx], a1[idx]
    slabs = [slab_interval(s0[:, j], s1[:, j], lo[j], hi[j]) for j in range(3)]
    grown = [slab_interval(s0[:, j], s1[:, j], lo[j] - radius, hi[j] + radius) for j in range(3)]
    pieces = [_first([grown[j] if i == j else slabs[i] for i in range(3)]) for j in range(3)]
    for j in range(3):  # the edges along axis j: cylinders about the four lines (k, l) = corners
        u, w = [i for i in range(3) if i != j]
        for cu, cw in itertools.product((lo[u], hi[u]), (lo[w], hi[w])):
            disc = _ball_interval(s0[:, [u, w]], s1[:, [u, w]], np.array([cu, cw]), radius)
            pieces.append(_first([disc, slabs[j]]))
    for corner in itertools.product(*zip(lo, hi)):
        pieces.append(_first([_ball_interval(s0, s1, np.array(corner), radius)]))
    out[idx] = np.minimum.reduce(pieces)
    return out.reshape(shape)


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
