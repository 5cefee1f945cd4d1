"""The result of planning a hit: :class:`HittingPlan` (what was asked, the motion, what it achieves).

A plan checks itself (:meth:`HittingPlan.verify`) and writes and reads its own files: the NPZ of
DESIGN §5 and a controller CSV. NPZ keys of DESIGN §5: ``t`` (K,), ``q``, ``qd``, ``qdd``, ``tau``,
``tau_hold`` (K, n), ``t_hit``, ``control_period``, ``target`` (m,), ``hit_velocity`` (m,),
``joint_names`` (n,). Also ``name``, ``p``, ``u_max``, ``alignment``, ``peak_torque_ratio``,
``achieved_velocity``, and for a shaped plan ``family_*``, ``history_*``, ``reference_*`` and the
swing's ``via_*``, ``qd_hit``, ``k``. No pickles: every entry is a numeric or string array. Files are
written atomically (:func:`dynshape.fileio.atomic_write`). :meth:`HittingPlan.to_joint_trajectory`
and :meth:`HittingPlan.save_ros_json` give the ROS ``JointTrajectory`` message
(:mod:`dynshape.planning.ros`).

:func:`~dynshape.planning.plan.plan_hit` builds a plan; this module does not plan.
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError
from dynshape.fileio import atomic_write
from dynshape.model import Arm
from dynshape.motion import COAST_WINDOW, SampledMotion, coast_after
from dynshape.planning.phase1 import HitFamily, Phase1Result, SearchHistory
from dynshape.planning.phase2 import ReferencePath
from dynshape.planning.phase3 import SwingTrajectory
from dynshape.planning.robust import RobustChoice
from dynshape.planning.ros import joint_trajectory
from dynshape.planning.verify import PlanCheck, verify_plan
from dynshape.trajectory import CubicSplineTrajectory

__all__ = ["HittingPlan", "PlanDetails"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlanDetails:
    """What phases 1-3 produced, for inspection and the paper's figures 5 and 6.

    ``family_alignment`` (F,) mean angle [rad] between u_max and the phase-2 path of each
    family (NaN outside the joint limits); ``chosen`` the index of the family used; ``seconds``
    wall time per stage (``phase1``, ``phase2``, ``phase3``, ``braking``, ``total``).
    """

    phase1: Phase1Result
    family_alignment: Array
    chosen: int
    reference: ReferencePath
    swing: SwingTrajectory
    seconds: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.family_alignment.shape != (len(self.phase1.families),):
            raise InvalidInputError("`family_alignment` needs one value per phase-1 family")


@dataclass(frozen=True)
class HittingPlan:
    """A planned hit: what was asked, the sampled motion and torque, and what it achieves.

    Attributes
    ----------
    name
        ``'shaped'`` or the comparison's name.
    joint_names
        Joint order of every (., n) array.
    target, hit_velocity
        Asked hitting point (m,) [m] and velocity (m,) [m/s].
    t_hit
        Hitting time [s], on the control grid.
    nominal
        The sampled motion and its torque every control period from the start through the end of
        braking (:class:`~dynshape.motion.SampledMotion`: ``t`` (K,) [s], ``q``, ``qd``, ``qdd``
        (K, n), ``tau`` and ``tau_hold`` (K, n) [N m], ``control_period`` [s]); the plan's ``t``,
        ``q``, ... ``control_period`` read through to it.
    p, u_max
        Task point (K, m) [m] and u_max (K, m), sign continuous.
    alignment
        Angle [rad] between u_max and the path tangent (K,), NaN after the hit and where the task
        speed is below 0.05 m/s.
    peak_torque_ratio
        Max |tau| / limit per joint (n,) over the swing (samples and held torques).
    achieved_velocity
        Task velocity J q' at the hitting sample (m,) [m/s].
    details
        Phases 1-3 (:class:`PlanDetails`) for a shaped plan, ``None`` for comparisons.
    robust
        For a plan of the hit-probability objective, the choice of
        :func:`~dynshape.planning.robust.optimise_hit` (decision variables, predicted P_hit, the
        search's history); ``None`` otherwise.
    """

    name: str
    joint_names: tuple[str, ...]
    target: Array
    hit_velocity: Array
    t_hit: float
    nominal: SampledMotion
    p: Array
    u_max: Array
    alignment: Array
    peak_torque_ratio: Array
    achieved_velocity: Array
    details: PlanDetails | None = None
    robust: RobustChoice | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.nominal, SampledMotion):
            raise InvalidInputError(f"`nominal` must be a SampledMotion, got {type(self.nominal).__name__}")
        k, n, m = self.t.shape[0], len(self.joint_names), self.target.shape[0]
        want = {"q": (k, n), "p": (k, m), "u_max": (k, m), "alignment": (k,), "peak_torque_ratio": (n,),
                "hit_velocity": (m,), "achieved_velocity": (m,)}
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise InvalidInputError(f"`{name}` must have shape {shape}, got {getattr(self, name).shape}")
        if not 0 <= self.hit_index < k or abs(self.t[self.hit_index] - self.t_hit) > 1e-9:
            raise InvalidInputError(f"`t_hit` = {self.t_hit:g} s is not a sample time")

    @property
    def objective(self) -> str:
        """``'hit-probability'`` for a plan of the robust planner, else ``'paper'``."""
        return "hit-probability" if self.robust is not None else "paper"

    # -- the sampled motion (read through to the nominal record) ---------------------------------
    @property
    def t(self) -> Array:
        """Sample times (K,) [s]."""
        return self.nominal.t

    @property
    def q(self) -> Array:
        """Joint positions (K, n) [rad]."""
        return self.nominal.q

    @property
    def qd(self) -> Array:
        """Joint velocities (K, n) [rad/s]."""
        return self.nominal.qd

    @property
    def qdd(self) -> Array:
        """Joint accelerations (K, n) [rad/s^2]."""
        return self.nominal.qdd

    @property
    def tau(self) -> Array:
        """Inverse-dynamics torque at the samples (K, n) [N m]."""
        return self.nominal.tau

    @property
    def tau_hold(self) -> Array:
        """Torque to hold over each control period (K, n) [N m]."""
        return self.nominal.tau_hold

    @property
    def control_period(self) -> float:
        """Sample period [s]."""
        return self.nominal.control_period

    # -- what the plan achieves -----------------------------------------------------------------
    @property
    def hit_index(self) -> int:
        """Index of the hitting sample."""
        return round((self.t_hit - self.t[0]) / self.control_period)

    @property
    def hit_position(self) -> Array:
        """Task point at the hitting time (m,) [m]."""
        return self.p[self.hit_index]

    @property
    def swing_duration(self) -> float:
        """Time from the start to the hit [s]."""
        return float(self.t_hit - self.t[0])

    @property
    def alignment_stats(self) -> dict[str, float]:
        """``mean``, ``max``, ``at_hit`` of :attr:`alignment` in [rad]."""
        a = self.alignment[np.isfinite(self.alignment)]
        at_hit = self.alignment[self.hit_index]
        return {"mean": float(a.mean()) if a.size else float("nan"),
                "max": float(a.max()) if a.size else float("nan"), "at_hit": float(at_hit)}

    def coasting(self, *, window: float = COAST_WINDOW) -> SampledMotion:
        """What the experiment sends: ``tau_hold`` up to the hit, then nothing for ``window`` [s]
        (:func:`~dynshape.motion.coast_after` of the swing)."""
        h = self.hit_index + 1
        n = self.nominal
        swing = SampledMotion(t=n.t[:h], q=n.q[:h], qd=n.qd[:h], qdd=n.qdd[:h], tau=n.tau[:h],
                              tau_hold=n.tau_hold[:h], control_period=n.control_period)
        return coast_after(swing, window=window)

    # -- checking and files ---------------------------------------------------------------------
    def verify(self, arm: Arm, **tolerances: float) -> PlanCheck:
        """Recompute the checks from the samples and ``arm`` (see :func:`verify_plan`)."""
        return verify_plan(self, arm, **tolerances)

    def save(self, path: str | Path) -> Path:
        """Write the NPZ of DESIGN §5 (plus phases 1-3) atomically; returns the path."""
        arrays = _arrays(self)
        return atomic_write(path, lambda fh: np.savez(fh, **arrays))

    def save_csv(self, path: str | Path) -> Path:
        """One row per control period: ``t``, then ``q_*``, ``qd_*``, ``qdd_*``, ``tau_*``,
        ``tau_hold_*`` per joint (SI units: s, rad, rad/s, rad/s^2, N m). Written atomically."""
        cols = ["t"] + [f"{kind}_{j}" for kind in ("q", "qd", "qdd", "tau", "tau_hold")
                        for j in self.joint_names]
        table = np.column_stack([self.t, self.q, self.qd, self.qdd, self.tau, self.tau_hold])

        def write(fh: IO[bytes]) -> None:
            np.savetxt(fh, table, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")

        return atomic_write(path, write)

    def to_joint_trajectory(self) -> dict[str, Any]:
        """The plan as a ROS ``trajectory_msgs/JointTrajectory`` message (a dict of plain values):
        one point per control period with ``positions``, ``velocities``, ``accelerations`` and as
        ``effort`` the torque to hold over that period (:mod:`dynshape.planning.ros`)."""
        return joint_trajectory(self).to_message()

    def save_ros_json(self, path: str | Path) -> Path:
        """Write :meth:`to_joint_trajectory` as JSON atomically; read it back with
        :meth:`RosJointTrajectory.load <dynshape.planning.ros.RosJointTrajectory.load>`."""
        return joint_trajectory(self).save(path)

    @staticmethod
    def load(path: str | Path) -> HittingPlan:
        """Read a plan written by :meth:`save`.

        Only the keys this module writes are read (one at a time: an NPZ loads lazily per key), so
        extra arrays in the file cost nothing; each is checked for its shape and for finite values,
        ``t`` for a uniform, increasing grid and ``control_period`` for being positive.

        Raises
        ------
        InvalidInputError
            If the file is missing, empty, not an NPZ (a ``.npy``, truncated, another zip), lacks
            a key of DESIGN §5, or holds an array of the wrong shape or with NaN or inf.
        """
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
        with z:
            return _decode(_NpzReader(src, z))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


#: Largest array :meth:`HittingPlan.load` reads, uncompressed [bytes]; a plan is a few MB.
_MAX_ARRAY_BYTES = 1 << 30


class _NpzReader:
    """Reads one known key of an open NPZ at a time, with the checks of :meth:`HittingPlan.load`."""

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


def _decode(r: _NpzReader) -> HittingPlan:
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
    try:
        nominal = SampledMotion(control_period=period, t=t, **motion)
        details = _details(r) if r.has("family_q") else None
        robust = _robust(r) if r.has("robust_scalars") else None
        return HittingPlan(name=name, joint_names=joint_names, t_hit=t_hit, nominal=nominal,
                           details=details, robust=robust, **core)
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


def _arrays(plan: HittingPlan) -> dict[str, Any]:
    out: dict[str, Any] = {name: getattr(plan, name) for name in (*_MOTION, *_CORE)}
    out.update(name=np.array(plan.name), joint_names=np.array(plan.joint_names),
               t_hit=np.array(plan.t_hit), control_period=np.array(plan.control_period))
    if plan.robust is not None:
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
                         "family_parameter", "history_parameter"})  # NaN: the manifold search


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
