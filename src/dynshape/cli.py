"""The ``dynshape`` command: thin wrappers that parse, call the public API, print or write.

Degrees at the command line, radians inside. Every library error becomes one line on stderr and
exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from dynshape import paper
from dynshape.errors import DynshapeError, InfeasibleError, InvalidInputError, OutputError

__all__ = ["main"]

Handler = Callable[[argparse.Namespace], int]
#: Noisy trials drawn as ghosts in the animation of ``dynshape reproduce``.
ANIMATION_GHOSTS = 10


# -- shared arguments ----------------------------------------------------------------------------
def _add_threads_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of the Monte Carlo (default: numba 1, mujoco every core); the numbers "
                        "are the same on any count")


def _add_arm_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("arm (default: the built-in reference arm)")
    g.add_argument("--urdf", metavar="PATH", help="URDF of the arm")
    g.add_argument("--tip", metavar="FRAME", help="task frame (required with --urdf)")
    g.add_argument(
        "--task-axes", default=None, metavar="AXES",
        help="task coordinates, e.g. 'xy' or 'xyz' (default: xy for the reference arm, else xyz)",
    )
    g.add_argument(
        "--gravity", type=float, nargs=3, metavar=("GX", "GY", "GZ"), default=None,
        help="gravity in m/s^2 (default: none for the reference arm, 0 0 -9.81 for a URDF)",
    )
    g.add_argument("--lock", action="append", default=[], metavar="JOINT=VALUE",
                   help="fix a joint (a gripper, a finger) at VALUE in rad or m; repeatable")
    g.add_argument("--joint-dynamics", choices=("refuse", "ignore"), default="refuse",
                   help="URDF joint damping and friction: refuse such an arm (default) or ignore them in "
                        "every engine alike")


def _add_task_args(p: argparse.ArgumentParser) -> None:
    """``--target`` / ``--velocity``, as many numbers as the task has coordinates (:func:`_task_vector`)."""
    p.add_argument("--target", type=float, nargs="+", required=True, metavar="X",
                   help="ball position in m, one number per task coordinate (e.g. X Y, or X Y Z)")
    p.add_argument("--velocity", type=float, nargs="+", required=True, metavar="V",
                   help="hitting velocity in m/s, one number per task coordinate")


def _add_noise_args(p: argparse.ArgumentParser, *, default: str) -> None:
    """``--noise-variance`` / ``--noise-period`` (read by :func:`_noise_from_args`); ``default`` says
    what happens without them."""
    p.add_argument("--noise-variance", type=float, nargs="+", default=None, metavar="S2",
                   help="per-sample torque-noise variance in N^2 m^2, one per joint or one for all "
                        f"({default})")
    p.add_argument("--noise-period", type=float, default=None, metavar="SECONDS",
                   help="noise sample period in s with --noise-variance (default 1e-4)")


def _add_bat_args(p: argparse.ArgumentParser) -> None:
    """``--bat-width`` / ``--ball-diameter`` (read by :func:`_bat_sizes`; default the paper's)."""
    p.add_argument("--bat-width", type=float, default=None, metavar="M",
                   help=f"bat width in m (default {paper.BAT_WIDTH:g})")
    p.add_argument("--ball-diameter", type=float, default=None, metavar="M",
                   help=f"ball diameter in m (default {paper.BALL_DIAMETER:g})")


def _bat_sizes(args: argparse.Namespace) -> dict[str, float]:
    """The ``bat_and_ball`` sizes of the flags, the paper's where not given."""
    return {"bat_width": paper.BAT_WIDTH if args.bat_width is None else args.bat_width,
            "ball_diameter": paper.BALL_DIAMETER if args.ball_diameter is None else args.ball_diameter}


def _arm_from_args(args: argparse.Namespace):
    from dynshape.model import REFERENCE_TIP, Arm, reference_urdf_path

    if args.urdf is None and args.tip is not None and args.tip != REFERENCE_TIP:
        raise InvalidInputError("--tip needs --urdf (the reference arm's task frame is 'tip')")
    if args.urdf is not None and args.tip is None:
        raise InvalidInputError("--urdf needs --tip FRAME, the name of the task frame")
    if args.tip is not None and not args.tip.strip():
        raise InvalidInputError("--tip must name a frame, got an empty name")
    if args.urdf is not None and not args.urdf.strip():
        raise InvalidInputError("--urdf must be a path, got an empty one")
    reference = args.urdf is None
    axes_text = args.task_axes if args.task_axes is not None else ("xy" if reference else "xyz")
    if not axes_text or any(c not in "xyz" for c in axes_text):
        raise InvalidInputError(f"--task-axes must be 1 to 3 letters from 'xyz', got '{axes_text}'")
    axes = tuple("xyz".index(c) for c in axes_text)
    gravity = args.gravity if args.gravity is not None else ((0, 0, 0) if reference else (0, 0, -9.81))
    path = reference_urdf_path() if reference else args.urdf
    extra: dict[str, Any] = {}
    if getattr(args, "lock", None):
        extra["lock"] = _parse_locks(args.lock)
    if getattr(args, "joint_dynamics", "refuse") != "refuse":
        extra["joint_dynamics"] = args.joint_dynamics
    return Arm(path, args.tip or REFERENCE_TIP, task_axes=axes, gravity=gravity, **extra)


def _parse_locks(items: Sequence[str]) -> dict[str, float]:
    """``--lock JOINT=VALUE`` flags as ``{joint: value}``."""
    locks: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value) if sep and name.strip() else None
        except ValueError:
            number = None
        if number is None:
            raise InvalidInputError(f"--lock '{item}' must be JOINT=VALUE with VALUE a number in rad or m, "
                                    "e.g. --lock panda_finger_joint1=0.02")
        if name.strip() in locks:
            raise InvalidInputError(f"--lock names joint '{name.strip()}' twice")
        locks[name.strip()] = number
    return locks


