"""A plan as a ROS ``trajectory_msgs/JointTrajectory`` message, written and read as JSON.

The message layout (ROS 2 field names; ``header`` is optional when read)::

    JointTrajectory
      header:       {stamp: {sec: int32, nanosec: uint32}, frame_id: string}
      joint_names:  string[n]
      points:       JointTrajectoryPoint[K]
        positions:       float64[n]   [rad]
        velocities:      float64[n]   [rad/s]
        accelerations:   float64[n]   [rad/s^2]
        effort:          float64[n]   [N m]
        time_from_start: {sec: int32, nanosec: uint32}

One point per control period of the plan: the sampled motion, and as ``effort`` the torque to hold
over that period (``tau_hold``, zero-order hold). ``time_from_start`` counts from the plan's first
sample, in whole nanoseconds. The header's stamp is zero ("start when received") and ``frame_id``
empty. Floats are written with Python's shortest round-trip representation, so reading a file back
gives the plan's numbers bit for bit.

A plan exported for a declared controller target (:func:`~dynshape.planning.export_target.export_target`,
``dynshape plan --ros-target``) carries, beside the message's fields, a top-level ``controller``
object (the target, its command interfaces, the gains, the torque rate and the hold checks, their
flags; docs/guide/export.md), and its ``effort`` is the target's (Franka FCI: gravity and friction
removed). It is not a field of the ROS message: strip it before publishing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError
from dynshape.fileio import atomic_write
from dynshape.motion import SampledMotion

__all__ = ["POINT_ARRAYS", "NamedMotion", "RosJointTrajectory", "joint_trajectory"]

Array = NDArray[np.float64]
#: The float64[] fields of a ``JointTrajectoryPoint``, in the message's order.
POINT_ARRAYS = ("positions", "velocities", "accelerations", "effort")
_NS = 1_000_000_000
_INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class RosJointTrajectory:
    """The content of a ``JointTrajectory`` message as arrays.

    Attributes
    ----------
    joint_names
        Joint order of every (K, n) array.
    time_ns
        ``time_from_start`` of each point (K,) in [ns], strictly increasing, non-negative.
    positions, velocities, accelerations, effort
        Per point (K, n), in [rad], [rad/s], [rad/s^2], [N m].
    frame_id
        The header's ``frame_id`` (empty by default).
    controller
        The declared controller target (:meth:`ExportTarget.summary
        <dynshape.planning.export_target.ExportTarget.summary>`), or ``None`` (a plain message).
    """

    joint_names: tuple[str, ...]
    time_ns: NDArray[np.int64]
    positions: Array
    velocities: Array
    accelerations: Array
    effort: Array
    frame_id: str = ""
    controller: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        k, n = self.time_ns.shape[0] if self.time_ns.ndim == 1 else -1, len(self.joint_names)
        if self.time_ns.ndim != 1 or k < 1:
            raise InvalidInputError(f"`time_ns` must be a non-empty vector, got shape {self.time_ns.shape}")
        for name in POINT_ARRAYS:
            arr = getattr(self, name)
            if arr.shape != (k, n):
                raise InvalidInputError(f"`{name}` must have shape ({k}, {n}), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"`{name}` must be finite (no NaN or inf)")
        if self.time_ns[0] < 0 or np.any(np.diff(self.time_ns) <= 0):
            raise InvalidInputError("`time_ns` must be non-negative and strictly increasing")

    @property
    def t(self) -> Array:
        """``time_from_start`` of each point (K,) in [s]."""
        return self.time_ns.astype(np.float64) / _NS

    # -- the message -----------------------------------------------------------------------------
    def to_message(self) -> dict[str, Any]:
        """The message as a dict of plain Python values (lists, ints, floats, strings)."""
        rows = {name: getattr(self, name).tolist() for name in POINT_ARRAYS}
        points = [
            {**{name: rows[name][i] for name in POINT_ARRAYS},
             "time_from_start": {"sec": int(ns // _NS), "nanosec": int(ns % _NS)}}
            for i, ns in enumerate(self.time_ns.tolist())
        ]
        message = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": self.frame_id},
                   "joint_names": list(self.joint_names), "points": points}
        return message if self.controller is None else message | {"controller": self.controller}

    @classmethod
    def from_message(cls, message: Any, *, source: str = "message") -> RosJointTrajectory:
        """Read a message dict (as :meth:`to_message` makes it), checking its layout.

        Every point needs all four arrays with one entry per joint, finite, and a
        ``time_from_start`` with integer ``sec`` and ``nanosec`` in [0, 1e9), strictly increasing.

        Raises
        ------
        InvalidInputError
            Naming ``source`` and the first field that is missing or wrong.
        """
        def bad(what: str) -> InvalidInputError:
            return InvalidInputError(f"{source} is not a JointTrajectory: {what}")

        if not isinstance(message, dict):
            raise bad(f"the top level must be an object, got {type(message).__name__}")
        unknown = sorted(set(message) - {"header", "joint_names", "points", "controller"})
        if unknown:
            raise bad(f"unknown field(s) {', '.join(unknown)} (allowed: header, joint_names, points, and "
                      "dynshape's controller)")
        controller = message.get("controller")
        if controller is not None and not (isinstance(controller, dict)
                                           and isinstance(controller.get("target"), str)):
            raise bad("`controller` must be an object with a `target` string")
        frame_id = _header(message.get("header"), bad)
        names = message.get("joint_names")
        if not isinstance(names, list) or not names or not all(isinstance(s, str) for s in names):
            raise bad("`joint_names` must be a non-empty list of strings")
        if len(set(names)) != len(names):
            raise bad(f"`joint_names` has duplicates: {names}")
        points = message.get("points")
        if not isinstance(points, list) or not points:
            raise bad("`points` must be a non-empty list")
        n = len(names)
        arrays: dict[str, list[list[float]]] = {name: [] for name in POINT_ARRAYS}
        times: list[int] = []
        for i, point in enumerate(points):
            where = f"points[{i}]"
            if not isinstance(point, dict):
                raise bad(f"{where} must be an object")
            extra = sorted(set(point) - {*POINT_ARRAYS, "time_from_start"})
            if extra:
                raise bad(f"{where} has unknown field(s) {', '.join(extra)}")
            for name in POINT_ARRAYS:
                arrays[name].append(_floats(point.get(name), n, f"{where}.{name}", bad))
            ns = _duration_ns(point.get("time_from_start"), f"{where}.time_from_start", bad)
            if times and ns <= times[-1]:
                raise bad(f"{where}.time_from_start ({ns} ns) is not after the previous point's "
                          f"({times[-1]} ns); times must increase strictly")
            times.append(ns)
        return cls(joint_names=tuple(names), time_ns=np.array(times, dtype=np.int64), frame_id=frame_id,
                   controller=controller,
                   **{name: np.array(rows, dtype=np.float64) for name, rows in arrays.items()})

    # -- files -----------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the message as JSON atomically; returns the path."""
        return atomic_write(path, self.json_writer())

    def json_writer(self) -> Callable[[IO[bytes]], None]:
        """What :meth:`save` writes, as ``write(file)`` (for
        :func:`~dynshape.fileio.atomic_write_all`: several files together or none)."""
        text = json.dumps(self.to_message(), allow_nan=False, separators=(",", ":")) + "\n"

        def write(fh: IO[bytes]) -> None:
            fh.write(text.encode("utf-8"))

        return write

    @classmethod
    def load(cls, path: str | Path) -> RosJointTrajectory:
        """Read a JSON file written by :meth:`save` (or any message of the same layout).

        Raises
        ------
        InvalidInputError
            If the file is missing, not JSON, or not a valid ``JointTrajectory`` (see
            :meth:`from_message`).
        """
        src = Path(path)
        if not src.is_file():
            raise InvalidInputError(f"trajectory file not found: '{src}'")
        try:
            message = json.loads(src.read_text(encoding="utf-8"), parse_constant=_refuse_constant)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InvalidInputError(f"'{src}' is not JSON: {exc}") from None
        except ValueError as exc:  # NaN / Infinity literals
            raise InvalidInputError(f"'{src}' is not a JointTrajectory: {exc}") from None
        except RecursionError:  # '[[[[...' thousands deep: no message nests like that
            raise InvalidInputError(f"'{src}' is not a JointTrajectory: its JSON is nested too deeply "
                                    "(a JointTrajectory nests 4 levels)") from None
        return cls.from_message(message, source=f"'{src}'")


