"""The 3-D paddle's private geometry: the task frame's orientation over a batch of configurations.

:func:`task_frames` gives the bat normal and face in task coordinates at (N, n) configurations: in
compiled code for a serial chain (:func:`~dynshape.analysis._hit_kernel.world_frames`: the chain's
joint placements and axes, read once per arm through
:func:`~dynshape.dynamics.chain.chain_parameters`), else through :func:`world_vectors`.
:func:`world_vectors` turns vectors fixed in the task frame into world coordinates with NumPy over the
batch for a serial chain (the same arithmetic as the kernel, the same numbers), falling back to
Pinocchio one configuration at a time for a model the chain reader refuses. (The segment-box
geometry of the hit evaluator, the first entry into a box grown by a sphere, is in
:mod:`~dynshape.analysis._hit_kernel`.)
"""

from __future__ import annotations

import weakref

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis._hit_kernel import world_frames
from dynshape.dynamics.chain import chain_parameters
from dynshape.errors import ModelError
from dynshape.model import Arm

__all__ = ["task_frames", "world_vectors"]

Array = NDArray[np.float64]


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


def task_frames(arm: Arm, q: Array, normal_local: Array, axis_local: Array) -> tuple[Array, Array]:
    """The vectors ``normal_local`` and ``axis_local`` (3,), fixed in the task frame, in task
    coordinates (the arm's task axes) at q (N, n): (N, 3) each."""
    chain = _chain(arm)
    axes = list(arm.task_axes)
    if chain is None:
        world = world_vectors(arm, q, np.stack([normal_local, axis_local]))
        return world[:, 0][:, axes], world[:, 1][:, axes]
    revolute, rot, axis, tip_rot = chain
    normals, faces = np.empty((len(q), 3)), np.empty((len(q), 3))
    chain_args = (revolute, rot, axis, np.stack([normal_local, axis_local]) @ tip_rot.T,
                  np.array(axes, dtype=np.int64))
    world_frames(np.ascontiguousarray(q, dtype=float), chain_args, normals, faces)
    return normals, faces
