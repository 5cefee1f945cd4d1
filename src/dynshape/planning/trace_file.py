"""A traced path's file: the NPZ layout of a plan (docs/design.md §5) plus the path (issue 25).

:class:`TraceFile` gives :class:`~dynshape.planning.trace.PathTrace` its ``save`` and ``load``. Keys:
the motion as a plan's, ``t`` (K,), ``q``, ``qd``, ``qdd``, ``tau``, ``tau_hold`` (K, n),
``control_period``, ``joint_names`` (n,); what the trace achieves, ``name`` (the method), ``p``,
``tangent``, ``u_max`` (K, m), ``arc_length``, ``alignment``, ``predicted_across``,
``predicted_along`` (K,), ``predicted_covariance`` (K, m, m), ``trace_scalars`` (free joint,
tracking error [m], planning time [s]);
the path, ``path_kind``, ``path_points`` (P, m), ``path_scalars`` (duration [s], speed [m/s] or NaN,
radius [m], start and end angle [rad]), ``path_times`` (P,) where the points' times were given and
``path_start`` (n,) where a start configuration was; and the arm, the ``arm_*`` keys of a plan.
No pickles; written atomically (:func:`dynshape.fileio.atomic_write`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from dynshape.errors import InvalidInputError
from dynshape.fileio import atomic_write
from dynshape.motion import SampledMotion
from dynshape.path import PathRequest
from dynshape.planning.arm_record import arm_arrays
from dynshape.planning.plan_file import _arm, _NpzReader, _open

__all__ = ["TraceFile"]

T = TypeVar("T", bound="TraceFile")
_MOTION = ("t", "q", "qd", "qdd", "tau", "tau_hold")
_PER_SAMPLE = ("p", "tangent", "u_max")
_SCALARS = ("arc_length", "alignment", "predicted_across", "predicted_along")


class TraceFile:
    """:meth:`save` and :meth:`load` of a :class:`~dynshape.planning.trace.PathTrace` (a mixin)."""

    def save(self, path: str | Path) -> Path:
        """Write the NPZ (module docs) atomically; returns the path."""
        tr: Any = self
        out: dict[str, Any] = {name: getattr(tr.nominal, name) for name in _MOTION}
        out.update({name: getattr(tr, name) for name in _PER_SAMPLE + _SCALARS})
        out["predicted_covariance"] = tr.predicted_covariance
        pr = tr.path
        out.update(control_period=np.array(tr.nominal.control_period), joint_names=np.array(tr.joint_names),
                   name=np.array(tr.method),
                   trace_scalars=np.array([tr.free_joint, tr.tracking_error, tr.seconds], dtype=float),
                   path_kind=np.array(pr.kind), path_points=pr.points,
                   path_scalars=np.array([pr.duration, np.nan if pr.speed is None else pr.speed, pr.radius,
                                          *pr.angles]))
        if pr.times is not None:
            out["path_times"] = pr.times
        if pr.start is not None:
            out["path_start"] = pr.start
        if tr.arm is not None:
            out.update(arm_arrays(tr.arm, tr.nominal.q.shape[1]))
        return atomic_write(path, lambda fh: np.savez(fh, **out))

    @classmethod
    def load(cls: type[T], path: str | Path) -> T:
        """Read a file written by :meth:`save`; every key checked (shape, finite values).

        Raises
        ------
        InvalidInputError
            A missing or damaged file, a missing key, an array of the wrong shape.
        """
        src, z = _open(path)
        with z:
            r = _NpzReader(src, z)
            names = r.text("joint_names", vector=True)
            n = len(names)
            t = r.array("t", (None,))
            k = t.size
            try:
                nominal = SampledMotion(control_period=float(r.array("control_period", ())), t=t,
                                        **{name: r.array(name, (k, n)) for name in _MOTION[1:]})
                points = r.array("path_points", (None, None))
                m = points.shape[1]
                path_req = _path(r, points)
                free, err, seconds = r.array("trace_scalars", (3,))
                arm = _arm(r, m) if r.has("arm_urdf_text") else None
                return cls(method=r.text("name"), joint_names=names, nominal=nominal, path=path_req,  # type: ignore[call-arg]
                           **{name: r.array(name, (k, m)) for name in _PER_SAMPLE},
                           **{name: r.array(name, (k,), finite=False) for name in _SCALARS},
                           predicted_covariance=r.array("predicted_covariance", (k, m, m), finite=False),
                           free_joint=int(free), tracking_error=float(err), seconds=float(seconds), arm=arm)
            except InvalidInputError as exc:
                msg = str(exc)
                raise InvalidInputError(msg if msg.startswith(f"'{src}'") else
                                        f"'{src}' is not a valid trace: {msg}") from None


def _path(r: _NpzReader, points: np.ndarray) -> PathRequest:
    duration, speed, radius, a0, a1 = r.array("path_scalars", (5,), finite=False)
    kind = r.text("path_kind")
    start = r.array("path_start", (None,)) if r.has("path_start") else None
    timing: dict[str, Any] = {"speed": float(speed)} if np.isfinite(speed) else {"duration": float(duration)}
    if kind == "line":
        return PathRequest.line(points[0], points[-1], start=start, **timing)
    if kind == "arc":
        return PathRequest.arc(points[0], float(radius), float(a0), float(a1), start=start, **timing)
    if kind == "spline":
        if r.has("path_times"):
            return PathRequest.through(points, times=r.array("path_times", (points.shape[0],)), start=start)
        return PathRequest.through(points, start=start, **timing)
    raise InvalidInputError(f"`path_kind` must be line, arc or spline, got {kind!r}")
