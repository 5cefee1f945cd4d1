"""Joint trajectories: values that give q, q' and q'' at any time in their domain.

The planner and the simulator both consume these. Every kind derives from
:class:`JointTrajectory`.

Extension contract
------------------
A subclass sets ``t_start`` and ``t_end`` (in [s]) and ``n`` (number of joints), and implements
``_evaluate(t)`` for a validated 1-D array of times ``t`` (K,) inside the domain, returning
``(q, qd, qdd)``, each (K, n) in [rad], [rad/s], [rad/s^2]. The public :meth:`~JointTrajectory.evaluate`
validates the times and wraps the result.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from dynshape.errors import InvalidInputError
from dynshape.validation import as_array, as_positive, as_vector

__all__ = [
    "ConcatenatedTrajectory",
    "CubicSplineTrajectory",
    "JointTrajectory",
    "QuinticTrajectory",
    "SampledTrajectory",
    "TrajectorySample",
    "sample_times",
]

Array = NDArray[np.float64]
_TIME_TOL = 1e-9


@dataclass(frozen=True)
class TrajectorySample:
    """A trajectory sampled at times ``t`` (K,) [s]: ``q``, ``qd``, ``qdd`` each (K, n)."""

    t: Array
    q: Array
    qd: Array
    qdd: Array

    def __post_init__(self) -> None:
        k = self.t.shape[0]
        for name in ("q", "qd", "qdd"):
            arr = getattr(self, name)
            if arr.ndim != 2 or arr.shape[0] != k:
                raise InvalidInputError(f"`{name}` must have shape ({k}, n), got {arr.shape}")


def sample_times(t_start: float, t_end: float, dt: float) -> Array:
    """Times from ``t_start`` to ``t_end`` inclusive on a grid of step ``dt`` [s].

    The last point is ``t_end`` itself when the duration is not a whole number of steps.
    """
    step = as_positive("dt", dt)
    count = int(np.floor((t_end - t_start) / step + 1e-9))
    t = t_start + step * np.arange(count + 1)
    if t_end - t[-1] > 1e-9 * max(1.0, step):
        t = np.append(t, t_end)
    return t


class JointTrajectory(ABC):
    """A joint-space trajectory over ``[t_start, t_end]`` (see the module's extension contract)."""

    t_start: float
    t_end: float
    n: int

    @property
    def duration(self) -> float:
        """Length of the domain in [s]."""
        return self.t_end - self.t_start

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """q, q', q'' at the times ``t`` (scalar or (K,)) [s], which must lie in the domain."""
        ta = as_array("t", np.ravel(t), shape=(None,))
        if ta.size and (ta.min() < self.t_start - _TIME_TOL or ta.max() > self.t_end + _TIME_TOL):
            raise InvalidInputError(
                f"`t` must lie in [{self.t_start:g}, {self.t_end:g}] s, got "
                f"[{ta.min():g}, {ta.max():g}] s"
            )
        q, qd, qdd = self._evaluate(np.clip(ta, self.t_start, self.t_end))
        return TrajectorySample(t=ta, q=q, qd=qd, qdd=qdd)

    def sample(self, dt: float) -> TrajectorySample:
        """The trajectory on the grid ``t_start, t_start + dt, ..., t_end`` (see :func:`sample_times`)."""
        return self.evaluate(sample_times(self.t_start, self.t_end, dt))

    @abstractmethod
    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        """(q, qd, qdd), each (K, n), at validated times ``t`` (K,) inside the domain."""


@dataclass(frozen=True)
class QuinticTrajectory(JointTrajectory):
    """A quintic polynomial per joint between two boundary states.

    Build it with :meth:`from_boundary`. ``coefficients`` (6, n) are in the normalised time
    ``s = (t - t_start)``, lowest power first.
    """

    t_start: float
    t_end: float
    coefficients: Array

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.coefficients.shape[1])

    @classmethod
    def from_boundary(
        cls,
        q0: ArrayLike,
        qf: ArrayLike,
        duration: float,
        *,
        qd0: ArrayLike | None = None,
        qdf: ArrayLike | None = None,
        qdd0: ArrayLike | None = None,
        qddf: ArrayLike | None = None,
        t_start: float = 0.0,
    ) -> QuinticTrajectory:
        """The quintic from ``q0`` to ``qf`` (n,) [rad] in ``duration`` [s].

        Boundary velocities [rad/s] and accelerations [rad/s^2] default to zero (rest to rest).
        """
        a = as_vector("q0", q0)
        n = a.size
        b = as_vector("qf", qf, n)
        tf = as_positive("duration", duration)
        zero = np.zeros(n)
        v0 = zero if qd0 is None else as_vector("qd0", qd0, n)
        v1 = zero if qdf is None else as_vector("qdf", qdf, n)
        a0 = zero if qdd0 is None else as_vector("qdd0", qdd0, n)
        a1 = zero if qddf is None else as_vector("qddf", qddf, n)
        mat = np.array(
            [
                [1, 0, 0, 0, 0, 0],
                [0, 1, 0, 0, 0, 0],
                [0, 0, 2, 0, 0, 0],
                [1, tf, tf**2, tf**3, tf**4, tf**5],
                [0, 1, 2 * tf, 3 * tf**2, 4 * tf**3, 5 * tf**4],
                [0, 0, 2, 6 * tf, 12 * tf**2, 20 * tf**3],
            ]
        )
        rhs = np.vstack([a, v0, a0, b, v1, a1])
        coeffs = np.linalg.solve(mat, rhs)
        return cls(t_start=float(t_start), t_end=float(t_start) + tf, coefficients=coeffs)

    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        s = (t - self.t_start)[:, None]
        c = self.coefficients
        powers = np.hstack([s**k for k in range(6)])
        q = powers @ c
        qd = powers[:, :5] @ (c[1:] * np.arange(1, 6)[:, None])
        qdd = powers[:, :4] @ (c[2:] * (np.arange(2, 6) * np.arange(1, 5))[:, None])
        return q, qd, qdd


