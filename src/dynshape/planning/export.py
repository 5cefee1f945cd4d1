"""Plan files: the NPZ of DESIGN §5 (with phases 1-3 for the figures) and a controller CSV.

NPZ keys of DESIGN §5: ``t`` (K,), ``q``, ``qd``, ``qdd``, ``tau``, ``tau_hold`` (K, n),
``t_hit``, ``control_period``, ``target`` (m,), ``hit_velocity`` (m,), ``joint_names`` (n,).
Also ``name``, ``p``, ``u_max``, ``alignment``, ``peak_torque_ratio``, ``achieved_velocity``, and
for a shaped plan ``family_*``, ``history_*``, ``reference_*`` and the swing's ``via_*``,
``qd_hit``, ``k``. No pickles: every entry is a numeric or string array. Files are written to a
temporary file in the same folder, then renamed over the target.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import IO, Any

import numpy as np

from dynshape.errors import InvalidInputError
from dynshape.fileio import atomic_write as write_atomically
from dynshape.planning.phase1 import HitFamily, Phase1Result, SearchHistory
from dynshape.planning.phase2 import ReferencePath
from dynshape.planning.phase3 import SwingTrajectory
from dynshape.planning.plan import HittingPlan, PlanDetails
from dynshape.trajectory import CubicSplineTrajectory

__all__ = ["load_npz", "save_csv", "save_npz", "write_atomically"]

_CORE = ("t", "q", "qd", "qdd", "tau", "tau_hold", "target", "hit_velocity", "p", "u_max",
         "alignment", "peak_torque_ratio", "achieved_velocity")
_HISTORY = ("parameter", "branch", "q", "deviation", "u_max", "restart")
_REFERENCE = ("t", "s", "q", "qd", "p", "u_max", "alignment")


def _arrays(plan: HittingPlan) -> dict[str, Any]:
    out: dict[str, Any] = {name: getattr(plan, name) for name in _CORE}
    out.update(name=np.array(plan.name), joint_names=np.array(plan.joint_names),
               t_hit=np.array(plan.t_hit), control_period=np.array(plan.control_period))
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
        family_found=np.array([f.found for f in fam]), family_alignment=d.family_alignment,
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


def save_npz(plan: HittingPlan, path: str | Path) -> Path:
    """Write ``plan`` as NPZ to ``path`` atomically (see the module docs for the keys)."""
    arrays = _arrays(plan)
    return write_atomically(path, lambda fh: np.savez(fh, **arrays))


def load_npz(path: str | Path) -> HittingPlan:
    """Read a plan written by :func:`save_npz`.

    Raises
    ------
    InvalidInputError
        If the file is missing, not an NPZ, or lacks the keys of DESIGN §5.
    """
    src = Path(path)
    if not src.is_file():
        raise InvalidInputError(f"plan file not found: '{src}'")
    try:
        with np.load(src, allow_pickle=False) as z:
            a = {key: z[key] for key in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InvalidInputError(f"'{src}' is not a plan NPZ: {exc}") from None
    missing = [key for key in (*_CORE, "name", "joint_names", "t_hit", "control_period") if key not in a]
    if missing:
        raise InvalidInputError(f"'{src}' is not a plan NPZ: it lacks {', '.join(missing)}")
    core = {name: np.asarray(a[name], dtype=float) for name in _CORE}
    details = _details(a) if "family_q" in a else None
    return HittingPlan(
        name=str(a["name"]), joint_names=tuple(str(s) for s in a["joint_names"]),
        t_hit=float(a["t_hit"]), control_period=float(a["control_period"]), details=details,
        **core,
    )


def _details(a: dict[str, np.ndarray]) -> PlanDetails:
    fam = tuple(
        HitFamily(q=a["family_q"][i], parameter=float(a["family_parameter"][i]),
                  branch=int(a["family_branch"][i]), deviation=float(a["family_deviation"][i]),
                  ratio=float(a["family_ratio"][i]), within_limits=bool(a["family_within_limits"][i]),
                  found=int(a["family_found"][i]))
        for i in range(len(a["family_q"]))
    )
    hist = SearchHistory(**{n: a[f"history_{n}"] for n in _HISTORY})
    p1 = Phase1Result(method=str(a["phase1_method"]), target=a["phase1_target"],
                      direction=a["phase1_direction"], families=fam, history=hist,
                      iterations=int(a["phase1_counts"][0]), evaluations=int(a["phase1_counts"][1]))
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


def save_csv(plan: HittingPlan, path: str | Path) -> Path:
    """One row per control period: ``t``, then ``q_*``, ``qd_*``, ``qdd_*``, ``tau_*``,
    ``tau_hold_*`` per joint (SI units: s, rad, rad/s, rad/s^2, N m). Written atomically."""
    cols = ["t"] + [f"{kind}_{j}" for kind in ("q", "qd", "qdd", "tau", "tau_hold")
                    for j in plan.joint_names]
    table = np.column_stack([plan.t, plan.q, plan.qd, plan.qdd, plan.tau, plan.tau_hold])

    def write(fh: IO[bytes]) -> None:
        np.savetxt(fh, table, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")

    return write_atomically(path, write)
