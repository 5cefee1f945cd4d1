"""The ball seen from a 3-D paddle over a batch of configurations in one compiled loop (the hit
prediction's :meth:`~dynshape.analysis._crossing.BatView.local` for a general serial chain).

Per configuration: the task point from the chain kernel
(:func:`~dynshape.dynamics.chain_eval.chain_kinematics`, the same code :class:`~dynshape.dynamics.Dynamics`
runs, so the same numbers), the paddle's normal and face axis turned into the world frame with the
operations of :func:`~dynshape.analysis._paddle.world_vectors` in its order (from the task frame's
joint down to the base), then the ball's offset (a, b) on the (face, side) axes, the normal distance d
and the normal's components on two fixed axes orthogonal to the hitting direction, as
:meth:`BatView.local` computes them in NumPy. Equal to the NumPy path to rounding (a few 1e-16); it
saves the batch's temporaries and the Jacobian the NumPy path computes and drops (UR5: 26 ms for the
60 x 445 configurations of one prediction, 1.5 ms compiled).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.dynamics.chain_eval import chain_kinematics

__all__ = ["spatial_local"]

Array = NDArray[np.float64]


@njit(cache=True, nogil=True, error_model="numpy")
def spatial_local(T, revolute, rot, axis, start, axes, Q, balls, pair, A, D, E):
    """For configurations Q (N, n) and the ball's centres ``balls`` (N, 3): the offset A (N, 2) on the
    paddle's (face, side) axes, the normal distance D (N,) and, if E is not empty, the normal's
    components E (N, 2) on the rows of ``pair`` (2, 3).

    T is the chain kernel's table; ``revolute`` (j,), ``rot`` (j, 3, 3), ``axis`` (j, 3) the joints up
    to the task frame's (:func:`~dynshape.analysis._paddle._chain`); ``start`` (2, 3) the normal and
    the face axis in the task frame's joint (``local @ tip_rot.T``); ``axes`` (3,) the task axes.
    """
    N, n = Q.shape
    m = int(T[n, 7])
    p = np.empty(m)
    J = np.empty((m, n))
    w = np.empty((2, 3))
    nrm = np.empty(3)
    face = np.empty(3)
    want_e = E.shape[0] > 0
    for k in range(N):
        q = Q[k]
        chain_kinematics(T, q, p, J)
        for v in range(2):
            x, y, z = start[v, 0], start[v, 1], start[v, 2]
            for i in range(rot.shape[0] - 1, -1, -1):
                if revolute[i]:  # Rodrigues about the joint axis by q_i
                    k0, k1, k2 = axis[i, 0], axis[i, 1], axis[i, 2]
                    c = math.cos(q[i])
                    s = math.sin(q[i])
                    kv = (1 - c) * (k0 * x + k1 * y + k2 * z)
                    x, y, z = (c * x + s * (k1 * z - k2 * y) + kv * k0,
                               c * y + s * (k2 * x - k0 * z) + kv * k1,
                               c * z + s * (k0 * y - k1 * x) + kv * k2)
                r = rot[i]
                x, y, z = (r[0, 0] * x + r[0, 1] * y + r[0, 2] * z, r[1, 0] * x + r[1, 1] * y + r[1, 2] * z,
                           r[2, 0] * x + r[2, 1] * y + r[2, 2] * z)
            w[v, 0], w[v, 1], w[v, 2] = x, y, z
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