@dataclass(frozen=True)
class CubicSplineTrajectory(JointTrajectory):
    """A clamped cubic spline through via configurations (SciPy ``CubicSpline``).

    ``times`` (K,) strictly increasing [s], ``via`` (K, n) [rad], boundary velocities ``qd_start``
    and ``qd_end`` (n,) [rad/s].
    """

    times: Array
    via: Array
    qd_start: Array
    qd_end: Array
    _spline: CubicSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        times = as_vector("times", self.times)
        if times.size < 2 or np.any(np.diff(times) <= 0):
            raise InvalidInputError(
                f"`times` must be a strictly increasing sequence of at least 2 values, got {times}"
            )
        via = as_array("via", self.via, shape=(times.size, None))
        n = via.shape[1]
        v0 = as_vector("qd_start", self.qd_start, n)
        v1 = as_vector("qd_end", self.qd_end, n)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "via", via)
        object.__setattr__(self, "qd_start", v0)
        object.__setattr__(self, "qd_end", v1)
        object.__setattr__(self, "_spline", CubicSpline(times, via, bc_type=((1, v0), (1, v1))))

    @classmethod
    def through(
        cls, times: ArrayLike, via: ArrayLike, qd_start: ArrayLike, qd_end: ArrayLike
    ) -> CubicSplineTrajectory:
        """The clamped spline through ``via`` (K, n) at ``times`` (K,)."""
        return cls(
            times=np.asarray(times, float), via=np.asarray(via, float),
            qd_start=np.asarray(qd_start, float), qd_end=np.asarray(qd_end, float),
        )

    @property
    def t_start(self) -> float:  # type: ignore[override]
        return float(self.times[0])

    @property
    def t_end(self) -> float:  # type: ignore[override]
        return float(self.times[-1])

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.via.shape[1])

    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        sp = self._spline
        return sp(t), sp(t, 1), sp(t, 2)


@dataclass(frozen=True)
class SampledTrajectory(JointTrajectory):
    """A trajectory known at samples: ``t`` (K,) [s], ``q``, ``qd``, ``qdd`` (K, n).

    Between samples q is the cubic Hermite interpolant of (q, q'), q' its derivative, and q''
    is interpolated linearly. Used for integrated motions such as braking.
    """

    t: Array
    q: Array
    qd: Array
    qdd: Array
    _hermite: CubicHermiteSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = as_vector("t", self.t)
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise InvalidInputError("`t` must be strictly increasing with at least 2 samples")
        q = as_array("q", self.q, shape=(t.size, None))
        qd = as_array("qd", self.qd, shape=q.shape)
        qdd = as_array("qdd", self.qdd, shape=q.shape)
        for name, arr in (("t", t), ("q", q), ("qd", qd), ("qdd", qdd)):
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_hermite", CubicHermiteSpline(t, q, qd))

    @property
    def t_start(self) -> float:  # type: ignore[override]
        return float(self.t[0])

    @property
    def t_end(self) -> float:  # type: ignore[override]
        return float(self.t[-1])

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.q.shape[1])

    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        h = self._hermite
        qdd = np.column_stack([np.interp(t, self.t, self.qdd[:, j]) for j in range(self.n)])
        return h(t), h(t, 1), qdd


@dataclass(frozen=True)
class ConcatenatedTrajectory(JointTrajectory):
    """Trajectories played one after another; each must start where the previous one ended.

    At a shared boundary time the later piece is used.
    """

    pieces: tuple[JointTrajectory, ...]

    def __post_init__(self) -> None:
        if not self.pieces:
            raise InvalidInputError("`pieces` must hold at least one trajectory")
        for a, b in zip(self.pieces, self.pieces[1:]):
            if abs(a.t_end - b.t_start) > 1e-9 or a.n != b.n:
                raise InvalidInputError(
                    f"pieces must join: one ends at {a.t_end:g} s (n={a.n}), "
                    f"the next starts at {b.t_start:g} s (n={b.n})"
                )
        object.__setattr__(self, "pieces", tuple(self.pieces))

    @classmethod
    def of(cls, pieces: Sequence[JointTrajectory]) -> ConcatenatedTrajectory:
        """Concatenate ``pieces`` in order."""
        return cls(pieces=tuple(pieces))

    @property
    def t_start(self) -> float:  # type: ignore[override]
        return self.pieces[0].t_start

    @property
    def t_end(self) -> float:  # type: ignore[override]
        return self.pieces[-1].t_end

    @property
    def n(self) -> int:  # type: ignore[override]
        return self.pieces[0].n

    def _evaluate(self, t: Array) -> tuple[Array, Array, Array]:
        starts = np.array([p.t_start for p in self.pieces])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        q = np.empty((t.size, self.n))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        for i, piece in enumerate(self.pieces):
            sel = which == i
            if np.any(sel):
                ts = np.clip(t[sel], piece.t_start, piece.t_end)
                q[sel], qd[sel], qdd[sel] = piece._evaluate(ts)
        return q, qd, qdd
