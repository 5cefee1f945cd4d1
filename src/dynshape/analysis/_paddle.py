"""The 3-D paddle's private geometry: a segment's first entry into a box grown by a sphere, and the
task frame's orientation over a batch of configurations.

:func:`box_sphere_entry` is exact: the Minkowski sum of the box [lo, hi] and a ball of radius r is
the union of three slabs (the box grown by r along one axis), twelve edge cylinders and eight corner
spheres, each convex, so the first entry of a segment into the sum is the earliest of its entries
into the pieces. Each piece's entry is closed form (linear for a slab, a quadratic for a cylinder or
a sphere). Only the segments whose bounding box overlaps the grown box are examined; the others
cannot touch it.

:func:`world_vectors` turns vectors fixed in the task frame into world coordinates for (N, n)
configurations with NumPy over the batch (the serial chain's joint placements and axes, read once per
arm through :func:`~dynshape.dynamics.chain.chain_parameters`), falling back to Pinocchio one
configuration at a time for a model the chain reader refuses.
"""

from __future__ import annotations

import itertools
import weakref

import numpy as np
from numpy.typing import NDArray

from dynshape.dynamics.chain import chain_parameters
from dynshape.errors import ModelError
from dynshape.model import Arm

__all__ = ["box_sphere_entry", "slab_interval", "world_vectors"]

Array = NDArray[np.float64]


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


# -- the task frame's orientation over a batch ----------------------------------------------------

_Chain = tuple[Array, Array, Array, Array]
_CHAINS: weakref.WeakKeyDictionary[Arm, _Chain | None] = weakref.WeakKeyDictionary()


def _chain(arm: Arm) -> _Chain | None:
    """(revolute (j,), placement rotations (j, 3, 3), axes (j, 3), the task frame's rotation in its
    joint (3, 3)) of the joints up to the task frame's, or ``None`` when the chain reader refuses
    the model (remembered per arm)."""
    if arm not in _CHAINS:
        try:
            chain = chain_parameters(arm)
        except ModelError:
            _CHAINS[arm] = None
        else:
            tj = int(chain.tip[0])
            frame = arm.model.frames[arm.model.getFrameId(arm.tip_frame)]
            _CHAINS[arm] = (chain.kind[: tj + 1] == 0, chain.rotation[: tj + 1], chain.axis[: tj + 1],
                            np.array(frame.placement.rotation, dtype=float))
    return _CHAINS[arm]


def world_vectors(arm: Arm, q: Array, local: Array) -> Array:
    """World coordinates (N, v, 3) of vectors ``local`` (v, 3) fixed in the task frame, at q (N, n)."""
    chain = _chain(arm)
    if chain is None:
        return np.array([local @ arm.rotation(row).T for row in q]).reshape(len(q), *local.shape)
    revolute, rot, axis, tip_rot = chain
    start = local @ tip_rot.T  # (v, 3)
    x, y, z = (np.repeat(start[None, :, j], len(q), axis=0) for j in range(3))  # (N, v) each
    for i in range(len(rot) - 1, -1, -1):  # from the task frame's joint down to the base
        if revolute[i]:  # Rodrigues about the joint axis k by q_i
            k0, k1, k2 = axis[i]
            c = np.cos(q[:, i])[:, None]
            s = np.sin(q[:, i])[:, None]
            kv = (1 - c) * (k0 * x + k1 * y + k2 * z)
            x, y, z = (c * x + s * (k1 * z - k2 * y) + kv * k0, c * y + s * (k2 * x - k0 * z) + kv * k1,
                       c * z + s * (k0 * y - k1 * x) + kv * k2)
        r = rot[i]
        x, y, z = (r[0, 0] * x + r[0, 1] * y + r[0, 2] * z, r[1, 0] * x + r[1, 1] * y + r[1, 2] * z,
                   r[2, 0] * x + r[2, 1] * y + r[2, 2] * z)
    return np.stack([x, y, z], axis=-1)