class NamedMotion(Protocol):
    """What :func:`joint_trajectory` reads of a plan (a
    :class:`~dynshape.planning.result.HittingPlan` is one): its joint names and sampled motion."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def nominal(self) -> SampledMotion: ...


def joint_trajectory(plan: NamedMotion, target: Any = None) -> RosJointTrajectory:
    """The plan as a ``JointTrajectory``: one point per control period, ``effort`` = ``tau_hold``.

    ``time_from_start`` is ``t - t[0]`` rounded to whole nanoseconds. With ``target`` (an
    :class:`~dynshape.planning.export_target.ExportTarget` of the plan) the effort is the target's and
    the message carries its ``controller`` object.
    """
    m = plan.nominal
    time_ns = np.rint((m.t - m.t[0]) * _NS).astype(np.int64)
    effort = m.tau_hold if target is None else target.effort
    return RosJointTrajectory(joint_names=tuple(plan.joint_names), time_ns=time_ns,
                              positions=np.array(m.q, dtype=np.float64),
                              velocities=np.array(m.qd, dtype=np.float64),
                              accelerations=np.array(m.qdd, dtype=np.float64),
                              effort=np.array(effort, dtype=np.float64),
                              controller=None if target is None else target.summary(tuple(plan.joint_names)))


# -- field checks ------------------------------------------------------------------------------------
def _refuse_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} (JSON has no NaN or infinity)")


def _header(header: Any, bad: Any) -> str:
    if header is None:
        return ""
    if not isinstance(header, dict) or set(header) - {"stamp", "frame_id"}:
        raise bad("`header` must be an object with `stamp` and `frame_id` only")
    if "stamp" in header:
        _duration_ns(header["stamp"], "header.stamp", bad)
    frame_id = header.get("frame_id", "")
    if not isinstance(frame_id, str):
        raise bad("`header.frame_id` must be a string")
    return frame_id


def _floats(value: Any, n: int, where: str, bad: Any) -> list[float]:
    if not isinstance(value, list):
        raise bad(f"`{where}` is missing or not a list (every point needs {', '.join(POINT_ARRAYS)})")
    if len(value) != n:
        raise bad(f"`{where}` has {len(value)} values; it needs {n}, one per joint")
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        raise bad(f"`{where}` must hold numbers only")
    if not all(math.isfinite(x) for x in value):
        raise bad(f"`{where}` must be finite, got {value}")
    return [float(x) for x in value]


def _duration_ns(value: Any, where: str, bad: Any) -> int:
    if not isinstance(value, dict) or set(value) != {"sec", "nanosec"}:
        raise bad(f"`{where}` must be an object with integer `sec` and `nanosec`")
    sec, nanosec = value["sec"], value["nanosec"]
    if not all(isinstance(x, int) and not isinstance(x, bool) for x in (sec, nanosec)):
        raise bad(f"`{where}.sec` and `.nanosec` must be integers, got {sec!r}, {nanosec!r}")
    if not 0 <= sec <= _INT32_MAX:
        raise bad(f"`{where}.sec` must be in [0, {_INT32_MAX}], got {sec}")
    if not 0 <= nanosec < _NS:
        raise bad(f"`{where}.nanosec` must be in [0, 999999999], got {nanosec}")
    return sec * _NS + nanosec
