"""``dynshape plan``: plan a hit and write it as NPZ (and CSV, and a ROS message).

Two planners, picked with ``--objective``: ``paper`` (the paper's three phases, u_max along the
path) and ``robust`` (the task planner: the swing that maximises the predicted success of the task
under the noise given; ``hit-probability`` is accepted as another name for it). The task flags
(:func:`~dynshape.cli.task_options.add_hit_task_args`: the start, the hit time, the run-up, the
ball, the success tolerance; docs/design.md §8) go with ``robust``; the paper's planner chooses its
own start and duration for a ball at rest and takes only the tolerance, recorded with the plan.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from dynshape.cli.control_options import (
    add_controller_args,
    controller_from_args,
    controller_lines,
    controller_payload,
    rate_limit_from_args,
)
from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_bat_args,
    add_json_arg,
    add_model_error_arg,
    add_noise_args,
    arm_from_args,
    model_error_from_args,
    noise_from_args,
)
from dynshape.cli.output import emit, fmt, run_up, task_keys
from dynshape.cli.task_options import (
    add_hit_task_args,
    add_task_args,
    hit_task_flags_given,
    task_from_args,
)
from dynshape.errors import InfeasibleError, InvalidInputError

__all__ = ["OBJECTIVES", "ROS_TARGETS", "add_arguments", "plan_for_task", "run"]

#: The planners a user picks with ``--objective``, and the other names accepted for them.
OBJECTIVES = {"paper": "paper", "robust": "robust", "hit-probability": "robust"}
#: ``--ros-target``: the keys of :data:`dynshape.planning.export_target.ROS_TARGETS` (spelled here, so that
#: ``plan --help`` imports no planner).
ROS_TARGETS = ("jtc-pid", "position-effort", "franka-fci")
#: The task flags the paper's planner has no use for, and why.
PAPER_CHOOSES = {"start_deg": "chooses its own start",
                 "start_velocity_deg": "starts at rest from its own start",
                 "hit_time": "chooses its own duration", "hit_time_window": "chooses its own duration",
                 "min_run_up": "chooses its own path", "ball_velocity": "plans for a ball at rest"}


def plan_for_task(arm: Any, task: Any, noise: Any, *, seed: int, method: str, k: str | float,
                  budget: int | None = None, model_error: Any = None, controller: Any = None) -> Any:
    """The task planner's plan of ``task`` under ``noise`` (:func:`dynshape.planning.plan_task`,
    docs/design.md §8), carrying the task; seeded, as ``plan_hit(objective='robust')`` seeds it, by
    the paper's plan of the same target and velocity (phase 1 by ``method`` and ``seed``, eq. (6)'s
    ``k``) where the paper's planner finds one (a seed, not a gate), in ``budget`` predictions
    (default the planner's), predicted under ``model_error`` if given (a plant per trial) and for
    ``controller`` (a feedback :class:`~dynshape.control.Controller`; ``None``: open loop)."""
    from dataclasses import replace

    from dynshape.errors import InfeasibleError
    from dynshape.planning import plan_hit, plan_task

    try:
        paper = plan_hit(arm, task.target, task.velocity, method=method, seed=seed, k=k)
    except InfeasibleError:
        paper = None
    plan = plan_task(arm, task, noise, seed=seed, paper=paper, budget=budget, model_error=model_error,
                     controller=controller)
    return plan if getattr(plan, "task", None) is not None else replace(plan, task=task)


def _parse_k(text: str) -> str | float:
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        raise InvalidInputError(f"--k must be 'auto' or a number, got '{text}'") from None
    if not np.isfinite(value):
        raise InvalidInputError(f"--k must be finite, got '{text}'")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_task_args(p)
    add_hit_task_args(p, where=" (with --objective robust; the paper's planner takes only "
                               "--direction-tolerance-deg)")
    p.add_argument("--method", choices=("auto", "scan", "random", "manifold"), default="auto",
                   help="phase-1 search (default auto: the paper's scan on a planar 3R arm, else the "
                        "search over the self-motion manifold)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random search (default 0)")
    p.add_argument("--k", default="auto", metavar="auto|VALUE",
                   help="null-space vector of eq. (6): 'auto' or a number k (k * ones)")
    p.add_argument("--objective", choices=tuple(OBJECTIVES), default="paper", metavar="paper|robust",
                   help="the planner: paper (default: u_max along the path) or robust (maximise the "
                        "predicted P(hit) under the noise below); 'hit-probability' is another name for "
                        "robust")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="predictions the robust planner may spend (default 300 for a planar task whose "
                        "duration is held, 800 where it is free or in a window, 300 for a 3-D task; at "
                        "most 100000)")
    add_noise_args(p, default=f"with robust; default {PAPER_VARIANCE[0]:g} for every joint")
    add_model_error_arg(p, what="with robust, the planner predicts the success as if every trial")
    add_controller_args(p, what="the robust planner plans for and the export declares",
                        rate_help="largest change of the command in N m/s, one for all or one per joint: the "
                                  "controller's limit, and the export's (--ros-target; default 1000 for "
                                  "franka-fci, none otherwise)")
    add_bat_args(p)
    p.add_argument("--out", required=True, metavar="PATH", help="plan file to write (.npz)")
    p.add_argument("--csv", metavar="PATH", help="also write one CSV row per control period")
    p.add_argument("--ros-json", metavar="PATH",
                   help="also write a ROS trajectory_msgs/JointTrajectory message as JSON (one point per "
                        "control period, effort = the torque held over it)")
    p.add_argument("--ros-target", choices=ROS_TARGETS, default=None, metavar="|".join(ROS_TARGETS),
                   help="declare the controller the exported plan is for (with --ros-json or --csv; "
                        "docs/guide/export.md): jtc-pid (ros2_control joint_trajectory_controller, PID plus "
                        "the effort), position-effort (command interfaces position and effort) or franka-fci "
                        "(Franka's torque interface: gravity and joint friction removed from the effort); "
                        "the file then carries the target, the controller's gains and the checks' flags "
                        "(torque rate above the limit, a 1 kHz hold that moves the hit more than 1 mm)")
    p.add_argument("--allow-failed-checks", action="store_true",
                   help="write the plan even if it fails its own checks (default: exit 2, nothing written)")
    add_arm_args(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from dynshape.fileio import atomic_write_all, check_output_files
    from dynshape.planning import plan_hit
    from dynshape.progress import stage_display

    outputs = [("--out", args.out, ".npz"), ("--csv", args.csv, ".csv"),
               ("--ros-json", args.ros_json, ".json")]
    check_output_files(outputs)  # every output checked, and distinct, before planning (docs/guide/errors.md)
    arm = arm_from_args(args)
    robust = OBJECTIVES[args.objective] == "robust"
    if not robust:
        for dest, why in PAPER_CHOOSES.items():
            if getattr(args, dest) is not None:
                flag = hit_task_flags_given(args, (dest,))[0]
                raise InvalidInputError(f"{flag}: the paper's planner (--objective paper) {why}; {flag} goes "
                                        "with --objective robust, the task planner")
    if not robust and any(v is not None for v in (args.noise_variance, args.noise_period, args.noise_model,
                                                  args.noise_k, args.gain_error, args.bat_width,
                                                  args.ball_diameter)):
        raise InvalidInputError("--noise-variance, --noise-period, --noise-model, --noise-k, --gain-error, "
                                "--bat-width and --ball-diameter go with --objective robust (or its other "
                                "name, --objective hit-probability)")
    if args.model_error is not None and not robust:
        raise InvalidInputError("--model-error goes with --objective robust (the planner that predicts)")
    if args.ros_target is not None and args.ros_json is None and args.csv is None:
        raise InvalidInputError("--ros-target declares the controller of an exported plan: it needs "
                                "--ros-json PATH or --csv PATH")
    controller = controller_from_args(args, arm, rate_alone=args.ros_target is not None)
    if controller is not None and not robust and args.ros_target is None:
        raise InvalidInputError(f"--controller {args.controller} goes with --objective robust (the planner "
                                "that plans for it) or --ros-target (the export that declares its gains)")
    if args.budget is not None and not robust:
        raise InvalidInputError("--budget goes with --objective robust (the task planner)")
    from dynshape.planning.robust import MIN_BUDGET
    from dynshape.validation import as_count

    budget = None if args.budget is None else as_count("--budget", args.budget, minimum=MIN_BUDGET,
                                                         maximum=100_000)
    task = task_from_args(args, arm)  # the bat's and ball's sizes: the paper's unless given
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE, arm=arm) if robust else None
    k = _parse_k(args.k)
    bar, on_stage = stage_display("plan", 2, lines=False)  # on a terminal only (compiling takes seconds)
    with bar:
        on_stage(f"[1/2] planning ({OBJECTIVES[args.objective]})")
        if robust:
            plan = plan_for_task(arm, task, noise, seed=args.seed, method=args.method, k=k, budget=budget,
                                 model_error=model_error_from_args(args), controller=controller)
        else:
            plan = replace(plan_hit(arm, task.target, task.velocity, method=args.method, seed=args.seed, k=k),
                           task=task)
        on_stage("[2/2] checking the plan")
        check = plan.verify(arm)
    if not check.ok and not args.allow_failed_checks:
        raise InfeasibleError(
            f"the plan fails its own checks: {'; '.join(check.failures())}; nothing written. Ask for another "
            "target or velocity, or keep it anyway with --allow-failed-checks"
        )
    from dynshape.planning.export_target import export_csv_writer, export_target
    from dynshape.planning.ros import joint_trajectory

    target = None
    if args.ros_target is not None:
        target = export_target(arm, plan, args.ros_target, controller=controller,
                               rate_limit=rate_limit_from_args(args, arm.n))
    writers = {"--out": plan.npz_writer,
               "--csv": plan.csv_writer if target is None else lambda: export_csv_writer(plan, target),
               "--ros-json": lambda: joint_trajectory(plan, target).json_writer()}
    out = atomic_write_all([(path, writers[flag]()) for flag, path, _ in outputs if path is not None])[0]
    if target is not None and target.warning() is not None:
        print(f"dynshape plan: warning: {target.warning()}", file=sys.stderr, flush=True)
    emitted = _emit_robust if robust else _emit_paper
    return emitted(args, plan, out, check, _export_keys(plan, controller, target))


def _export_keys(plan: Any, controller: Any, target: Any) -> tuple[dict[str, Any], list[str]]:
    """The ``--json`` keys ``controller`` and ``export`` (where given) and their text lines."""
    keys = controller_payload(controller)
    lines = controller_lines(controller)
    if target is not None:
        keys["export"] = target.summary(tuple(plan.joint_names))
        rate = ", ".join(f"{r:.0f}" for r in target.rate)
        shift = ("" if target.hold_shift is None
                 else f", 1 kHz hold moves the hit {1e3 * target.hold_shift:.3f} mm")
        lines.append(f"export for {target.target}: torque rate ({rate}) N m/s{shift}; "
                     f"flags: {'; '.join(target.flags) or 'none'}")
    return keys, lines


def _emit_paper(args: argparse.Namespace, plan: Any, out: Any, check: Any,
                extra: tuple[dict[str, Any], list[str]]) -> int:
    """Print what the paper's planner chose (text, or JSON with --json)."""
    d = plan.details
    assert d is not None
    stats = {key: float(np.rad2deg(v)) for key, v in plan.alignment_stats.items()}
    chosen = d.phase1.families[d.chosen]
    payload = {
        "out": str(out),
        "target": plan.target.tolist(),
        "hit_velocity": plan.hit_velocity.tolist(),
        "achieved_velocity": plan.achieved_velocity.tolist(),
        "hitting_configuration_deg": np.rad2deg(chosen.q).tolist(),
        "deviation_deg": float(np.rad2deg(chosen.deviation)),
        "duration_s": plan.swing_duration,
        "braking_s": float(plan.t[-1] - plan.t_hit),
        "peak_torque_ratio": dict(zip(plan.joint_names, plan.peak_torque_ratio.tolist())),
        "alignment_deg": stats,
        "families": [
            {"q_deg": np.rad2deg(f.q).tolist(), "deviation_deg": float(np.rad2deg(f.deviation)),
             "sigma_ratio": f.ratio, "within_limits": f.within_limits,
             "path_alignment_deg": float(np.rad2deg(a)) if np.isfinite(a) else None,
             "chosen": i == d.chosen}
            for i, (f, a) in enumerate(zip(d.phase1.families, d.family_alignment))
        ],
        "reference_path": {"length_m": d.reference.length, "stop": d.reference.stop_reason},
        "k": d.swing.k.tolist(),
        "planning_seconds": d.seconds.get("total"),
        "verified": check.ok,
        "failed_checks": list(check.failed),
    } | task_keys(plan, plan.task, None, None, None) | extra[0]  # the paper's planner predicts nothing
    ratio = ", ".join(f"{n} {r:.3f}" for n, r in zip(plan.joint_names, plan.peak_torque_ratio))
    lines = [
        f"hitting configuration {fmt(np.rad2deg(chosen.q), 3)} deg, u_max deviation "
        f"{np.rad2deg(chosen.deviation):.2e} deg (family {d.chosen + 1} of {len(d.phase1.families)})",
        f"swing {plan.swing_duration:.3f} s, braking {payload['braking_s']:.3f} s, "
        f"reference path {d.reference.length:.3f} m ({d.reference.stop_reason}), run-up "
        f"{1e3 * payload['run_up_m']:.0f} mm",
        f"hitting velocity {fmt(plan.achieved_velocity)} m/s (asked {fmt(plan.hit_velocity)})",
        f"peak torque / limit: {ratio}",
        f"u_max vs path tangent: mean {stats['mean']:.2f} deg, max {stats['max']:.2f} deg, "
        f"at the hit {stats['at_hit']:.1e} deg",
        f"checks: {'all passed' if check.ok else 'FAILED ' + ', '.join(check.failed)}; "
        f"planned in {d.seconds.get('total', float('nan')):.2f} s; wrote {out}",
        *extra[1],
    ]
    emit(args, payload, "\n".join(lines))
    return 0


def _emit_robust(args: argparse.Namespace, plan: Any, out: Any, check: Any,
                 extra: tuple[dict[str, Any], list[str]]) -> int:
    """Print what the task planner chose (text, or JSON with --json)."""
    c = plan.robust
    # the choice of plan_task names its predictions predicted_contact / _direction / _success; the
    # robust planner's before it, predicted_hit_probability (P(contact)) only
    p_contact = getattr(c, "predicted_contact", getattr(c, "predicted_hit_probability", None))
    p_direction, p_success = getattr(c, "predicted_direction", None), getattr(c, "predicted_success", None)
    h = plan.hit_index
    valid = getattr(c, "prediction_valid", None)
    payload = {
        "out": str(out), "objective": plan.objective,
        "predicted_hit_probability": p_contact, "prediction_valid": valid,
        "target": plan.target.tolist(), "hit_velocity": plan.hit_velocity.tolist(),
        "achieved_velocity": plan.achieved_velocity.tolist(),
        "hitting_configuration_deg": np.rad2deg(plan.q[h]).tolist(),
        "start_configuration_deg": np.rad2deg(plan.q[0]).tolist(),
        "path_scale": getattr(c, "path_scale", None), "null_speed_rad_s": getattr(c, "null_speed", None),
        "braking_s": float(plan.t[-1] - plan.t_hit),
        "peak_torque_ratio": dict(zip(plan.joint_names, plan.peak_torque_ratio.tolist())),
        "evaluations": int(c.history.shape[0]), "verified": check.ok, "failed_checks": list(check.failed),
        "duration_curve": _curve(c),
    } | task_keys(plan, plan.task, p_contact, p_direction, p_success) | extra[0]

    def pct(x: float | None) -> str:
        return "—" if x is None else f"{100 * x:.2f} %"

    ratio = ", ".join(f"{n} {r:.3f}" for n, r in zip(plan.joint_names, plan.peak_torque_ratio))
    text = "\n".join([
        f"objective robust: predicted P(hit) {pct(p_contact)} "
        f"({'valid' if valid or valid is None else 'prediction NOT VALID there'}), "
        f"{c.history.shape[0]} predictions; P(direction | hit) {pct(p_direction)}, "
        f"P(success) {pct(p_success)}",
        f"hitting configuration {fmt(np.rad2deg(plan.q[h]), 3)} deg, swing {plan.swing_duration:.3f} s from "
        f"{fmt(np.rad2deg(plan.q[0]), 3)} deg, run-up {1e3 * run_up(plan):.0f} mm",
        f"hitting velocity {fmt(plan.achieved_velocity)} m/s (asked {fmt(plan.hit_velocity)}); "
        f"peak torque / limit: {ratio}",
        *_curve_lines(payload["duration_curve"]),
        f"checks: {'all passed' if check.ok else 'FAILED ' + ', '.join(check.failed)}; wrote {out}",
        *extra[1],
    ])
    emit(args, payload, text)
    return 0


def _curve(choice: Any) -> list[list[float]]:
    """The best predicted success the search found at each swing duration, ``[[T s, P], ...]``
    (empty for a fixed duration or a plan without the curve)."""
    curve = np.asarray(getattr(choice, "duration_curve", np.zeros((0, 2))), dtype=float)
    return [] if curve.ndim != 2 or curve.shape[0] < 2 else [[float(t), float(p)] for t, p in curve
                                                             if np.isfinite(t) and np.isfinite(p)]


def _curve_lines(curve: list[list[float]]) -> list[str]:
    """One line: the best predicted success by swing duration (the duration free), at most eight
    durations evenly spread and the best one (the whole curve is in ``--json``)."""
    if not curve:
        return []
    best = max(range(len(curve)), key=lambda i: curve[i][1])
    keep = sorted(set(np.linspace(0, len(curve) - 1, min(8, len(curve))).round().astype(int)) | {best})
    return ["best predicted success by swing duration: "
            + ", ".join(f"{1e3 * curve[i][0]:.0f} ms {100 * curve[i][1]:.1f} %"
                        + (" (best)" if i == best else "") for i in keep)]
