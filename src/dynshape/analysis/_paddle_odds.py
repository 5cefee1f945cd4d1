"""The paddle's part of the 3-D hit prediction: Gaussian probabilities over the grown paddle face.

Private to :mod:`dynshape.analysis.hit_prediction` (pure NumPy/SciPy, no model): the probability
that a bivariate normal ball centre lies in the face grown by the ball's radius, and the moments of
the bat normal's angle to the hitting direction under a Gaussian error.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr, owens_t

__all__ = ["paddle_probability", "turn_moments"]

Array = NDArray[np.float64]

#: Gauss-Legendre nodes on [0, 1] per axis for a grown-paddle corner cut.
_CORNER_NODES = 8
_SD_FLOOR = 1e-9  # [m]: a remainder narrower than this is a point


@functools.lru_cache(maxsize=4)
def _corner_rule(radius: float) -> tuple[Array, Array]:
    """Points (P, 2) [m] and weights (P,) [m^2] integrating over one corner cut of the grown paddle:
    {(x, y) in [0, r]^2 : x^2 + y^2 > r^2}, from the face's corner (Gauss-Legendre in x, then in y
    from sqrt(r^2 - x^2) to r)."""
    u, wu = np.polynomial.legendre.leggauss(_CORNER_NODES)
    u, wu = (u + 1) / 2, wu / 2
    x = radius * u
    y0 = np.sqrt(radius**2 - x**2)
    span = radius - y0
    pts = np.stack([np.repeat(x, u.size), (y0[:, None] + span[:, None] * u[None, :]).ravel()], axis=1)
    wts = (radius * wu[:, None] * span[:, None] * wu[None, :]).ravel()
    pts.flags.writeable = False
    wts.flags.writeable = False
    return pts, wts


def paddle_probability(mean: Array, cov: Array, half: float, radius: float) -> Array:
    """P(the ball's centre at N(mean, cov) lies inside the paddle face grown by the ball's radius),
    (J,) for means (J, 2) [m] and covariances (J, 2, 2) [m^2] on the (face, side) axes.

    The grown face is the square of half-width ``half + radius`` with rounded corners (radius
    ``radius``), the set of centres within ``radius`` of the face: the evaluator's contact test at
    the crossing. The square is exact (the bivariate normal CDF at its four corners through Owen's T:
    deterministic, ~1e-15, vectorised over the nodes; scipy's ``multivariate_normal.cdf`` is a
    randomised QMC, ~1e-5 and slow per call); the four corner cuts, each (1 - pi/4) r^2 (2 % of
    the square for the default 24 mm paddle and 10 mm ball), are taken off by an 8 x 8
    Gauss-Legendre rule over each cut (the density is smooth there; ~1e-6).
    """
    reach = half + radius
    sa = np.sqrt(np.maximum(cov[:, 0, 0], _SD_FLOOR**2))
    sb = np.sqrt(np.maximum(cov[:, 1, 1], _SD_FLOOR**2))
    rho = np.clip(cov[:, 0, 1] / (sa * sb), -1 + 1e-12, 1 - 1e-12)
    a_hi, a_lo = (reach - mean[:, 0]) / sa, (-reach - mean[:, 0]) / sa
    b_hi, b_lo = (reach - mean[:, 1]) / sb, (-reach - mean[:, 1]) / sb
    p = (_bivariate_cdf(a_hi, b_hi, rho) - _bivariate_cdf(a_lo, b_hi, rho)
         - _bivariate_cdf(a_hi, b_lo, rho) + _bivariate_cdf(a_lo, b_lo, rho))
    pts, wts = _corner_rule(float(radius))
    det = (sa * sb * np.sqrt(1 - rho**2))[:, None]
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            za = (sx * (half + pts[None, :, 0]) - mean[:, :1]) / sa[:, None]
            zb = (sy * (half + pts[None, :, 1]) - mean[:, 1:]) / sb[:, None]
            quad = (za**2 - 2 * rho[:, None] * za * zb + zb**2) / (1 - rho[:, None] ** 2)
            p = p - np.sum(wts * np.exp(-0.5 * quad) / (2 * np.pi * det), axis=1)
    return np.clip(p, 0.0, 1.0)


def _bivariate_cdf(h: Array, k: Array, rho: Array) -> Array:
    """P(X <= h, Y <= k) of standard normals with correlation rho (|rho| < 1), elementwise, by Owen's T:
    Phi2 = (Phi(h) + Phi(k)) / 2 - T(h, a_h) - T(k, a_k) - beta (beta 1/2 where h k < 0)."""
    h = np.where(h == 0, 1e-12, h)
    k = np.where(k == 0, 1e-12, k)
    root = np.sqrt(1 - rho**2)
    t = owens_t(h, (k - rho * h) / (h * root)) + owens_t(k, (h - rho * k) / (k * root))
    beta = np.where(h * k < 0, 0.5, 0.0)
    return np.clip(0.5 * (ndtr(h) + ndtr(k)) - t - beta, 0.0, 1.0)


@functools.lru_cache(maxsize=1)
def _turn_grid() -> tuple[Array, Array]:
    """:func:`turn_moments`' 5 x 5 Gauss-Hermite grid (G, 2) and weights (G,), built once (read-only)."""
    z, wz = np.polynomial.hermite_e.hermegauss(5)
    wz = wz / wz.sum()
    grid = np.stack(np.meshgrid(z, z, indexing="ij"), axis=-1).reshape(-1, 2)  # (G, 2)
    wg = np.outer(wz, wz).ravel()
    grid.flags.writeable = False
    wg.flags.writeable = False
    return grid, wg


def turn_moments(e: Array, cov: Array) -> tuple[Array, Array]:
    """Mean and second moment (J,) [rad, rad^2] of the normal's angle to u_t, arcsin |e| with
    e ~ N(e_j, cov_j) (J, 2), (J, 2, 2): a 5 x 5 Gauss-Hermite grid per node."""
    grid, wg = _turn_grid()
    vals, vecs = np.linalg.eigh(cov)
    root = vecs * np.sqrt(np.maximum(vals, 0.0))[:, None, :]  # (J, 2, 2): root @ root^T = cov
    pts = e[:, None, :] + np.einsum("jab,gb->jga", root, grid)
    ang = np.arcsin(np.minimum(np.linalg.norm(pts, axis=-1), 1.0))
    return ang @ wg, (ang**2) @ wg
