"""A plan's files: the NPZ of docs/design.md §5 (with the arm the plan records) and a controller CSV.

:class:`PlanFile` gives :class:`~dynshape.planning.result.HittingPlan` its ``save``,
``save_csv`` and ``load`` (the plan's class derives from it; this module never names it, so the
plan does not depend on its files). NPZ keys of docs/design.md §5: ``t`` (K,), ``q``, ``qd``, ``qdd``,
``tau``, ``tau_hold`` (K, n), ``t_hit``, ``control_period``, ``target`` (m,), ``hit_velocity``
(m,), ``joint_names`` (n,). Also ``name``, ``p``, ``u_max``, ``alignment``, ``peak_torque_ratio``,
``achieved_velocity``, for a shaped plan ``family_*``, ``history_*``, ``reference_*`` and the
swing's ``via_*``, ``qd_hit``, ``k``, for a robust plan ``robust_*`` (the task planner's:
``choice_*``, its :class:`~dynshape.planning.details.TaskChoice`), and the arm the plan was
planned for (:class:`~dynshape.planning.arm_record.PlannedArm`): ``arm_urdf_text`` (the
effective URDF every engine builds from), ``arm_given_urdf_text`` (the description as given),
``arm_name``, ``arm_tip_frame``, ``arm_task_axes``, ``arm_gravity``, ``arm_lock_names``,
``arm_lock_values``, ``arm_joint_dynamics`` and, for an arm given its joint dynamics
(:meth:`~dynshape.model.Arm.with_joint_dynamics`), ``arm_joint_drive`` (3, n: damping, friction,
armature; a row of NaN where none was given); and the task the plan was made for
(:class:`~dynshape.task.HitTask`, docs/design.md §8): ``task_target``, ``task_velocity``,
``task_ball_velocity`` (m,), ``task_scalars`` (hit time, window start and end, minimum run-up
[s, s, s, m], NaN where not given; direction tolerance [rad]; bat width, ball diameter, bat
thickness [m]) and, where the task fixes the start, ``task_start`` and ``task_start_velocity``
(n,). Files written before plans recorded their arm lack the ``arm_*`` keys and still load (their
plan's ``arm`` is ``None``: the arm must then be given); files without the ``task_*`` keys load
with ``task`` ``None``.
No pickles: every entry is a numeric or string array. Files are written atomically
(:func:`dynshape.fileio.atomic_write`).

:func:`load_plan_arm` gives the recorded arm of a plan file; for a plan in hand,
:func:`~dynshape.planning.arm_record.plan_arm` gives the arm to use with it (the recorded one, or a
given one checked against it).
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import IO, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.bat import BatSize
from dynshape.errors import InvalidInputError
from dynshape.fileio import atomic_write
from dynshape.model import Arm, ArmSpec
from dynshape.motion import SampledMotion
from dynshape.planning.arm_record import PlannedArm, arm_arrays, plan_arm
from dynshape.planning.details import PlanDetails, RobustChoice, TaskChoice
from dynshape.planning.phase1 import HitFamily, Phase1Result, SearchHistory
from dynshape.planning.phase2 import ReferencePath
from dynshape.planning.phase3 import SwingTrajectory
from dynshape.planning.plan_consistency import check_consistent
from dynshape.task import HitTask
from dynshape.trajectory import CubicSplineTrajectory
from dynshape.urdf import JOINT_DYNAMICS

__all__ = ["PlanFile", "load_plan_arm"]

Array = NDArray[np.float64]
P = TypeVar("P", bound="PlanFile")


def load_plan_arm(path: str | Path) -> Arm:
    """The arm the plan file at ``path`` records, built again (see :func:`plan_arm`); reads only the
    joint names and the arm record, not the plan."""
    src, z = _open(path)
    with z:
        r = _NpzReader(src, z)
        joint_names = r.text("joint_names", vector=True)
        m = r.array("target", (None,)).shape[0]
        record = _arm(r, m) if r.has("arm_urdf_text") else None
    return plan_arm(SimpleNamespace(arm=record, joint_names=joint_names), source=f"'{src}'")



class PlanFile:
    """The files of a plan: :meth:`save` (NPZ), :meth:`save_csv`, :meth:`load`.

    A mixin for :class:`~dynshape.planning.result.HittingPlan`, whose fields it reads (``name``,
    ``joint_names``, ``nominal``, ``target`` ... ``details``, ``robust``, ``arm``) and through whose
    constructor :meth:`load` builds the plan it reads.
    """

    def save(self, path: str | Path) -> Path:
        """Write the NPZ of docs/design.md §5 (plus phases 1-3 and the arm) atomically; returns the path."""
        return atomic_write(path, self.npz_writer())

    def npz_writer(self) -> Callable[[IO[bytes]], None]:
        """What :meth:`save` writes, as ``write(file)`` (for
        :func:`~dynshape.fileio.atomic_write_all`: several files together or none)."""
        arrays = _arrays(self)
        return lambda fh: np.savez(fh, **arrays)

    def save_csv(self, path: str | Path) -> Path:
        """One row per control period: ``t``, then ``q_*``, ``qd_*``, ``qdd_*``, ``tau_*``,
        ``tau_hold_*`` per joint (SI units: s, rad, rad/s, rad/s^2, N m). Written atomically."""
        return atomic_write(path, self.csv_writer())

    def csv_writer(self) -> Callable[[IO[bytes]], None]:
        """What :meth:`save_csv` writes, as ``write(file)`` (see :meth:`npz_writer`)."""
        plan: Any = self
        n = plan.nominal
        cols = ["t"] + [f"{kind}_{j}" for kind in ("q", "qd", "qdd", "tau", "tau_hold")
                        for j in plan.joint_names]
        table = np.column_stack([n.t, n.q, n.qd, n.qdd, n.tau, n.tau_hold])

        def write(fh: IO[bytes]) -> None:
            np.savetxt(fh, table, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")

        return write

    @classmethod
    def load(cls: type[P], path: str | Path) -> P:
        """Read a plan written by :meth:`save`.

        Only the keys this module writes are read (one at a time: an NPZ loads lazily per key), so
        extra arrays in the file cost nothing; each is checked for its shape and for finite values,
        ``t`` for a uniform, increasing grid and ``control_period`` for being positive. The plan's
        ``arm`` is the recorded :class:`PlannedArm` (``None`` in an older file).

        Raises
        ------
        InvalidInputError
            If the file is missing, empty, not an NPZ (a ``.npy``, truncated, another zip), lacks
            a key of docs/design.md §5, holds an array of the wrong shape or with NaN or inf, or a damaged
            arm record.
        """
        src, z = _open(path)
        with z:
            plan = _decode(cls, _NpzReader(src, z))
        check_consistent(plan, src)
        return plan


def _open(path: str | Path) -> tuple[Path, Any]:
    """``(path, the open NpzFile)``, or a clear error for a file that is not an NPZ."""
    src = Path(path)
    if not src.is_file():
        raise InvalidInputError(f"plan file not found: '{src}' (give a .npz written by 'dynshape plan')")
    if src.stat().st_size == 0:
        raise InvalidInputError(f"'{src}' is empty, not a plan NPZ")
    with src.open("rb") as fh:
        magic = fh.read(6)
    if not (magic.startswith(b"PK\x03\x04") or magic == b"\x93NUMPY"):
        raise InvalidInputError(f"'{src}' is not a plan NPZ (not a zip of arrays: it starts {magic!r})")
    try:
        z = np.load(src, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InvalidInputError(f"'{src}' is not a plan NPZ: {_first_line(exc)}") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise InvalidInputError(f"'{src}' is a single .npy array, not a plan NPZ (several named arrays)")
    return src, z


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


#: Largest array :meth:`PlanFile.load` reads, uncompressed [bytes]; a plan is a few MB.
_MAX_ARRAY_BYTES = 1 << 30


class _NpzReader:
    """Reads one known key of an open NPZ at a time, with the checks of :meth:`PlanFile.load`."""

    def __init__(self, src: Path, z: Any) -> None:
        self.src, self.z, self.names = src, z, set(z.files)

    def has(self, key: str) -> bool:
        return key in self.names

    def raw(self, key: str) -> np.ndarray:
        if key not in self.names:
            raise InvalidInputError(f"'{self.src}' is not a complete plan NPZ: it lacks `{key}`")
        try:
            size = self.z.zip.getinfo(f"{key}.npy").file_size
            if size > _MAX_ARRAY_BYTES:
                raise InvalidInputError(f"'{self.src}': `{key}` holds {size / 2**30:.1f} GiB; a plan "
                                        f"array is at most {_MAX_ARRAY_BYTES / 2**30:.0f} GiB")
            value = self.z[key]
            if not isinstance(value, np.ndarray):  # NumPy hands back the bytes of a member that is no .npy
                raise ValueError("not a .npy array")
            return value
        except InvalidInputError:
            raise
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            raise InvalidInputError(f"'{self.src}': cannot read `{key}` ({_first_line(exc)}); "
                                    "the file is damaged or truncated") from None

    def array(self, key: str, shape: tuple[int | None, ...], *, finite: bool = True) -> Array:
        a = self.raw(key)
        if a.dtype.kind not in "biuf":
            raise InvalidInputError(f"'{self.src}': `{key}` must be numeric, got dtype {a.dtype}")
        a = a.astype(np.float64)
        if a.ndim != len(shape) or any(w is not None and g != w for g, w in zip(a.shape, shape)):
            want = "(" + ", ".join("any" if w is None else str(w) for w in shape) + ")"
            raise InvalidInputError(f"'{self.src}': `{key}` must have shape {want}, got {a.shape}")
        if finite and not np.all(np.isfinite(a)):
            raise InvalidInputError(f"'{self.src}': `{key}` holds NaN or inf; a plan's values are finite")
        return a

    def text(self, key: str, *, vector: bool = False) -> Any:
        a = self.raw(key)
        if a.dtype.kind != "U" or a.ndim != (1 if vector else 0):
            kind = "a vector of names" if vector else "a string"
            raise InvalidInputError(f"'{self.src}': `{key}` must be {kind}, got {a.dtype} of shape {a.shape}")
        return tuple(str(x) for x in a) if vector else str(a)


def _decode(cls: type[P], r: _NpzReader) -> P:
    src = r.src
    joint_names = r.text("joint_names", vector=True)
    n = len(joint_names)
    if n == 0 or len(set(joint_names)) != n:
        raise InvalidInputError(
            f"'{src}': `joint_names` must be distinct and non-empty, got {list(joint_names)}")
    t = r.array("t", (None,))
    k = t.shape[0]
    if k < 2 or np.any(np.diff(t) <= 0):
        raise InvalidInputError(f"'{src}': `t` must hold at least 2 strictly increasing times")
    period = float(r.array("control_period", ()))
    if period <= 0:
        raise InvalidInputError(f"'{src}': `control_period` must be > 0, got {period:g}")
    t_hit = float(r.array("t_hit", ()))
    if not t[0] <= t_hit <= t[-1]:
        raise InvalidInputError(f"'{src}': `t_hit` = {t_hit:g} s lies outside t = [{t[0]:g}, {t[-1]:g}] s")
    target = r.array("target", (None,))
    m = target.shape[0]
    if not 1 <= m <= 3:
        raise InvalidInputError(f"'{src}': `target` must have 1 to 3 task coordinates, got {m}")
    motion = {name: r.array(name, (k, n)) for name in _MOTION[1:]}
    core = {"target": target, "hit_velocity": r.array("hit_velocity", (m,)), "p": r.array("p", (k, m)),
            "u_max": r.array("u_max", (k, m)), "alignment": r.array("alignment", (k,), finite=False),
            "peak_torque_ratio": r.array("peak_torque_ratio", (n,)),
            "achieved_velocity": r.array("achieved_velocity", (m,))}
    name = r.text("name")
    arm = _arm(r, m) if r.has("arm_urdf_text") else None
    try:
        nominal = SampledMotion(control_period=period, t=t, **motion)
        details = _details(r) if r.has("family_q") else None
        robust = _robust(r) if r.has("robust_scalars") else _choice(r) if r.has("choice_scalars") else None
        task = _task(r, m, n) if r.has("task_scalars") else None
        return cls(name=name, joint_names=joint_names, t_hit=t_hit, nominal=nominal,  # type: ignore[call-arg]
                   details=details, robust=robust, arm=arm, task=task, **core)
    except InvalidInputError as exc:
        msg = str(exc)
        raise InvalidInputError(
            msg if msg.startswith(f"'{src}'") else f"'{src}' is not a valid plan: {msg}") from None
    except (IndexError, KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"'{src}' is not a valid plan: {_first_line(exc)}") from None


# -- the NPZ codec ---------------------------------------------------------------------------------
_MOTION = ("t", "q", "qd", "qdd", "tau", "tau_hold")
_CORE = ("target", "hit_velocity", "p", "u_max", "alignment", "peak_torque_ratio", "achieved_velocity")
_HISTORY = ("parameter", "branch", "q", "deviation", "u_max", "restart")
_REFERENCE = ("t", "s", "q", "qd", "p", "u_max", "alignment")


def _arrays(plan: Any) -> dict[str, Any]:
    nominal = plan.nominal
    out: dict[str, Any] = {name: getattr(nominal, name) for name in _MOTION}
    out.update({name: getattr(plan, name) for name in _CORE})
    out.update(name=np.array(plan.name), joint_names=np.array(plan.joint_names),
               t_hit=np.array(plan.t_hit), control_period=np.array(nominal.control_period))
    if plan.arm is not None:
        out.update(arm_arrays(plan.arm, len(plan.joint_names)))
    task = getattr(plan, "task", None)
    if task is not None:
        out.update(_task_arrays(task))
    if isinstance(plan.robust, TaskChoice):
        out.update(_choice_arrays(plan.robust))
    elif plan.robust is not None:
        c = plan.robust
        out.update(robust_scalars=np.array([c.parameter, c.branch, c.path_scale, c.duration, c.null_speed,
                                            c.predicted_hit_probability, float(c.prediction_valid)]),
                   robust_q_start=c.q_start, robust_q_hit=c.q_hit, robust_qd_hit=c.qd_hit,
                   robust_history=c.history)
    d = plan.details
    if d is None:
        return out
    fam = d.phase1.families
    out.update(
        phase1_method=np.array(d.phase1.method), phase1_target=d.phase1.target,
        phase1_direction=d.phase1.direction,
        phase1_counts=np.array([d.phase1.iterations, d.phase1.evaluations]),
        family_q=np.array([f.q for f in fam]), family_parameter=np.array([f.parameter for f in fam]),
        family_branch=np.array([f.branch for f in fam]),
        family_deviation=np.array([f.deviation for f in fam]),
        family_ratio=np.array([f.ratio for f in fam]),
        family_within_limits=np.array([f.within_limits for f in fam]),
        family_found=np.array([f.found for f in fam]), family_spread=np.array([f.spread for f in fam]),
        phase1_redundancy=np.array(d.phase1.redundancy), family_alignment=d.family_alignment,
        family_chosen=np.array(d.chosen),
        reference_stop_reason=np.array(d.reference.stop_reason),
        via_q=d.swing.via_q, via_times=d.swing.via_times, via_distance=d.swing.via_distance,
        qd_hit=d.swing.qd_hit, k=d.swing.k, swing_peak_ratio=d.swing.peak_ratio,
        timing_evaluations=np.array(d.swing.timing_evaluations),
        seconds_names=np.array(list(d.seconds)), seconds=np.array(list(d.seconds.values())),
    )
    out.update({f"history_{n}": getattr(d.phase1.history, n) for n in _HISTORY})
    out.update({f"reference_{n}": getattr(d.reference, n) for n in _REFERENCE})
    return out


def _arm(r: _NpzReader, m: int) -> PlannedArm:
    """The arm record, every key checked (a damaged record is a clear error naming its key)."""
    src = r.src
    axes = r.array("arm_task_axes", (m,))
    if not np.all(np.isin(axes, (0, 1, 2))) or len(set(axes.tolist())) != m:
        raise InvalidInputError(f"'{src}': `arm_task_axes` must be {m} distinct axes from 0, 1, 2, "
                                f"got {axes.tolist()}")
    names = r.text("arm_lock_names", vector=True)
    values = r.array("arm_lock_values", (len(names),))
    dynamics = r.text("arm_joint_dynamics")
    if dynamics not in JOINT_DYNAMICS:
        raise InvalidInputError(
            f"'{src}': `arm_joint_dynamics` must be one of {', '.join(JOINT_DYNAMICS)}, got {dynamics!r}")
    drive = None
    if r.has("arm_joint_drive"):
        rows = r.array("arm_joint_drive", (3, None), finite=False)
        if np.any(rows[~np.isnan(rows)] < 0) or np.any(np.isinf(rows)) or np.any(
                np.isnan(rows).any(axis=1) & ~np.isnan(rows).all(axis=1)):
            raise InvalidInputError(f"'{src}': `arm_joint_drive` must be 3 rows of values >= 0 (or NaN rows)")
        drive = tuple(None if np.isnan(row).all() else tuple(float(v) for v in row) for row in rows)
    keys = ("arm_urdf_text", "arm_given_urdf_text", "arm_name", "arm_tip_frame")
    texts = {key: r.text(key) for key in keys}
    for key in ("arm_urdf_text", "arm_given_urdf_text", "arm_tip_frame"):
        if not texts[key].strip():
            raise InvalidInputError(f"'{src}': `{key}` is empty; the arm record is damaged")
    spec = ArmSpec(urdf_text=texts["arm_given_urdf_text"], name=texts["arm_name"],
                   tip_frame=texts["arm_tip_frame"], task_axes=tuple(int(a) for a in axes),
                   gravity=tuple(float(g) for g in r.array("arm_gravity", (3,))),
                   lock=dict(zip(names, (float(v) for v in values))), joint_dynamics=dynamics,
                   drive=drive)  # type: ignore[arg-type]
    return PlannedArm(spec=spec, urdf_text=texts["arm_urdf_text"])


def _task_arrays(task: HitTask) -> dict[str, Any]:
    def given(x: float | None) -> float:
        return float("nan") if x is None else float(x)

    window = task.hit_time_window or (None, None)
    out: dict[str, Any] = {
        "task_target": task.target, "task_velocity": task.velocity, "task_ball_velocity": task.ball_velocity,
        "task_scalars": np.array([given(task.hit_time), given(window[0]), given(window[1]),
                                  given(task.min_run_up), task.direction_tolerance, task.bat.bat_width,
                                  task.bat.ball_diameter, task.bat.bat_thickness]),
    }
    if task.start is not None:
        out.update(task_start=task.start, task_start_velocity=task.start_velocity)
    return out


def _task(r: _NpzReader, m: int, n: int) -> HitTask:
    """The task record, every key checked (the task's own checks run again on it)."""
    hit_time, w0, w1, run_up, tol, width, diameter, thickness = (
        float(x) for x in r.array("task_scalars", (8,), finite=False))
    for name, value in (("direction tolerance", tol), ("bat width", width), ("ball diameter", diameter),
                        ("bat thickness", thickness)):
        if not np.isfinite(value):
            raise InvalidInputError(f"'{r.src}': `task_scalars` holds a NaN {name}; the task record is "
                                    "damaged")
    if np.isnan(w0) != np.isnan(w1):
        raise InvalidInputError(f"'{r.src}': `task_scalars` holds half a hit-time window")

    def given(x: float) -> float | None:
        return None if np.isnan(x) else x

    start = r.array("task_start", (n,)) if r.has("task_start") else None
    start_velocity = None if start is None else r.array("task_start_velocity", (n,))
    return HitTask(target=r.array("task_target", (m,)), velocity=r.array("task_velocity", (m,)),
                   start=start, start_velocity=start_velocity,
                   hit_time=given(hit_time), hit_time_window=None if np.isnan(w0) else (w0, w1),
                   min_run_up=given(run_up),
                   bat=BatSize(bat_width=width, ball_diameter=diameter, bat_thickness=thickness),
                   ball_velocity=r.array("task_ball_velocity", (m,)), direction_tolerance=tol)


#: The arrays of a :class:`TaskChoice` (``choice_*`` keys), beside its scalars.
_CHOICE = ("q_start", "qd_start", "q_hit", "qd_hit", "qdd_hit", "shape", "duration_curve", "history")


def _choice_arrays(c: TaskChoice) -> dict[str, Any]:
    out: dict[str, Any] = {f"choice_{name}": getattr(c, name) for name in _CHOICE}
    out["choice_scalars"] = np.array([c.duration, c.run_up, c.predicted_contact, c.predicted_direction,
                                      c.predicted_success, float(c.prediction_valid), c.seconds])
    return out


def _choice(reader: _NpzReader) -> TaskChoice:
    a = _Lazy(reader)
    T, run_up, contact, direction, success, valid, seconds = (
        float(x) for x in reader.array("choice_scalars", (7,), finite=False))
    return TaskChoice(duration=T, run_up=run_up, predicted_contact=contact, predicted_direction=direction,
                      predicted_success=success, prediction_valid=bool(valid), seconds=seconds,
                      **{name: a[f"choice_{name}"] for name in _CHOICE})


def _robust(reader: _NpzReader) -> RobustChoice:
    a = _Lazy(reader)
    r, b, lam, T, alpha, p, valid = (float(x) for x in reader.array("robust_scalars", (7,)))
    return RobustChoice(parameter=r, branch=int(b), path_scale=lam, duration=T, null_speed=alpha,
                        q_start=a["robust_q_start"], q_hit=a["robust_q_hit"], qd_hit=a["robust_qd_hit"],
                        predicted_hit_probability=p, prediction_valid=bool(valid),
                        history=a["robust_history"])


class _Lazy:
    """``a[key]`` of the reader, each key read once, only when asked for."""

    def __init__(self, reader: _NpzReader) -> None:
        self.reader, self.cache = reader, {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self.cache:
            raw = self.reader.raw(key)
            if raw.dtype.kind in "biuf" and not np.all(np.isfinite(raw)) and key not in _MAY_BE_NAN:
                raise InvalidInputError(f"'{self.reader.src}': `{key}` holds NaN or inf")
            self.cache[key] = raw
        return self.cache[key]


#: Detail arrays that hold NaN where a value is undefined (alignment outside the joint limits, ...).
_MAY_BE_NAN = frozenset({"family_alignment", "family_ratio", "family_deviation", "reference_alignment",
                         "history_deviation", "history_u_max", "seconds", "robust_history",
                         "family_parameter", "history_parameter", "choice_history",
                         "choice_duration_curve"})  # NaN: the manifold search


def _details(reader: _NpzReader) -> PlanDetails:
    a = _Lazy(reader)
    count = len(a["family_q"])
    spread = a["family_spread"] if reader.has("family_spread") else np.zeros(count)  # older files
    fam = tuple(
        HitFamily(q=a["family_q"][i], parameter=float(a["family_parameter"][i]),
                  branch=int(a["family_branch"][i]), deviation=float(a["family_deviation"][i]),
                  ratio=float(a["family_ratio"][i]), within_limits=bool(a["family_within_limits"][i]),
                  found=int(a["family_found"][i]), spread=float(spread[i]))
        for i in range(count)
    )
    hist = SearchHistory(**{n: a[f"history_{n}"] for n in _HISTORY})
    p1 = Phase1Result(method=str(a["phase1_method"]), target=a["phase1_target"],
                      direction=a["phase1_direction"], families=fam, history=hist,
                      iterations=int(a["phase1_counts"][0]), evaluations=int(a["phase1_counts"][1]),
                      redundancy=int(a["phase1_redundancy"]) if reader.has("phase1_redundancy")
                      else a["family_q"].shape[1] - a["phase1_target"].shape[0])
    ref = ReferencePath(stop_reason=str(a["reference_stop_reason"]),
                        **{n: a[f"reference_{n}"] for n in _REFERENCE})
    n = a["via_q"].shape[1]
    spline = CubicSplineTrajectory.through(a["via_times"], a["via_q"], np.zeros(n), a["qd_hit"])
    swing = SwingTrajectory(trajectory=spline, via_q=a["via_q"], via_times=a["via_times"],
                            via_distance=a["via_distance"], qd_hit=a["qd_hit"], k=a["k"],
                            peak_ratio=a["swing_peak_ratio"],
                            timing_evaluations=int(a["timing_evaluations"]))
    seconds = {str(k): float(v) for k, v in zip(a["seconds_names"], a["seconds"])}
    return PlanDetails(phase1=p1, family_alignment=a["family_alignment"],
                       chosen=int(a["family_chosen"]), reference=ref, swing=swing, seconds=seconds)
