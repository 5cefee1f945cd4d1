"""The ball seen from a 3-D paddle over a batch of configurations in one compiled loop (the hit
prediction's :meth:`~dynshape.analysis._crossing.BatView.local` for a general serial chain).

Per configuration: the task point from the chain kernel
(:func:`~dynshape.dynamics.chain_eval.chain_pose`: the arithmetic :class:`~dynshape.dynamics.Dynamics`
runs, without the Jacobian it computes and the NumPy path drops), the paddle's normal and face axis
turned into the world joint by joint with the operations of
:func:`~dynshape.analysis._paddle.world_vectors` in its order (one sine and cosine per joint for both),
then the ball's offset (a, b) on the (face, side) axes, the normal distance d and the normal's
components on two fixed axes orthogonal to the hitting direction, as :meth:`BatView.local` computes
them in NumPy. The same numbers to the last bits or nearly (the sums of three products may round
differently): the prediction takes central differences of them over 1e-7 rad, which would blow a
rounding-level difference up to 1e-9 relative (the product of the joints' rotations, measured).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_eval import chain_pose

__all__ = ["spatial_local"]

Array = NDArray[np.float64]


@njit(cache=True, nogil=True, error_model="numpy")
def spatial_local(T, revolute, rot, axis, start, axes, Q, balls, pair, A, D, E):
    """For configurations Q (N, n) and the ball's centres ``balls`` (N, 3): the offset A (N, 2) on the
    paddle's (face, side) axes, the normal distance D (N,) and, if E is not empty, the normal's
    components E (N, 2) on the rows of ``pair`` (2, 3).

    T is the chain kernel's table; ``revolute`` (j,), ``rot`` (j, 3, 3), ``axis`` (j, 3) the joints up
    to the task frame's (:func:`~dynshape.analysis._paddle._chain`); ``start`` (2, 3) the paddle's
    normal and face axis in the task frame's joint (``local @ tip_rot.T``); ``axes`` (3,) the task axes.
    """
    N, n = Q.shape
    m = int(T[n, 7])
    p = np.empty(m)
    Rt = np.empty((3, 3))
    R, o, z = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    w = np.empty((2, 3))
    nrm = np.empty(3)
    face = np.empty(3)
    want_e = E.shape[0] > 0
    for k in range(N):
        q = Q[k]
        chain_pose(T, q, p, Rt, R, o, z)
        for v in range(2):
            w[v, 0], w[v, 1], w[v, 2] = start[v, 0], start[v, 1], start[v, 2]
        for i in range(rot.shape[0] - 1, -1, -1):  # world_vectors' order: the task frame's joint first
            c = math.cos(q[i])
            s = math.sin(q[i])
            for v in range(2):
                x, y, zz = w[v, 0], w[v, 1], w[v, 2]
                if revolute[i]:  # Rodrigues about the joint axis by q_i
                    k0, k1, k2 = axis[i, 0], axis[i, 1], axis[i, 2]
                    kv = (1 - c) * (k0 * x + k1 * y + k2 * zz)
                    x, y, zz = (c * x + s * (k1 * zz - k2 * y) + kv * k0,
                                c * y + s * (k2 * x - k0 * zz) + kv * k1,
                                c * zz + s * (k0 * y - k1 * x) + kv * k2)
                r = rot[i]
                w[v, 0] = r[0, 0] * x + r[0, 1] * y + r[0, 2] * zz
                w[v, 1] = r[1, 0] * x + r[1, 1] * y + r[1, 2] * zz
                w[v, 2] = r[2, 0] * x + r[2, 1] * y + r[2, 2] * zz
        for j in range(3):
            nrm[j] = w[0, axes[j]]
            face[j] = w[1, axes[j]]
        r0, r1, r2 = balls[k, 0] - p[0], balls[k, 1] - p[1], balls[k, 2] - p[2]
        A[k, 0] = r0 * face[0] + r1 * face[1] + r2 * face[2]
        D[k] = r0 * nrm[0] + r1 * nrm[1] + r2 * nrm[2]
        s0 = nrm[1] * face[2] - nrm[2] * face[1]
        s1 = nrm[2] * face[0] - nrm[0] * face[2]
        s2 = nrm[0] * face[1] - nrm[1] * face[0]
        A[k, 1] = r0 * s0 + r1 * s1 + r2 * s2
        if want_e:
            for j in range(2):
                E[k, j] = nrm[0] * pair[j, 0] + nrm[1] * pair[j, 1] + nrm[2] * pair[j, 2]
