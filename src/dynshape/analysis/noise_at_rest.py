"""The noise direction at rest: where white torque noise moves the task point (docs/design.md §7).

Eq. (2)'s ``u_max`` is the paper's quantity, but under gravity the blocks ``J (-M^-1 G)^k M^-1`` of N
carry different units (each power adds s^-2) and the highest power dominates its SVD. The
physically meaningful direction is that of the task-error covariance which white torque noise of
intensity W [N^2 m^2 s] builds from rest over a horizon h [s] in the linearised arm
(:func:`dynshape.analysis.controllability.linearise`)::

    P(h) = int_0^h C e^(A s) B W B^T e^(A^T s) C^T ds        (m, m) in [m^2].

Since ``C B = 0`` and ``C A B = J M^-1``, ``C e^(A s) B = J M^-1 s + O(s^3)``, so for small h
``P(h) = h^3 / 3 * J M^-1 W M^-T J^T + O(h^5)``: the gravity-free ``u_max`` direction (without
gravity this is exact for every h). P is computed exactly with Van Loan's block-matrix
exponential, in a time scaled by h so that all blocks are of order one even for tiny horizons.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from dynshape.analysis.controllability import axis_angle, linearise, singular_directions
from dynshape.dynamics import canonical_sign
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.validation import as_array, as_positive

__all__ = ["NoiseDirection", "noise_covariance_at_rest", "noise_direction"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class NoiseDirection:
    """The task-error covariance built by white torque noise from rest, and its principal axis.

    Attributes
    ----------
    horizon
        The horizon h in [s] over which the noise acts.
    covariance
        P(h) (m, m) in [m^2], symmetric positive semi-definite.
    direction
        Unit top eigenvector of P(h) (m,), signed so that its largest-magnitude component is
        positive (:func:`dynshape.dynamics.canonical_sign`).
    std
        Square roots of the eigenvalues of P(h) (m,) in [m], descending (the standard deviations
        along the principal axes).
    ratio
        ``std[0] / std[1]`` (dimensionless); ``inf`` for a one-dimensional task or a rank-one P.
    angle_to_u_max
        Sign-free angle in [rad], in [0, pi/2], between ``direction`` and eq. (2)'s ``u_max`` at
        the same configuration.
    """

    horizon: float
    covariance: Array
    direction: Array
    std: Array
    ratio: float
    angle_to_u_max: float

    def __post_init__(self) -> None:
        m = self.direction.shape[0] if self.direction.ndim == 1 else -1
        if self.covariance.shape != (m, m) or self.std.shape != (m,):
            raise InvalidInputError(
                f"inconsistent shapes covariance{self.covariance.shape} direction{self.direction.shape} "
                f"std{self.std.shape}"
            )


def _intensity(noise: object, n: int) -> Array:
    """The noise intensity W (n, n) in [N^2 m^2 s] from ``noise`` (see :func:`noise_direction`)."""
    if noise is None:
        return np.eye(n)
    if hasattr(noise, "intensity"):
        diag = as_array("noise.intensity", noise.intensity, shape=(None,))  # type: ignore[attr-defined]
        if diag.shape != (n,):
            raise InvalidInputError(
                f"`noise.intensity` needs {n} values, one per joint, got shape {diag.shape}"
            )
        if np.any(diag < 0):
            raise InvalidInputError(f"`noise.intensity` must be >= 0 for every joint, got {diag.tolist()}")
        return np.diag(diag)
    try:
        ndim = np.ndim(noise)
    except (TypeError, ValueError):
        ndim = -1
    if ndim == 1:
        diag = as_array("noise", noise, shape=(n,))  # type: ignore[arg-type]
        if np.any(diag < 0):
            raise InvalidInputError(f"`noise` intensities must be >= 0 for every joint, got {diag.tolist()}")
        return np.diag(diag)
    if ndim == 2:
        w = as_array("noise", noise, shape=(n, n))  # type: ignore[arg-type]
        scale = max(float(np.max(np.abs(w))), np.finfo(float).tiny)
        if not np.allclose(w, w.T, rtol=0.0, atol=1e-12 * scale):
            raise InvalidInputError("`noise` as an (n, n) intensity matrix must be symmetric")
        w = 0.5 * (w + w.T)
        if np.min(np.linalg.eigvalsh(w)) < -1e-12 * scale:
            raise InvalidInputError("`noise` as an (n, n) intensity matrix must be positive semi-definite")
        return w
    raise InvalidInputError(
        f"`noise` must be None, an object with an `intensity` attribute of shape ({n},), "
        f"or an intensity array of shape ({n},) or ({n}, {n}); got {type(noise).__name__}"
        + (f" of {ndim} dimensions" if ndim >= 0 else "")
    )


def noise_covariance_at_rest(arm: Arm, q: ArrayLike, horizon: float, *, noise: object = None) -> Array:
    """The task-error covariance P(h) (m, m) in [m^2] that white torque noise builds from rest.

    Parameters
    ----------
    arm
        The arm; linearised at rest at ``q`` (:func:`~dynshape.analysis.controllability.linearise`).
    q
        Configuration (n,) in [rad].
    horizon
        The horizon h in [s], finite and > 0.
    noise
        The continuous-time noise intensity W in [N^2 m^2 s]: ``None`` (W = identity), an object
        with an ``intensity`` attribute of shape (n,) such as
        :class:`dynshape.noise.GaussianWhiteNoise` (W = diag(intensity), i.e.
        sigma^2 Delta_n), a (n,) array (the diagonal of W) or a symmetric positive semi-definite
        (n, n) array.

    Returns
    -------
    numpy.ndarray
        ``P(h) = int_0^h C e^(A s) B W B^T e^(A^T s) C^T ds`` (m, m) in [m^2], symmetric.

    Notes
    -----
    With ``s = h tau`` and the state scaled to ``(dq, h dq')``, ``P = h^3 C S C^T`` where
    ``S = int_0^1 e^(Ah tau) Bh W Bh^T e^(Ah^T tau) dtau``, ``Ah = [[0, I], [-h^2 M^-1 G, 0]]`` and
    ``Bh = [[0], [M^-1]]``. S is read off Van Loan's exponential
    ``expm([[-Ah, Q], [0, Ah^T]]) = [[., F12], [0, F22]]`` as ``S = F22^T F12``, ``Q = Bh W Bh^T``.
    """
    h = as_positive("horizon", horizon)
    qv = arm.check_q(q)
    w = _intensity(noise, arm.n)
    lin = linearise(arm, qv)
    n = arm.n
    n2 = 2 * n
    a_h = lin.A.copy()
    a_h[n:, :n] *= h * h  # [[0, I], [-h^2 M^-1 G, 0]]: A in the time tau = s / h, state (dq, h dq')
    q_h = lin.B @ w @ lin.B.T
    scale = float(np.max(np.abs(q_h)))
    if scale == 0.0:
        return np.zeros((arm.m, arm.m))
    block = np.zeros((2 * n2, 2 * n2))
    block[:n2, :n2] = -a_h
    block[:n2, n2:] = q_h / scale  # F12 is linear in Q: scale it to order one, exactly undone below
    block[n2:, n2:] = a_h.T
    f = expm(block)
    s = f[n2:, n2:].T @ f[:n2, n2:] * scale
    p = h**3 * (lin.C @ s @ lin.C.T)
    return 0.5 * (p + p.T)


#: Longest horizon of :func:`noise_direction` [s].
MAX_HORIZON = 1e3


def noise_direction(arm: Arm, q: ArrayLike, horizon: float, *, noise: object = None) -> NoiseDirection:
    """The principal axis of the task error that white torque noise builds from rest at ``q``.

    Parameters
    ----------
    arm
        The arm (any gravity).
    q
        Configuration (n,) in [rad]; the arm starts at rest there.
    horizon
        The horizon h in [s], finite and > 0, over which the noise acts.
    noise
        The noise intensity W in [N^2 m^2 s], as for :func:`noise_covariance_at_rest`: ``None``
        (identity), an object with ``intensity`` (n,) (e.g. a
        :class:`~dynshape.noise.GaussianWhiteNoise`), a (n,) or a (n, n) array.

    Returns
    -------
    NoiseDirection
        P(h) (m, m) [m^2], its top eigenvector (m,), the standard deviations (m,) [m], their ratio
        and the angle [rad] to eq. (2)'s ``u_max`` at ``q``.

    Raises
    ------
    InvalidInputError
        For a bad ``q``, ``horizon`` or ``noise``, or a noise that moves the task point not at all
        (P(h) = 0, no direction).

    Examples
    --------
    >>> import dynshape as ds
    >>> nd = noise_direction(ds.reference_arm(), [1.1, 1.2, -1.7], 1e-3)
    >>> nd.direction.shape, nd.std.shape
    ((2,), (2,))
    """
    h = as_positive("horizon", horizon)
    if h > MAX_HORIZON:
        raise InvalidInputError(f"`horizon` must be at most {MAX_HORIZON:g} s (a swing lasts seconds), "
                                f"got {h:g}")
    qv = arm.check_q(q)
    with np.errstate(over="ignore", invalid="ignore"):
        p = noise_covariance_at_rest(arm, qv, h, noise=noise)
    if not np.all(np.isfinite(p)):
        raise InvalidInputError(f"the noise covariance over `horizon` {h:g} s overflows (the arm at rest is "
                                "unstable there: gravity pulls it away); give a shorter horizon")
    vals, vecs = np.linalg.eigh(p)
    vals, vecs = vals[::-1], vecs[:, ::-1]
    if not vals[0] > 0.0:
        raise InvalidInputError(
            "`noise` moves the task point not at all at this configuration (P(h) = 0): no direction"
        )
    std = np.sqrt(np.clip(vals, 0.0, None))
    with np.errstate(divide="ignore"):
        ratio = float(std[0] / std[1]) if std.size > 1 else float("inf")
    direction = canonical_sign(vecs[:, 0].copy())
    angle = float(axis_angle(singular_directions(arm, qv).u_max, direction))
    return NoiseDirection(
        horizon=h, covariance=p, direction=direction, std=std, ratio=ratio, angle_to_u_max=angle
    )
