"""The task planner's swing: the boundary quintic plus a B-spline that vanishes at both ends.

A :class:`ShapedSwing` runs from a start state ``(q0, qd0)`` (at rest acceleration) to a hitting
state ``(q_h, qd_h, qdd_h)`` in ``T`` seconds:

    q(t) = quintic(t) + sum_j B_j(t / T) c_j

The quintic meets the six boundary values; the perturbation is a clamped degree-5 B-spline on the
normalised time s = t / T with ``knots`` uniform interior knots whose first three and last three
coefficients are zero, so that it and its first two derivatives vanish at both ends: the boundary
states stay exactly the quintic's. That leaves ``knots`` free coefficients per joint (``c`` is
(knots, n) [rad]), the shape the planner searches (docs/design.md §8: four interior knots get
almost as far as six).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline

from dynshape.errors import InvalidInputError
from dynshape.trajectory import JointTrajectory, QuinticTrajectory
from dynshape.validation import as_array, as_count, as_positive, as_vector

__all__ = ["DEGREE", "ShapedSwing", "swing_knots"]

Array = NDArray[np.float64]
#: Degree of the perturbation's B-spline: its value and first two derivatives vanish at both ends
#: when its first and last three coefficients are zero.
DEGREE = 5


def swing_knots(knots: int) -> Array:
    """The clamped knot vector on [0, 1] with ``knots`` uniform interior knots."""
    count = as_count("knots", knots, minimum=1, maximum=32)
    inner = np.linspace(0.0, 1.0, count + 2)[1:-1]
    return np.concatenate([np.zeros(DEGREE + 1), inner, np.ones(DEGREE + 1)])


@dataclass(frozen=True)
class ShapedSwing(JointTrajectory):
    """The boundary quintic from ``(q0, qd0)`` to ``(q_hit, qd_hit, qdd_hit)`` in ``duration`` [s]
    plus the B-spline perturbation ``shape`` (knots, n) [rad] (module docs). Starts at t = 0 with
    zero acceleration."""

    q0: Array
    qd0: Array
    q_hit: Array
    qd_hit: Array
    qdd_hit: Array
    duration_s: float
    shape: Array
    _quintic: QuinticTrajectory = field(init=False, repr=False, compare=False)
    _spline: BSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        q0 = as_vector("q0", self.q0)
        n = q0.size
        values = {name: as_vector(name, getattr(self, name), n)
                  for name in ("qd0", "q_hit", "qd_hit", "qdd_hit")}
        T = as_positive("duration_s", self.duration_s)
        shape = as_array("shape", self.shape, shape=(None, n))
        if shape.shape[0] < 1:
            raise InvalidInputError("`shape` needs at least one interior knot (one row per knot)")
        for name, value in (("q0", q0), *values.items(), ("duration_s", T), ("shape", shape)):
            object.__setattr__(self, name, value)
        quintic = QuinticTrajectory.from_boundary(q0, values["q_hit"], T, qd0=values["qd0"],
                                                  qdf=values["qd_hit"], qddf=values["qdd_hit"])
        pad = np.zeros((3, n))
        spline = BSpline(swing_knots(shape.shape[0]), np.vstack([pad, shape, pad]), DEGREE)
        object.__setattr__(self, "_quintic", quintic)
        object.__setattr__(self, "_spline", spline)

    @classmethod
    def from_quintic(cls, q0: ArrayLike, qd0: ArrayLike, q_hit: ArrayLike, qd_hit: ArrayLike,
                     qdd_hit: ArrayLike, duration: float, knots: int) -> ShapedSwing:
        """The plain boundary quintic (a zero perturbation on ``knots`` interior knots)."""
        n = np.asarray(q0).size
        return cls(q0=np.asarray(q0, float), qd0=np.asarray(qd0, float), q_hit=np.asarray(q_hit, float),
                   qd_hit=np.asarray(qd_hit, float), qdd_hit=np.asarray(qdd_hit, float),
                   duration_s=float(duration), shape=np.zeros((as_count("knots", knots), n)))

    @property
    def t_start(self) -> float:  # type: ignore[override]
        return 0.0

    @property
    def t_end(self) -> float:  # type: ignore[override]
        return self.duration_s

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.q0.size)

    @property
    def knots(self) -> int:
        """The number of interior knots of the perturbation."""
        return int(self.shape.shape[0])

    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        q, qd, qdd = self._quintic._evaluate(t)
        T = self.duration_s
        s = np.clip(t / T, 0.0, 1.0)
        sp = self._spline
        return q + sp(s), qd + sp(s, 1) / T, qdd + sp(s, 2) / T**2