def _task_vector(arm: Any, flag: str, values: Sequence[float], unit: str) -> np.ndarray:
    """``--target`` / ``--velocity``: exactly as many numbers as the task has coordinates."""
    axes = "".join("xyz"[a] for a in arm.task_axes)
    if len(values) != arm.m:
        raise InvalidInputError(f"{flag} takes {arm.m} numbers in {unit}, one per task coordinate ({axes}), "
                                f"got {len(values)}")
    return np.asarray(values, dtype=float)


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    if getattr(args, "json", False):
        print(json.dumps(payload, indent=2))
    else:
        print(text)


def _fmt(v: np.ndarray, digits: int = 4) -> str:
    return "(" + ", ".join(f"{x:.{digits}f}" for x in np.ravel(v)) + ")"


# -- commands ------------------------------------------------------------------------------------
def _cmd_info(args: argparse.Namespace) -> int:
    arm = _arm_from_args(args)
    maxima = arm.mass_matrix_diagonal_maxima()
    links = arm.link_parameters()
    payload = {
        "urdf": str(arm.urdf_path),
        "tip_frame": arm.tip_frame,
        "task_axes": ["xyz"[a] for a in arm.task_axes],
        "gravity": arm.gravity.tolist(),
        "joints": [
            {
                "name": name,
                "lower_deg": float(np.rad2deg(lo)) if np.isfinite(lo) else None,  # None: unbounded
                "upper_deg": float(np.rad2deg(hi)) if np.isfinite(hi) else None,
                "torque_limit": float(tl),
                "mass": lp.mass,
                "com": lp.com.tolist(),
                "inertia_com": lp.inertia.tolist(),
                "offset": lp.offset.tolist(),
            }
            for name, lo, hi, tl, lp in zip(
                arm.joint_names, arm.lower_limits, arm.upper_limits, arm.torque_limits, links
            )
        ],
        "mass_matrix_diagonal_max": maxima.tolist(),
    }
    lines = [
        f"arm: {arm.urdf_path.name}  task frame '{arm.tip_frame}'  "
        f"task {''.join('xyz'[a] for a in arm.task_axes)}  gravity {_fmt(arm.gravity, 2)} m/s^2",
        f"{'joint':<22}{'limits [deg]':>22}{'torque [N m]':>14}{'mass [kg]':>11}"
        f"{'offset [m]':>24}{'COM [m]':>24}",
    ]
    for j in payload["joints"]:
        lim = ("continuous" if j["lower_deg"] is None or j["upper_deg"] is None
               else f"{j['lower_deg']:.1f} .. {j['upper_deg']:.1f}")
        lines.append(
            f"{j['name']:<22}{lim:>22}{j['torque_limit']:>14.2f}{j['mass']:>11.3f}"
            f"{_fmt(np.array(j['offset']), 3):>24}{_fmt(np.array(j['com']), 3):>24}"
        )
    lines.append(f"mass matrix diagonal maxima over the joint range: {_fmt(maxima, 3)} kg m^2")
    _emit(args, payload, "\n".join(lines))
    return 0


def _noise_from_args(args: argparse.Namespace, n: int, *, default: Sequence[float] | None = None) -> Any:
    """The GaussianWhiteNoise of ``--noise-variance`` / ``--noise-period``; without a variance, the
    ``default`` variance, or None when there is no default (``singular``: W = identity)."""
    from dynshape.noise import DEFAULT_NOISE_PERIOD, GaussianWhiteNoise

    if args.noise_variance is None and default is None:
        if args.noise_period is not None:
            raise InvalidInputError("--noise-period needs --noise-variance (without both, W = identity)")
        return None
    given = args.noise_variance if args.noise_variance is not None else default
    if len(given) not in (1, n):
        raise InvalidInputError(
            f"--noise-variance needs 1 value (for every joint) or {n}, one per joint, "
            f"got {len(given)}"
        )
    variance = np.broadcast_to(np.asarray(given, dtype=float), (n,))
    period = DEFAULT_NOISE_PERIOD if args.noise_period is None else args.noise_period
    try:
        return GaussianWhiteNoise(variance.copy(), period=period)
    except InvalidInputError as exc:
        flag = "--noise-period" if "period" in str(exc) else "--noise-variance"
        raise InvalidInputError(f"{flag}: {exc}") from None


