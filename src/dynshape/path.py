"""A path request: the end-effector path to trace and the timing along it (docs/design.md §8, issue 25).

A :class:`PathRequest` is a curve in the task coordinates (m = 2 or 3) and a timing law, checked once
when it is built:

- the curve: a straight line (:meth:`PathRequest.line`), a circular arc in the plane of the first two
  task coordinates (:meth:`PathRequest.arc`), or a spline through points (:meth:`PathRequest.through`,
  :meth:`PathRequest.from_csv`: a C^2 cubic spline in the chord-length parameter);
- the timing law: the given times of the points (the spline is then a spline in time, at rest at both
  ends), a ``duration`` with the smooth quintic time scaling ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``
  (rest to rest: zero speed and acceleration at both ends), or a constant ``speed`` (the arm starts
  and ends moving at that speed);
- an optional start configuration (n,) [rad], which fixes where the tracer starts (it must be on the
  path's first point).

Every curve is evaluated by arc length sigma in [0, L] [m] (:meth:`PathRequest.at_length`: point and
unit tangent) and in time (:meth:`PathRequest.evaluate`: the point, velocity and acceleration, and
the arc length with its first two time derivatives). Checks with one-line errors: too few or repeated
points, a kink (consecutive chords turning more than ``max_turn``), an arc of zero radius or angle;
against an arm (:meth:`PathRequest.check_arm`): the task dimension, a point out of the arm's reach, the
start configuration off the path. A speed over the torque limits is found by the tracer
(:func:`dynshape.planning.trace.trace_path`), which knows the joint motion.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.validation import as_array, as_positive, as_vector

__all__ = ["KINDS", "MAX_TURN", "PathRequest"]

Array = NDArray[np.float64]
#: The curve kinds.
KINDS = ("line", "arc", "spline")
#: Largest turn between consecutive chords of a point path [rad] (a sharper corner is a kink that a
#: smooth joint motion cannot follow at a finite speed).
MAX_TURN = np.deg2rad(60.0)
#: Arc-length table points per chord of a spline (the arc length is integrated on it).
_TABLE = 64


@dataclass(frozen=True)
class PathRequest:
    """An end-effector path and its timing (module docs). Build it with :meth:`line`, :meth:`arc`,
    :meth:`through` or :meth:`from_csv`.

    Attributes
    ----------
    kind
        One of :data:`KINDS`.
    points
        (P, m) [m]: the two ends of a line, the points of a spline; for an arc its centre (1, m).
    radius, angles
        The arc's radius [m] and start and end angle [rad] (zero and ``(0, 0)`` for other kinds).
    times
        (P,) [s] the given times of the points (spline only), or ``None``.
    duration
        In [s] (the given or implied duration: for ``speed`` it is ``length / speed``).
    speed
        The constant speed [m/s], or ``None`` (the quintic time scaling or the given times).
    start
        The start configuration (n,) [rad], or ``None``.
    """

    kind: str
    points: Array
    duration: float
    radius: float = 0.0
    angles: tuple[float, float] = (0.0, 0.0)
    times: Array | None = None
    speed: float | None = None
    start: Array | None = None
    _spline: CubicSpline | None = field(default=None, init=False, repr=False, compare=False)
    _table: tuple[Array, Array] | None = field(default=None, init=False, repr=False, compare=False)

    # -- constructors ------------------------------------------------------------------------------
    @classmethod
    def line(cls, p0: ArrayLike, p1: ArrayLike, *, duration: float | None = None, speed: float | None = None,
             start: ArrayLike | None = None) -> PathRequest:
        """The straight line from ``p0`` to ``p1`` (m,) [m]."""
        a = as_vector("p0", p0)
        b = as_vector("p1", p1, a.size)
        if np.linalg.norm(b - a) < 1e-9:
            raise InvalidInputError(f"a line needs two distinct ends, got {a.tolist()} twice")
        return cls._make("line", np.array([a, b]), duration=duration, speed=speed, start=start)

    @classmethod
    def arc(cls, centre: ArrayLike, radius: float, a0: float, a1: float, *, duration: float | None = None,
            speed: float | None = None, start: ArrayLike | None = None) -> PathRequest:
        """The circular arc of ``radius`` [m] about ``centre`` (m,) [m] from angle ``a0`` to ``a1``
        [rad] (counter-clockwise when ``a1 > a0``), in the plane of the first two task coordinates (a
        third coordinate stays the centre's)."""
        c = as_vector("centre", centre)
        if c.size < 2:
            raise InvalidInputError(f"an arc needs at least 2 task coordinates, got a centre of {c.size}")
        r = as_positive("radius", radius)
        b0, b1 = float(as_array("a0", a0, shape=())), float(as_array("a1", a1, shape=()))
        if abs(b1 - b0) < 1e-9 or abs(b1 - b0) > 2 * np.pi + 1e-12:
            raise InvalidInputError(f"an arc's angle a1 - a0 must be non-zero and at most 360 deg, got "
                                    f"{np.rad2deg(b1 - b0):g} deg")
        return cls._make("arc", c[None, :], duration=duration, speed=speed, start=start, radius=r,
                         angles=(b0, b1))

    @classmethod
    def through(cls, points: ArrayLike, *, times: ArrayLike | None = None, duration: float | None = None,
                speed: float | None = None, start: ArrayLike | None = None,
                max_turn: float = MAX_TURN) -> PathRequest:
        """The spline through ``points`` (P, m) [m], P >= 2; with ``times`` (P,) [s] a spline in time."""
        pts = np.asarray(points, dtype=float) if not isinstance(points, np.ndarray) else points
        pts = as_array("points", pts, shape=(None, None))
        if pts.shape[0] < 2:
            raise InvalidInputError(f"a path needs at least 2 points, got {pts.shape[0]}")
        if not 2 <= pts.shape[1] <= 3:
            raise InvalidInputError(f"a path's points need 2 or 3 task coordinates, got {pts.shape[1]}")
        chords = np.diff(pts, axis=0)
        lengths = np.linalg.norm(chords, axis=1)
        if np.any(lengths < 1e-9):
            i = int(np.argmax(lengths < 1e-9))
            raise InvalidInputError(f"points {i} and {i + 1} coincide ({pts[i].tolist()}); a path's "
                                    "consecutive points must differ")
        unit = chords / lengths[:, None]
        turn = np.arccos(np.clip(np.sum(unit[1:] * unit[:-1], axis=1), -1.0, 1.0))
        if turn.size and np.max(turn) > max_turn:
            i = int(np.argmax(turn)) + 1
            raise InvalidInputError(
                f"the path turns {np.rad2deg(turn[i - 1]):.0f} deg at point {i} ({pts[i].tolist()}), a kink "
                f"the arm cannot follow; at most {np.rad2deg(max_turn):.0f} deg between consecutive "
                "segments (add points to round the corner)")
        t = None
        if times is not None:
            if duration is not None or speed is not None:
                raise InvalidInputError("give the points' times or a duration or a speed, not several")
            t = as_vector("times", times, pts.shape[0])
            if np.any(np.diff(t) <= 0):
                raise InvalidInputError("the points' times must increase strictly")
            t = t - t[0]
        return cls._make("spline", pts, duration=float(t[-1]) if t is not None else duration, speed=speed,
                         start=start, times=t)

    @classmethod
    def from_csv(cls, path: str | Path, *, duration: float | None = None, speed: float | None = None,
                 start: ArrayLike | None = None) -> PathRequest:
        """The spline through the points of a CSV file: one row per point, one column per task
        coordinate [m], and optionally a first column of times [s] named ``t`` or ``time`` in a header
        row (a first row that is not all numbers is a header)."""
        src = Path(path)
        if not src.is_file():
            raise InvalidInputError(f"path file not found: '{src}' (a CSV of points, one row per point)")
        try:
            rows = [r for r in csv.reader(src.read_text(encoding="utf-8").splitlines()) if r and any(r)]
        except (UnicodeDecodeError, csv.Error) as exc:
            raise InvalidInputError(f"'{src}' is not a CSV text file: {exc}") from None
        header: list[str] | None = None
        if rows and not _numeric(rows[0]):
            header, rows = [h.strip().lower() for h in rows[0]], rows[1:]
        try:
            table = np.array([[float(x) for x in r] for r in rows], dtype=float)
        except ValueError:
            bad = next(i for i, r in enumerate(rows) if not _numeric(r))
            raise InvalidInputError(f"'{src}' row {bad + 1 + (header is not None)} is not all numbers: "
                                    f"{rows[bad]}") from None
        if table.ndim != 2 or table.size == 0 or len({len(r) for r in rows}) != 1:
            raise InvalidInputError(f"'{src}' needs rows of equal length, one per point")
        timed = header is not None and header[0] in ("t", "time")
        pts, times = (table[:, 1:], table[:, 0]) if timed else (table, None)
        try:
            return cls.through(pts, times=times, duration=duration, speed=speed, start=start)
        except InvalidInputError as exc:
            raise InvalidInputError(f"'{src}': {exc}") from None

    @classmethod
    def _make(cls, kind: str, points: Array, *, duration: float | None, speed: float | None,
              start: ArrayLike | None, radius: float = 0.0, angles: tuple[float, float] = (0.0, 0.0),
              times: Array | None = None) -> PathRequest:
        if times is None and (duration is None) == (speed is None):
            raise InvalidInputError("give the path's timing: a duration or a speed (one of them)")
        q0 = None if start is None else as_vector("start", start)
        req = cls(kind=kind, points=points, duration=1.0, radius=radius, angles=angles, times=times,
                  speed=None if speed is None else as_positive("speed", speed), start=q0)
        if kind == "spline":
            req._build_spline()
        T = (req.length / req.speed if req.speed is not None
             else as_positive("duration", duration if times is None else float(times[-1])))
        object.__setattr__(req, "duration", float(T))
        return req

    def _build_spline(self) -> None:
        pts = self.points
        if self.times is not None:
            spline = CubicSpline(self.times, pts, bc_type="clamped")
            u = np.linspace(0.0, self.times[-1], _TABLE * len(pts))
            speed = np.linalg.norm(spline(u, 1), axis=1)
        else:
            u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
            spline = CubicSpline(u, pts, bc_type="natural")
            u = np.linspace(0.0, u[-1], _TABLE * len(pts))
            speed = np.linalg.norm(spline(u, 1), axis=1)
        sigma = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
        object.__setattr__(self, "_spline", spline)
        object.__setattr__(self, "_table", (u, sigma))

    # -- geometry ----------------------------------------------------------------------------------
    @property
    def m(self) -> int:
        """Number of task coordinates."""
        return int(self.points.shape[1])

    @property
    def length(self) -> float:
        """The path's length L [m]."""
        if self.kind == "line":
            return float(np.linalg.norm(self.points[1] - self.points[0]))
        if self.kind == "arc":
            return float(self.radius * abs(self.angles[1] - self.angles[0]))
        assert self._table is not None
        return float(self._table[1][-1])

    @property
    def timing(self) -> str:
        """``'times'``, ``'duration'`` (the quintic time scaling) or ``'speed'``."""
        return "times" if self.times is not None else "speed" if self.speed is not None else "duration"

    def _param(self, sigma: Array) -> Array:
        """The spline's own parameter (chord length or time) at arc lengths ``sigma``."""
        assert self._table is not None
        u, s = self._table
        return np.interp(sigma, s, u)

    def _curve(self, u: Array) -> tuple[Array, Array, Array]:
        """(point, d/du, d^2/du^2), each (K, m), at the curve's own parameter ``u`` (K,) (arc length
        for a line and an arc)."""
        if self.kind == "line":
            d = (self.points[1] - self.points[0]) / self.length
            return self.points[0] + u[:, None] * d, np.broadcast_to(d, (u.size, self.m)).copy(), \
                np.zeros((u.size, self.m))
        if self.kind == "arc":
            a0, a1 = self.angles
            sgn = 1.0 if a1 > a0 else -1.0
            a = a0 + sgn * u / self.radius
            c, s = np.cos(a), np.sin(a)
            p = np.repeat(self.points, u.size, axis=0)
            p[:, 0] += self.radius * c
            p[:, 1] += self.radius * s
            d1, d2 = np.zeros((u.size, self.m)), np.zeros((u.size, self.m))
            d1[:, 0], d1[:, 1] = -sgn * s, sgn * c
            d2[:, 0], d2[:, 1] = -c / self.radius, -s / self.radius
            return p, d1, d2
        assert self._spline is not None
        return self._spline(u), self._spline(u, 1), self._spline(u, 2)

    def at_length(self, sigma: ArrayLike) -> tuple[Array, Array]:
        """(point (K, m) [m], unit tangent (K, m)) at arc lengths ``sigma`` (K,) [m] in [0, L]."""
        s = np.clip(np.atleast_1d(np.asarray(sigma, dtype=float)), 0.0, self.length)
        u = s if self.kind != "spline" else self._param(s)
        p, d1, _ = self._curve(u)
        norm = np.linalg.norm(d1, axis=1)
        if self.times is not None:  # a spline in time is at rest at its ends: the tangent's limit
            rest = norm < 1e-12
            if np.any(rest):
                d1[rest] = self._spline(u[rest], 2)
                norm = np.linalg.norm(d1, axis=1)
        return p, d1 / norm[:, None]

    # -- timing ------------------------------------------------------------------------------------
    def _scaling(self, t: Array) -> tuple[Array, Array, Array]:
        """(sigma, sigma', sigma'') at times ``t`` for the duration and speed laws."""
        L, T = self.length, self.duration
        if self.speed is not None:
            return self.speed * t, np.full(t.shape, self.speed), np.zeros(t.shape)
        x = t / T
        s = x**3 * (10 - 15 * x + 6 * x * x)
        ds = 30 * x * x * (1 - x) ** 2 / T
        dds = 60 * x * (1 - x) * (1 - 2 * x) / T**2
        return L * s, L * ds, L * dds

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array, Array]:
        """(point, velocity, acceleration) (K, m) [m, m/s, m/s^2] and the arc length with its first
        two time derivatives (K, 3) [m, m/s, m/s^2] at times ``t`` (K,) [s] in [0, duration]."""
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        if self.times is not None:
            assert self._spline is not None and self._table is not None
            p, v, a = self._spline(tt), self._spline(tt, 1), self._spline(tt, 2)
            speed = np.linalg.norm(v, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                dspeed = np.where(speed > 1e-12, np.sum(v * a, axis=1) / speed, np.linalg.norm(a, axis=1))
            sigma = np.interp(tt, *self._table)
            return p, v, a, np.stack([sigma, speed, dspeed], axis=1)
        s, ds, dds = self._scaling(tt)
        if self.kind == "spline":
            assert self._table is not None
            u_tab, s_tab = self._table
            u = np.interp(s, s_tab, u_tab)
            p, g1, g2 = self._curve(u)
            norm = np.linalg.norm(g1, axis=1)  # du/dsigma = 1 / |g'|, d2u/dsigma2 = -(g'.g'') / |g'|^4
            du = 1.0 / norm
            ddu = -np.sum(g1 * g2, axis=1) / norm**4
            ud, udd = du * ds, ddu * ds**2 + du * dds
        else:
            p, g1, g2 = self._curve(s)
            ud, udd = ds, dds
        v = g1 * ud[:, None]
        a = g2 * (ud**2)[:, None] + g1 * udd[:, None]
        return p, v, a, np.stack([s, ds, dds], axis=1)

    # -- checks against an arm -----------------------------------------------------------------------
    def check_arm(self, arm: Arm, *, tol: float = 1e-4) -> None:
        """Raise ``InvalidInputError`` if the path cannot be for ``arm``: another task dimension, a point
        beyond the arm's reach, a start configuration of the wrong size, outside the limits, or more
        than ``tol`` [m] off the path's first point."""
        if arm.m != self.m:
            raise InvalidInputError(f"the path has {self.m} task coordinates, the arm's task has {arm.m} "
                                    f"(axes {''.join('xyz'[a] for a in arm.task_axes)})")
        base, reach = arm.reach()
        sigma = np.linspace(0.0, self.length, 201)
        p, _ = self.at_length(sigma)
        dist = np.linalg.norm(p - base, axis=1)
        if np.max(dist) > reach:
            k = int(np.argmax(dist))
            raise InvalidInputError(f"the path point {np.round(p[k], 4).tolist()} m (at {sigma[k]:.3f} m "
                                    f"along it) is {dist[k]:.3f} m from the arm's base, beyond its reach of "
                                    f"{reach:.3f} m")
        if self.start is not None:
            q0 = arm.check_q(self.start, "start")
            if not arm.within_limits(q0):
                raise InvalidInputError("the start configuration is outside the joint limits")
            off = float(np.linalg.norm(arm.position(q0) - p[0]))
            if off > tol:
                raise InvalidInputError(f"the start configuration puts the task point {1e3 * off:.1f} mm off "
                                        f"the path's first point {np.round(p[0], 4).tolist()} m")

    def describe(self) -> str:
        """One line: the curve, its length and the timing."""
        timing = ("at the given times" if self.times is not None else f"at {self.speed:g} m/s"
                  if self.speed is not None else "rest to rest (quintic time scaling)")
        return f"{self.kind} of {self.length:.3f} m in {self.duration:.3f} s, {timing}"


def _numeric(row: list[str]) -> bool:
    try:
        [float(x) for x in row]
    except ValueError:
        return False
    return True
