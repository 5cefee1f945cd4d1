"""``dynshape trace``: trace an end-effector path with u_max along its tangent (issue 25).

The path is a CSV of points (``--path``), a line (``--line``) or a circular arc (``--arc``, angles in
degrees in the plane of the first two task coordinates); the timing a duration (rest to rest, smooth
time scaling) or a constant speed. The trace (:func:`~dynshape.planning.trace.trace_path`) is
predicted under the noise (the linear covariance) and, with ``--trials N`` (N >= 2), judged by an
N-trial open-loop Monte Carlo (:func:`~dynshape.planning.trace_check.simulate_trace`). ``--out``
writes the trace as NPZ (a plan's layout plus the path), ``--ros-json`` as a ROS ``JointTrajectory``,
``--plot`` a figure comparing the three methods; every file atomically.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_json_arg,
    add_noise_args,
    add_quiet_arg,
    arm_from_args,
    noise_from_args,
)
from dynshape.cli.output import emit
from dynshape.errors import InvalidInputError

__all__ = ["DEFAULT_TRIALS", "add_arguments", "path_from_args", "run"]

#: Monte-Carlo trials without ``--trials``.
DEFAULT_TRIALS = 1000


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("the path (one of)")
    g.add_argument("--path", metavar="PATH.csv", help="points, one row per point (an optional first column "
                                                      "of times under a header 't')")
    g.add_argument("--line", type=float, nargs="+", metavar="X", help="X0 Y0 [Z0] X1 Y1 [Z1] in m")
    g.add_argument("--arc", type=float, nargs="+", metavar="X",
                   help="CX CY [CZ] R A0 A1: centre and radius in m, start and end angle in deg")
    t = p.add_argument_group("the timing (one of; a CSV with times needs neither)")
    t.add_argument("--duration", type=float, metavar="S", help="rest to rest in S seconds")
    t.add_argument("--speed", type=float, metavar="V", help="at a constant V m/s")
    p.add_argument("--method", choices=("shaped", "min-norm", "manipulability"), default="shaped",
                   help="redundancy resolution (default shaped: u_max along the tangent)")
    p.add_argument("--free-joint", metavar="JOINT", default=None,
                   help="the joint whose angle is the redundancy coordinate (default: the first joint with "
                        "which the path's first point is reachable)")
    p.add_argument("--start-deg", type=float, nargs="+", metavar="DEG", default=None,
                   help="start configuration in deg (on the path's first point; default: the method's own)")
    add_noise_args(p, default=f"default {PAPER_VARIANCE[0]:g} for every joint, the paper's reading")
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS, metavar="N",
                   help=f"Monte-Carlo trials (default {DEFAULT_TRIALS}; 0 for the prediction only)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--out", metavar="TRACE.npz", default=None, help="write the trace as NPZ")
    p.add_argument("--ros-json", metavar="PATH.json", default=None,
                   help="write the trace as a ROS JointTrajectory message in JSON")
    p.add_argument("--plot", metavar="FIGURE.png", default=None,
                   help="plot the path, the arm along it, u_max and the predicted error ellipses, and "
                        "alignment and cross-track spread against path length for the three methods")
    add_arm_args(p)
    add_quiet_arg(p)
    add_json_arg(p)


def path_from_args(args: argparse.Namespace, m: int) -> Any:
    """The :class:`~dynshape.path.PathRequest` of ``--path`` / ``--line`` / ``--arc`` and the timing."""
    from dynshape.path import PathRequest

    given = [name for name in ("path", "line", "arc") if getattr(args, name) is not None]
    if len(given) != 1:
        raise InvalidInputError("give the path: one of --path PATH.csv, --line, --arc"
                                + (f" (got {', '.join('--' + g for g in given)})" if given else ""))
    timing = {k: v for k, v in (("duration", args.duration), ("speed", args.speed)) if v is not None}
    start = None if args.start_deg is None else np.deg2rad(args.start_deg)
    if args.path is not None:
        return PathRequest.from_csv(args.path, start=start, **timing)
    if args.line is not None:
        if len(args.line) != 2 * m:
            raise InvalidInputError(f"--line needs {2 * m} numbers for a task of {m} coordinates "
                                    f"(X0 Y0{' Z0' if m == 3 else ''} X1 Y1{' Z1' if m == 3 else ''}), "
                                    f"got {len(args.line)}")
        return PathRequest.line(args.line[:m], args.line[m:], start=start, **timing)
    if len(args.arc) != m + 3:
        raise InvalidInputError(f"--arc needs {m + 3} numbers for a task of {m} coordinates "
                                f"(CX CY{' CZ' if m == 3 else ''} R A0 A1), got {len(args.arc)}")
    *centre, radius, a0, a1 = args.arc
    return PathRequest.arc(centre, radius, np.deg2rad(a0), np.deg2rad(a1), start=start, **timing)


def run(args: argparse.Namespace) -> int:
    from dynshape.fileio import check_output_file
    from dynshape.planning.ros import joint_trajectory
    from dynshape.planning.trace import METHODS, trace_path
    from dynshape.planning.trace_check import simulate_trace
    from dynshape.progress import stage_display

    arm = arm_from_args(args)
    path = path_from_args(args, arm.m)
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE)
    free = None
    if args.free_joint is not None:
        if args.free_joint not in arm.joint_names:
            raise InvalidInputError(f"--free-joint '{args.free_joint}' is not a joint of the arm; its joints "
                                    f"are {', '.join(arm.joint_names)}")
        free = arm.joint_names.index(args.free_joint)
    if args.trials != 0 and args.trials < 2:
        raise InvalidInputError(f"--trials must be 0 (no Monte Carlo) or at least 2, got {args.trials}")
    for flag in ("out", "ros_json", "plot"):
        if getattr(args, flag) is not None:
            check_output_file(getattr(args, flag))
    others = [m for m in METHODS if m != args.method] if args.plot else []
    stages = 1 + (args.trials > 0) + len(others)
    start = time.perf_counter()
    bar, on_stage = stage_display("trace", stages, quiet=args.quiet, start=start)
    with bar:
        on_stage(f"[1/{stages}] tracing the path ({args.method})")
        trace = trace_path(arm, path, noise, method=args.method, free_joint=free)
        sim = None
        if args.trials > 0:
            on_stage(f"[2/{stages}] {args.trials} noisy trials")
            sim = simulate_trace(arm, trace, noise, trials=args.trials, seed=args.seed, progress=False)
        compared = {args.method: trace}
        for i, m in enumerate(others):
            on_stage(f"[{2 + (sim is not None) + i}/{stages}] tracing the path ({m}) for the plot")
            compared[m] = trace_path(arm, path, noise, method=m, free_joint=free)
    if args.out is not None:
        trace.save(args.out)
    if args.ros_json is not None:
        joint_trajectory(trace).save(args.ros_json)
    if args.plot is not None:
        from dynshape.report.trace_plots import plot_traces

        plot_traces(arm, compared, args.plot)
    s = trace.summary()
    payload: dict[str, Any] = {
        "method": trace.method, "path": path.describe(), "length_m": path.length, "duration_s": path.duration,
        "alignment_mean_deg": s["alignment_mean_deg"], "alignment_max_deg": s["alignment_max_deg"],
        "cross_track_std_mm": {"predicted": {"mean": s["cross_track_std_mm_mean"],
                                             "worst": s["cross_track_std_mm_worst"]}},
        "along_track_std_mm": {"predicted": {"mean": s["along_track_std_mm_mean"],
                                             "worst": s["along_track_std_mm_worst"]}},
        "tracking_error_mm": s["tracking_error_mm"],
        "peak_torque_ratio": float(np.max(np.abs(trace.nominal.tau) / arm.torque_limits)),
        "noise": noise.describe(), "trials": 0 if sim is None else sim.trials,
        "planning_seconds": trace.seconds, "seconds": time.perf_counter() - start,
    }
    if sim is not None:
        r = sim.summary()
        payload["cross_track_std_mm"]["simulated"] = {"mean": r["cross_track_std_mm_mean"],
                                                      "worst": r["cross_track_std_mm_worst"]}
        payload["along_track_std_mm"]["simulated"] = {"mean": r["along_track_std_mm_mean"],
                                                      "worst": r["along_track_std_mm_worst"]}
    ct, at = payload["cross_track_std_mm"], payload["along_track_std_mm"]

    def pair(d: dict[str, Any]) -> str:
        return f"{d['mean']:.2f} mean, {d['worst']:.2f} worst"

    lines = [
        f"{trace.method} trace of a {path.describe()}: tracking error {s['tracking_error_mm']:.2g} mm, peak "
        f"torque {100 * payload['peak_torque_ratio']:.0f} % of the limit, planned in {trace.seconds:.2f} s",
        f"u_max vs tangent {s['alignment_mean_deg']:.1f} deg mean, {s['alignment_max_deg']:.1f} deg max",
        f"cross-track std predicted {pair(ct['predicted'])} mm"
        + (f"; simulated ({sim.trials} trials) {pair(ct['simulated'])} mm" if sim else ""),
        f"along-track std predicted {pair(at['predicted'])} mm"
        + (f"; simulated {pair(at['simulated'])} mm" if sim else ""),
    ]
    emit(args, payload, "\n".join(lines))
    return 0