def _cmd_singular(args: argparse.Namespace) -> int:
    from dynshape.analysis import singular_directions

    arm = _arm_from_args(args)
    q = np.deg2rad(arm.check_q(args.q_deg, "--q-deg"))  # the library's check names the flag
    if args.horizon is None and (args.noise_variance is not None or args.noise_period is not None):
        raise InvalidInputError("--noise-variance and --noise-period need --horizon")
    nd = None
    if args.horizon is not None:
        from dynshape.analysis.noise_at_rest import noise_direction
        from dynshape.validation import as_positive

        horizon = as_positive("--horizon", args.horizon)
        nd = noise_direction(arm, q, horizon, noise=_noise_from_args(args, arm.n))
    sd = singular_directions(arm, q)
    pos = arm.position(q)
    payload: dict[str, Any] = {
        "q_deg": list(map(float, args.q_deg)),
        "position": pos.tolist(),
        "sigma": sd.sigma.tolist(),
        "u_max": sd.u_max.tolist(),
        "ratio": float(sd.ratio) if np.isfinite(sd.ratio) else None,
    }
    lines = [
        f"task point  {_fmt(pos)} m",
        f"sigma       {_fmt(sd.sigma)}",
        f"u_max       {_fmt(sd.u_max)}",
        f"sigma1/sigma2 {float(sd.ratio):.3f}",
    ]
    if nd is not None:
        payload["noise_direction"] = {
            "horizon_s": nd.horizon,
            "direction": nd.direction.tolist(),
            "std_m": nd.std.tolist(),
            "covariance_m2": nd.covariance.tolist(),
            "angle_to_u_max_deg": float(np.rad2deg(nd.angle_to_u_max)),
        }
        lines += [
            f"noise dir   {_fmt(nd.direction)}  (white torque noise from rest over {nd.horizon:g} s)",
            f"noise std   {_fmt(nd.std * 1e3, 3)} mm  {np.rad2deg(nd.angle_to_u_max):.2f} deg from u_max",
        ]
    _emit(args, payload, "\n".join(lines))
    return 0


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


def _cmd_plan(args: argparse.Namespace) -> int:
    from dynshape.fileio import check_output_file
    from dynshape.planning import plan_hit

    for flag, value in (("--out", args.out), ("--csv", args.csv), ("--ros-json", args.ros_json)):
        try:
            if value is not None:
                check_output_file(value)  # fail before planning, with the writer's own check
        except OutputError as exc:
            raise OutputError(f"{flag}: {exc}") from None
    if args.csv is not None and os.path.realpath(args.csv) == os.path.realpath(args.out):
        raise OutputError(f"--csv '{args.csv}' is the --out file; give the CSV another name")
    arm = _arm_from_args(args)
    target = _task_vector(arm, "--target", args.target, "m")
    velocity = _task_vector(arm, "--velocity", args.velocity, "m/s")
    robust = args.objective == "hit-probability"
    if not robust and any(v is not None for v in (args.noise_variance, args.noise_period, args.bat_width,
                                                  args.ball_diameter)):
        raise InvalidInputError("--noise-variance, --noise-period, --bat-width and --ball-diameter go with "
                                "--objective hit-probability")
    extra: dict[str, Any] = {}
    if robust:
        from dynshape.analysis import bat_and_ball
        from dynshape.paper import NOISE_VARIANCE

        extra["noise"] = _noise_from_args(args, arm.n, default=(NOISE_VARIANCE[0],))
        if args.bat_width is not None or args.ball_diameter is not None:  # sizes; mounted per candidate
            extra["geometry"] = bat_and_ball(arm, arm.range_middle, velocity, target=target,
                                             **_bat_sizes(args))
    plan = plan_hit(arm, target, velocity, method=args.method, seed=args.seed,
                    k=_parse_k(args.k), objective=args.objective, **extra)
    check = plan.verify(arm)
    if not check.ok and not args.allow_failed_checks:
        raise InfeasibleError(
            f"the plan fails its own checks ({', '.join(check.failed)}); nothing written. Ask for another "
            "target or velocity, or keep it anyway with --allow-failed-checks"
        )
    out = plan.save(args.out)
    if args.csv:
        plan.save_csv(args.csv)
    if args.ros_json:
        plan.save_ros_json(args.ros_json)
    if robust:
        return _emit_robust(args, arm, plan, out, check)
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
    }
    ratio = ", ".join(f"{n} {r:.3f}" for n, r in zip(plan.joint_names, plan.peak_torque_ratio))
    lines = [
        f"hitting configuration {_fmt(np.rad2deg(chosen.q), 3)} deg, u_max deviation "
        f"{np.rad2deg(chosen.deviation):.2e} deg (family {d.chosen + 1} of {len(d.phase1.families)})",
        f"swing {plan.swing_duration:.3f} s, braking {payload['braking_s']:.3f} s, "
        f"reference path {d.reference.length:.3f} m ({d.reference.stop_reason})",
        f"hitting velocity {_fmt(plan.achieved_velocity)} m/s (asked {_fmt(plan.hit_velocity)})",
        f"peak torque / limit: {ratio}",
        f"u_max vs path tangent: mean {stats['mean']:.2f} deg, max {stats['max']:.2f} deg, "
        f"at the hit {stats['at_hit']:.1e} deg",
        f"checks: {'all passed' if check.ok else 'FAILED ' + ', '.join(check.failed)}; "
        f"planned in {d.seconds.get('total', float('nan')):.2f} s; wrote {out}",
    ]
    _emit(args, payload, "\n".join(lines))
    return 0


