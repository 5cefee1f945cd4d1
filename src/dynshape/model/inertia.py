"""The arm's inertial parameters: each moving body's, and the largest inertia each joint sees.

Units: [kg], [m], [kg m^2].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

__all__ = ["LinkParameters", "diagonal_maxima", "link_parameters"]

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

#: :func:`diagonal_maxima` by (model text, samples, seed).
_MAXIMA: dict[tuple[str, int, int], Vector] = {}


@dataclass(frozen=True)
class LinkParameters:
    """Inertial parameters of the body that one joint moves.

    Attributes: ``joint`` name, ``mass`` in [kg], ``com`` (3,) in [m] in the joint frame,
    ``inertia`` (3, 3) about the centre of mass in [kg m^2], and ``offset`` (3,) in [m], the
    joint's origin in its parent joint's frame (the previous link's length for a planar chain).
    """

    joint: str
    mass: float
    com: Vector
    inertia: Matrix
    offset: Vector


def link_parameters(model: pin.Model) -> tuple[LinkParameters, ...]:
    """The inertial parameters of each moving body of ``model``, in joint order."""
    out = []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        out.append(
            LinkParameters(
                joint=model.names[j],
                mass=float(inertia.mass),
                com=np.array(inertia.lever, dtype=float),
                inertia=np.array(inertia.inertia, dtype=float),
                offset=np.array(model.jointPlacements[j].translation, dtype=float),
            )
        )
    return tuple(out)


def diagonal_maxima(key: str, mass_matrix: Callable[[Vector], Matrix], lower: Vector, upper: Vector, *,
                    samples: int, seed: int) -> Vector:
    """Largest value of each diagonal element of ``mass_matrix(q)`` over the box ``[lower, upper]``
    (clipped to ±pi) (n,) in [kg m^2].

    A seeded sample of the box, then a bounded local refinement from the best sample of each
    element. Computed once per ``key`` (the model's text), ``samples`` and ``seed``.
    """
    cache = (key, int(samples), int(seed))
    if cache not in _MAXIMA:
        if len(_MAXIMA) > 64:
            _MAXIMA.clear()
        _MAXIMA[cache] = _diagonal_maxima(mass_matrix, lower, upper, int(samples), int(seed))
    return _MAXIMA[cache].copy()


def _diagonal_maxima(mass_matrix: Callable[[Vector], Matrix], lower: Vector, upper: Vector, samples: int,
                     seed: int) -> Vector:
    from scipy.optimize import minimize

    n = len(lower)
    lo = np.maximum(lower, -np.pi)
    hi = np.minimum(upper, np.pi)
    rng = np.random.default_rng(seed)
    qs = rng.uniform(lo, hi, size=(samples, n))
    qs = np.vstack([qs, np.clip(np.zeros(n), lo, hi)])
    diag = np.array([np.diag(mass_matrix(q)) for q in qs])
    out = np.empty(n)
    for i in range(n):
        start = qs[int(np.argmax(diag[:, i]))]
        res = minimize(
            lambda x, i=i: -mass_matrix(x)[i, i],
            start,
            bounds=list(zip(lo, hi)),
            method="L-BFGS-B",
        )
        out[i] = max(float(diag[:, i].max()), float(-res.fun))
    return out