def _emit_robust(args: argparse.Namespace, arm: Any, plan: Any, out: Any, check: Any) -> int:
    """Print what the hit-probability planner chose (text, or JSON with --json)."""
    c = plan.robust
    payload = {
        "out": str(out), "objective": plan.objective,
        "predicted_hit_probability": c.predicted_hit_probability, "prediction_valid": c.prediction_valid,
        "target": plan.target.tolist(), "hit_velocity": plan.hit_velocity.tolist(),
        "achieved_velocity": plan.achieved_velocity.tolist(),
        "hitting_configuration_deg": np.rad2deg(c.q_hit).tolist(),
        "start_configuration_deg": np.rad2deg(c.q_start).tolist(),
        "duration_s": plan.swing_duration, "path_scale": c.path_scale, "null_speed_rad_s": c.null_speed,
        "braking_s": float(plan.t[-1] - plan.t_hit),
        "peak_torque_ratio": dict(zip(plan.joint_names, plan.peak_torque_ratio.tolist())),
        "evaluations": int(c.history.shape[0]), "verified": check.ok, "failed_checks": list(check.failed),
    }
    ratio = ", ".join(f"{n} {r:.3f}" for n, r in zip(plan.joint_names, plan.peak_torque_ratio))
    text = "\n".join([
        f"objective hit-probability: predicted P(hit) {100 * c.predicted_hit_probability:.2f} % "
        f"({'valid' if c.prediction_valid else 'prediction NOT VALID there'}), "
        f"{c.history.shape[0]} predictions",
        f"hitting configuration {_fmt(np.rad2deg(c.q_hit), 3)} deg, swing {plan.swing_duration:.3f} s from "
        f"{_fmt(np.rad2deg(c.q_start), 3)} deg (path scale {c.path_scale:.2f}, "
        f"null speed {c.null_speed:.2f} rad/s)",
        f"hitting velocity {_fmt(plan.achieved_velocity)} m/s (asked {_fmt(plan.hit_velocity)}); "
        f"peak torque / limit: {ratio}",
        f"checks: {'all passed' if check.ok else 'FAILED ' + ', '.join(check.failed)}; wrote {out}",
    ])
    _emit(args, payload, text)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import matplotlib

    # The command only writes files, never shows a window: the non-interactive backend, chosen here
    # (the application) and not in the library, before anything imports pyplot.
    matplotlib.use("Agg")

    from dynshape.experiments.frames import swing_frames
    from dynshape.experiments.study import (
        TRAJECTORY_NAMES,
        MonteCarloSettings,
        StudyConfig,
        run_study,
        stage_count,
    )
    from dynshape.fileio import check_output_folder
    from dynshape.report.markdown import is_report_folder, write_report

    out = Path(args.out)
    check_output_folder(args.out, force=args.force, replaceable=is_report_folder, what="--out folder")
    mc = MonteCarloSettings(trials=args.trials, seed=args.seed, engine=args.engine, threads=args.threads)
    if args.engine == "numba":  # the kernels of the planner's prediction and of the Monte Carlo, meanwhile
        from dynshape.ahead.build import compile_ahead
        from dynshape.model import reference_arm

        compile_ahead(reference_arm())
    config = StudyConfig(mc=mc, noise_variance=tuple(args.noise_variance), noise_period=args.noise_period,
                         brake_trigger=args.brake_trigger)
    start = time.perf_counter()
    total = stage_count(config) + 1  # the report is the last stage
    bar, on_stage = _stage_display("reproduce", total, quiet=args.quiet, start=start)

    with bar:
        study = run_study(config, on_stage=on_stage)
        on_stage("writing the report and the swing's animation")
        shaped = study.plans["shaped"]
        frames = swing_frames(study.arm, shaped, geometry=study.geometries["shaped"],
                              noise=config.noise(study.arm.n), trials=min(args.trials, ANIMATION_GHOSTS),
                              seed=args.seed, engine=args.engine)
        write_report(study, out, force=args.force, animation=frames)
        bar.advance_to(total)
    summary = study.summary()
    if args.json:
        print(json.dumps({"out": str(out), "seconds": time.perf_counter() - start,
                          "results": summary["results"], "section2": summary["section2"]}, indent=2,
                         default=float))
        return 0
    print(_results_table(summary["results"], TRAJECTORY_NAMES))
    print(f"paper: shaped 50/50, baseline 10/50, ball within ±10°. Report: {out / 'report.md'} "
          f"({time.perf_counter() - start:.1f} s)")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")  # the command writes files only (see _cmd_reproduce)

    from dynshape.experiments.arm_study import ArmStudyConfig, arm_stage_count, run_arm_study
    from dynshape.experiments.experiment import MonteCarloSettings
    from dynshape.fileio import check_output_folder
    from dynshape.paper import NOISE_VARIANCE
    from dynshape.report.arm_report import is_arm_report_folder, write_arm_report

    out = Path(args.out)
    check_output_folder(args.out, force=args.force, replaceable=is_arm_report_folder, what="--out folder")
    arm = _arm_from_args(args)
    target = _task_vector(arm, "--target", args.target, "m")
    velocity = _task_vector(arm, "--velocity", args.velocity, "m/s")
    noise = _noise_from_args(args, arm.n, default=(NOISE_VARIANCE[0],))
    config = ArmStudyConfig(
        target=tuple(target.tolist()), velocity=tuple(velocity.tolist()),
        mc=MonteCarloSettings(trials=args.trials, seed=args.seed, engine=args.engine, threads=args.threads),
        noise_variance=tuple(noise.variance.tolist()), noise_period=noise.period,
        check_trials=args.check_trials, robust=not args.no_robust, **_bat_sizes(args),
    )
    if args.engine == "numba":  # as in reproduce
        from dynshape.ahead.build import compile_ahead

        compile_ahead(arm)
    start = time.perf_counter()
    total = arm_stage_count(arm, config) + 1  # the report is the last stage
    bar, on_stage = _stage_display("study", total, quiet=args.quiet, start=start)

    with bar:
        result = run_arm_study(arm, config, on_stage=on_stage)
        on_stage("writing the report")
        from dynshape.experiments.frames import swing_frames

        frames = swing_frames(arm, result.plans["shaped"], geometry=result.geometries["shaped"],
                              noise=config.noise(arm.n), trials=min(args.trials, ANIMATION_GHOSTS),
                              seed=args.seed, engine=args.engine)
        write_arm_report(result, out, force=args.force, animation=frames)
        bar.advance_to(total)
    summary = result.summary()
    if args.json:
        print(json.dumps({"out": str(out), "seconds": time.perf_counter() - start,
                          "results": summary["results"], "replay_error_m": summary["replay_error_m"]},
                         indent=2, default=float))
        return 0
    print(_results_table(summary["results"], list(summary["results"])))
    print(f"noise-free MuJoCo replay: {1e3 * result.replay_error:.4f} mm from the target at the hit. "
          f"Report: {out / 'report.md'} ({time.perf_counter() - start:.1f} s)")
    return 0


def _stage_display(label: str, total: int, *, quiet: bool, start: float) -> tuple[Any, Callable[[str], None]]:
    """The progress of a study's stages: on a terminal one tqdm bar (rate and time left); elsewhere (a
    pipe, a log) one plain line per stage with the seconds since ``start``; nothing with ``quiet``.
    Returns the bar (a context manager) and the ``on_stage(label)`` callback."""
    import time

    from dynshape.progress import Progress

    bar = Progress(total, label=label, unit="stage", enabled=False if quiet else None)
    stages = iter(range(total))

    def on_stage(text: str) -> None:
        if bar.enabled:
            bar.advance_to(next(stages), note=text.split("] ", 1)[-1])
        elif not quiet:
            print(f"{text} ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)

    return bar, on_stage


def _results_table(results: dict[str, Any], names: Sequence[str]) -> str:
    """The table ``dynshape reproduce`` prints: hits and ball direction of each trajectory."""
    lines = [f"{'trajectory':<18}{'hits':>10}{'hit rate':>10}{'ball dir. mean':>16}{'std':>8}"
             f"{'within 10°':>12}"]
    for name in names:
        r = results[name]
        b = r["ball_direction_deg"]
        mean = "—" if b["mean"] is None else f"{b['mean']:.1f}°"
        std = "—" if b["std"] is None else f"{b['std']:.1f}°"
        within = "—" if b["within_10"] is None else f"{100 * b['within_10']:.0f} %"
        lines.append(f"{name:<18}{r['hits']:>5}/{r['trials']:<4}{100 * r['hit_rate']:>9.0f}%{mean:>16}"
                     f"{std:>8}{within:>12}")
    return "\n".join(lines)


def _cmd_predict(args: argparse.Namespace) -> int:
    import time

    from dynshape.analysis import bat_and_ball, predict_hit
    from dynshape.paper import NOISE_VARIANCE
    from dynshape.planning import HittingPlan

    arm = _arm_from_args(args)
    plan = HittingPlan.load(args.plan)
    if tuple(plan.joint_names) != arm.joint_names:
        raise InvalidInputError(
            f"'{args.plan}' is a plan for joints {list(plan.joint_names)}; the arm has "
            f"{list(arm.joint_names)} (give its --urdf and --tip)"
        )
    noise = _noise_from_args(args, arm.n, default=(NOISE_VARIANCE[0],))
    # the bat faces u_t at the plan's own hitting configuration, as in the study
    geometry = bat_and_ball(arm, plan.q[plan.hit_index], plan.hit_velocity, target=plan.target,
                            **_bat_sizes(args))
    start = time.perf_counter()
    pred = predict_hit(arm, plan, geometry, noise)
    seconds = time.perf_counter() - start
    payload = pred.summary() | {"plan": str(args.plan), "noise": noise.describe(), "seconds": seconds}
    s = payload
    lat, flags = s["lateral_offset_mm"], "; ".join(pred.flags) or "none"

    def num(x: float | None, fmt: str) -> str:
        return "—" if x is None else format(x, fmt)

    text = "\n".join([
        f"predicted P(hit) {100 * pred.hit_probability:.1f} %  ({'valid' if pred.valid else 'NOT VALID'}; "
        f"flags: {flags})",
        f"lateral offset at the ball {num(lat['mean'], '.2f')} ± {num(lat['std'], '.2f')} mm, timing std "
        f"{num(s['timing_std_ms'], '.1f')} ms, ball direction std "
        f"{num(s['ball_direction_std_deg'], '.1f')} deg",
        f"noise direction vs u_max at the hit {num(s['noise_direction_vs_umax_deg'], '.1f')} deg; "
        f"predicted in {1e3 * seconds:.0f} ms",
    ])
    _emit(args, payload, text)
    return 0


def _cmd_map(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from dynshape.experiments.maps import MAP_PLANNERS, hittability_map
    from dynshape.paper import NOISE_VARIANCE
    from dynshape.progress import Progress

    arm = _arm_from_args(args)
    if arm.m not in (2, 3):
        raise InvalidInputError(f"'dynshape map' maps a planar (x-y) or spatial (x-y-z) task; the arm's task "
                                f"has {arm.m} axis")
    if arm.m == 2 and args.z is not None:
        raise InvalidInputError("--z applies to an arm with 3 task axes (--task-axes xyz); this arm's task "
                                "is planar (x-y)")
    if arm.m == 3 and args.z is None:
        raise InvalidInputError("an arm with 3 task axes needs --z Z0 Z1 NZ, the target z grid")
    noise = _noise_from_args(args, arm.n, default=(NOISE_VARIANCE[0],))
    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    bad = [p for p in planners if p not in MAP_PLANNERS]
    if bad or not planners:
        raise InvalidInputError(f"--planners must be a comma-separated list of {', '.join(MAP_PLANNERS)}, "
                                f"got '{args.planners}'")
    grids = []
    axes = (("--x", args.x), ("--y", args.y)) + ((("--z", args.z),) if arm.m == 3 else ())
    for flag, (lo, hi, count) in axes:
        if not float(count).is_integer() or count < 1 or not (np.isfinite(lo) and np.isfinite(hi)):
            raise InvalidInputError(f"{flag} needs START STOP COUNT with a whole COUNT >= 1, "
                                    f"got {lo} {hi} {count}")
        grids.append(np.linspace(lo, hi, int(count)))
    if args.workers is not None and args.scheduler is not None:
        raise InvalidInputError("give --workers or --scheduler, not both")
    out = Path(args.out)
    if out.exists() and not (out / ".zgroup").exists():
        raise InvalidInputError(f"--out '{out}' exists and is not a map store; choose a new path")
    client = None
    if args.scheduler is not None:
        from distributed import Client

        client = Client(args.scheduler)
    start = time.perf_counter()
    try:
        total = int(np.prod([len(g) for g in grids])) * len(args.directions_deg) * len(args.speed)
        with Progress(total, label="map", unit="cells") as bar:
            def on_block(done: int, total: int) -> None:
                bar.advance_to(done)

            result = hittability_map(arm, tuple(grids), args.directions_deg, args.speed,
                                     planners=planners, noise=noise, trials=args.trials, seed=args.seed,
                                     client=client, store=out, workers=args.workers or 2,
                                     robust_budget=args.robust_budget, on_block=on_block)
    finally:
        if client is not None:
            client.close()
    seconds = time.perf_counter() - start
    if args.plot is not None:
        from dynshape.report.maps import plot_map

        plot_map(result, args.plot)
    payload: dict[str, Any] = {"out": str(out), "seconds": seconds, "cells": int(result["done"].size),
                               "plot": args.plot}
    lines = [f"map of {result['done'].size} cells written to {out} in {seconds:.1f} s"]
    for p in planners:
        feasible = result[f"{p}_feasible"].values
        sim = result[f"{p}_simulated"].values[feasible]
        pred = result[f"{p}_predicted"].values[feasible]
        payload[p] = {"feasible_cells": int(feasible.sum()),
                      "mean_simulated": float(sim.mean()) if sim.size else None,
                      "mean_predicted": float(pred.mean()) if pred.size else None}
        lines.append(f"{p:7s} feasible {int(feasible.sum())}/{feasible.size}"
                     + (f", mean P_hit simulated {100 * sim.mean():.1f} %, "
                        f"predicted {100 * pred.mean():.1f} %" if sim.size else ""))
    if args.plot is not None:
        lines.append(f"figure {args.plot}")
    _emit(args, payload, "\n".join(lines))
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")  # writes a file, never shows a window

    from dynshape.analysis import bat_and_ball
    from dynshape.experiments.frames import swing_frames
    from dynshape.fileio import check_output_file
    from dynshape.planning import HittingPlan
    from dynshape.report.animation import animation_formats, save_animation

    out = check_output_file(args.out)
    if out.suffix.lower() not in animation_formats():
        raise OutputError(f"--out must end in {' or '.join(animation_formats())} here, got '{out.name}'")
    arm = _arm_from_args(args)
    plan = HittingPlan.load(args.plan)
    if tuple(plan.joint_names) != arm.joint_names:
        raise InvalidInputError(f"'{args.plan}' is a plan for joints {list(plan.joint_names)}; the arm has "
                                f"{list(arm.joint_names)} (give its --urdf and --tip)")
    noise = _noise_from_args(args, arm.n)
    if args.trials and noise is None:
        raise InvalidInputError("--trials needs --noise-variance (the ghosts are noisy trials)")
    geometry = bat_and_ball(arm, plan.q[plan.hit_index], plan.hit_velocity, target=plan.target,
                            **_bat_sizes(args))
    frames = swing_frames(arm, plan, geometry=geometry, noise=noise, trials=args.trials, seed=args.seed,
                          frame_period=args.frame_period)
    save_animation(frames, out, fps=args.fps)
    payload = {"out": str(out), "bytes": out.stat().st_size, "frames": frames.frames,
               "ghosts": frames.ghosts, "ghost_hits": int(np.count_nonzero(frames.ghost_hit))}
    ghosts = f", ghosts {payload['ghost_hits']}/{frames.ghosts} hit" if frames.ghosts else ""
    _emit(args, payload, f"wrote {out} ({payload['bytes'] / 1e6:.2f} MB, {frames.frames} frames{ghosts})")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from dynshape.bench import main as bench_main

    return bench_main(quick=args.quick, as_json=args.json)


# -- parser --------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``dynshape`` command."""
    from dynshape import __version__

    parser = argparse.ArgumentParser(
        prog="dynshape",
        description="Robust hitting by dynamics shaping: plan, simulate and reproduce the paper.",
    )
    parser.add_argument("--version", action="version", version=f"dynshape {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("info", help="the arm's joints, limits, link parameters and inertia maxima")
    _add_arm_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_info)

    p = sub.add_parser("singular", help="sigma, u_max and the task point at a configuration")
    p.add_argument("--q-deg", type=float, nargs="+", required=True, metavar="Q",
                   help="joint angles in degrees")
    p.add_argument("--horizon", type=float, default=None, metavar="SECONDS",
                   help="also the noise direction: the top axis of the task error that white torque "
                        "noise builds from rest over this horizon in s")
    _add_noise_args(p, default="for --horizon; W = variance x period; default: W = identity N^2 m^2 s")
    _add_arm_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_singular)

    p = sub.add_parser("plan", help="plan a shaped hit and write it as NPZ (and CSV)")
    _add_task_args(p)
    p.add_argument("--method", choices=("auto", "scan", "random", "manifold"), default="auto",
                   help="phase-1 search (default auto: the paper's scan on a planar 3R arm, else the "
                        "search over the self-motion manifold)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random search (default 0)")
    p.add_argument("--k", default="auto", metavar="auto|VALUE",
                   help="null-space vector of eq. (6): 'auto' or a number k (k * ones)")
    p.add_argument("--objective", choices=("paper", "hit-probability"), default="paper",
                   help="paper (default: u_max along the path) or hit-probability (maximise the predicted "
                        "P(hit) under the noise below)")
    _add_noise_args(p, default="with hit-probability; default 16")
    _add_bat_args(p)
    p.add_argument("--out", required=True, metavar="PATH", help="plan file to write (.npz)")
    p.add_argument("--csv", metavar="PATH", help="also write one CSV row per control period")
    p.add_argument("--ros-json", metavar="PATH",
                   help="also write a ROS trajectory_msgs/JointTrajectory message as JSON (one point per "
                        "control period, effort = the torque held over it)")
    p.add_argument("--allow-failed-checks", action="store_true",
                   help="write the plan even if it fails its own checks (default: exit 2, nothing written)")
    _add_arm_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_plan)

    p = sub.add_parser("predict", help="predict a plan's hit probability under torque noise (no Monte Carlo)")
    p.add_argument("plan", metavar="PLAN.npz", help="a plan written by 'dynshape plan'")
    _add_noise_args(p, default="default 16, the paper's reading")
    _add_bat_args(p)
    _add_arm_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_predict)

    p = sub.add_parser("animate", help="animate a plan's swing: arm, bat, ball, u_max, noise, ghosts")
    p.add_argument("plan", metavar="PLAN.npz", help="a plan written by 'dynshape plan'")
    _add_noise_args(p, default="draws the predicted noise direction and allows --trials; default: no noise")
    p.add_argument("--trials", type=int, default=0, metavar="N",
                   help="noisy trials drawn as ghosts (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the ghosts' noise (default 0)")
    _add_bat_args(p)
    p.add_argument("--frame-period", type=float, default=0.005, metavar="SECONDS",
                   help="swing time between frames in s (default 0.005)")
    p.add_argument("--fps", type=float, default=20, help="frames per second of the file (default 20)")
    p.add_argument("--out", required=True, metavar="PATH",
                   help="animation to write (.gif, or .mp4 with ffmpeg)")
    _add_arm_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_animate)

    p = sub.add_parser("reproduce", help="regenerate the paper's figures and numbers as a report")
    p.add_argument("--out", default="dynshape-report", metavar="DIR",
                   help="report folder (default ./dynshape-report); never overwritten without --force")
    p.add_argument("--force", action="store_true", help="replace an existing report folder")
    p.add_argument("--trials", type=int, default=50, help="noisy trials per trajectory (default 50)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--noise-variance", type=float, nargs="+", default=[16.0, 16.0, 16.0], metavar="S2",
                   help="per-sample torque-noise variance in N^2 m^2, one per joint or one for all "
                        "(default 16 16 16)")
    p.add_argument("--noise-period", type=float, default=1e-4, metavar="SECONDS",
                   help="noise sample period in s (default 1e-4)")
    p.add_argument("--brake-trigger", default="after-hit", metavar="after-hit|nominal",
                   help="when braking starts: after-hit (default; once the bat touched the ball or passed "
                        "its plane) or nominal (at the nominal hitting time)")
    p.add_argument("--brake", dest="brake_trigger", help=argparse.SUPPRESS)  # the old name of the flag
    p.add_argument("--engine", default="numba",
                   help="Monte Carlo engine: numba (default, compiled) or mujoco (the plant itself); "
                        "the contact check always runs in MuJoCo")
    _add_threads_arg(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(handler=_cmd_reproduce)

    p = sub.add_parser("study",
                       help="the whole study for any arm: plans, Monte Carlo, MuJoCo checks, a report")
    _add_arm_args(p)
    _add_task_args(p)
    p.add_argument("--trials", type=int, default=1000, help="noisy trials per trajectory (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    _add_noise_args(p, default="default 16 for every joint")
    _add_bat_args(p)
    p.add_argument("--check-trials", type=int, default=200, metavar="N",
                   help="trials replayed in MuJoCo for the engine and contact checks (default 200)")
    p.add_argument("--no-robust", action="store_true", help="do not plan 'robust' (the hit-probability plan)")
    p.add_argument("--engine", default="numba", choices=("numba", "mujoco"),
                   help="the Monte Carlo's rollout engine (default numba, the compiled one)")
    _add_threads_arg(p)
    p.add_argument("--out", default="dynshape-study", metavar="DIR",
                   help="report folder (default dynshape-study)")
    p.add_argument("--force", action="store_true", help="replace an existing study report folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(handler=_cmd_study)

    p = sub.add_parser("map", help="a hittability map: P(hit) over targets, directions and speeds, on Dask")
    p.add_argument("--x", type=float, nargs=3, required=True, metavar=("X0", "X1", "NX"),
                   help="target x grid: from X0 to X1 m in NX points")
    p.add_argument("--y", type=float, nargs=3, required=True, metavar=("Y0", "Y1", "NY"),
                   help="target y grid: from Y0 to Y1 m in NY points")
    p.add_argument("--z", type=float, nargs=3, default=None, metavar=("Z0", "Z1", "NZ"),
                   help="target z grid: from Z0 to Z1 m in NZ points (required for, and only for, an arm "
                        "with 3 task axes)")
    p.add_argument("--directions-deg", type=float, nargs="+", required=True, metavar="D",
                   help="hitting directions in degrees from +x (3 task axes: the azimuth in the x-y plane, "
                        "velocity horizontal)")
    p.add_argument("--speed", type=float, nargs="+", required=True, metavar="V", help="hitting speeds in m/s")
    p.add_argument("--planners", default="paper,robust", help="comma-separated: paper, robust (default both)")
    _add_noise_args(p, default="default 16")
    p.add_argument("--trials", type=int, default=2000, help="Monte Carlo trials per cell and planner (2000)")
    p.add_argument("--seed", type=int, default=0, help="the map's seed (default 0)")
    p.add_argument("--robust-budget", type=int, default=40, help="predictions per robust plan (default 40)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="worker processes of a LocalCluster (default 2)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler")
    p.add_argument("--out", required=True, metavar="STORE.zarr", help="the Zarr store (resumed if it exists)")
    p.add_argument("--plot", default=None, metavar="MAP.png", help="also draw the heat maps")
    _add_arm_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_map)

    p = sub.add_parser("bench", help="throughput of the simulators, planning and reproduce times")
    p.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test, not a measurement")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_cmd_bench)

    return parser


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every ``finally`` (temporary files and folders) runs."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


def _check_encoding(argv: Sequence[str]) -> None:
    for text in argv:
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            shown = text.encode("utf-8", "backslashreplace").decode("ascii", "backslashreplace")
            raise InvalidInputError(f"argument '{shown}' is not valid UTF-8; give UTF-8 text") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input, infeasible request or an
    operating-system error such as a full disk, 130 on Ctrl-C, 143 on SIGTERM).

    Every failure is one line on stderr, ``dynshape COMMAND: error: ...``; no traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        _check_encoding(argv)
    except InvalidInputError as exc:
        print(f"dynshape: error: {exc}", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    return run_guarded(args.command, lambda: handler(args))


def run_guarded(command: str, run: Callable[[], int]) -> int:
    """``run()`` with every failure turned into one line on stderr and an exit code (see
    :func:`main`); SIGTERM is handled like Ctrl-C meanwhile, so temporary files are removed."""
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return run()
    except DynshapeError as exc:
        print(f"dynshape {command}: error: {exc}", file=sys.stderr)
        return 2
    except _Terminated:
        print(f"dynshape {command}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"dynshape {command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`dynshape ... | head`): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a full disk, a folder that vanished, ...: the system's own words
        where = f" '{exc.filename}'" if exc.filename else ""
        print(f"dynshape {command}: error:{where} {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"dynshape {command}: error: out of memory; ask for fewer trials or a shorter motion",
              file=sys.stderr)
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
