"""``dynshape animate``: a plan's swing as a GIF or MP4 (arm, bat, ball, u_max, noise, ghosts).

Progress on a terminal: the frames drawn, with the rate and the time left (drawing is most of the
run: a second or more per 3-D frame). The swing is drawn with the task its file records (the ball,
its sizes); the task flags, parsed as everywhere, are refused here with the command that takes them.
"""

from __future__ import annotations

import argparse

import numpy as np

from dynshape.cli.control_options import (
    add_controller_args,
    controller_from_args,
    controller_payload,
)
from dynshape.cli.options import (
    add_arm_args,
    add_bat_args,
    add_json_arg,
    add_model_error_arg,
    add_noise_args,
    add_plan_arg,
    add_quiet_arg,
    model_error_from_args,
    noise_from_args,
    plan_from_args,
)
from dynshape.cli.output import emit
from dynshape.cli.task_options import add_hit_task_args, hit_task_flags_given, judged_task, plan_geometry
from dynshape.errors import InvalidInputError, OutputError

__all__ = ["MAX_FRAME_PERIOD", "MAX_GHOSTS", "add_arguments", "run"]

#: Longest ``--frame-period`` [s] (a swing lasts about a second: one frame, or a few).
MAX_FRAME_PERIOD = 10.0
#: Most ghosts (``--trials``) drawn: each is an arm drawn on every frame.
MAX_GHOSTS = 1000


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arg(p)
    add_noise_args(p, default="draws the predicted noise direction and allows --trials; default: no noise")
    p.add_argument("--trials", type=int, default=0, metavar="N",
                   help="noisy trials drawn as ghosts (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the ghosts' noise (default 0)")
    add_model_error_arg(p, what="with --trials, every ghost")
    add_controller_args(p, what="every ghost and the predicted noise direction assume")
    add_bat_args(p)
    add_hit_task_args(p, shown=())  # parsed to be refused with the reason: the plan file has its task
    p.add_argument("--frame-period", type=float, default=0.005, metavar="SECONDS",
                   help="swing time between frames in s (default 0.005)")
    p.add_argument("--fps", type=float, default=20, help="frames per second of the file (default 20)")
    p.add_argument("--out", required=True, metavar="PATH",
                   help="animation to write (.gif, or .mp4 with ffmpeg)")
    add_arm_args(p)
    add_quiet_arg(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")  # writes a file, never shows a window

    from dynshape.experiments.frames import swing_frames
    from dynshape.fileio import check_output_file
    from dynshape.progress import Progress
    from dynshape.report.animation import MAX_FPS, animation_formats, check_frame_count, save_animation
    from dynshape.validation import as_positive

    fps = as_positive("--fps", args.fps)
    if fps > MAX_FPS:
        raise InvalidInputError(f"`--fps` must be at most {MAX_FPS:g} frames per second (a GIF shows at most "
                                f"100), got {fps:g}")
    period = as_positive("--frame-period", args.frame_period)
    if period > MAX_FRAME_PERIOD:
        raise InvalidInputError(f"`--frame-period` must be at most {MAX_FRAME_PERIOD:g} s, got {period:g}")
    from dynshape.experiments.experiment import MAX_TRIALS
    from dynshape.validation import as_count

    as_count("--trials", args.trials, minimum=0, maximum=min(MAX_TRIALS, MAX_GHOSTS))
    out = check_output_file(args.out)
    if out.suffix.lower() not in animation_formats():
        raise OutputError(f"--out must end in {' or '.join(animation_formats())} here, got '{out.name}'")
    given = hit_task_flags_given(args)
    if given:
        raise InvalidInputError(f"{given[0]}: 'dynshape animate' draws the swing in '{args.plan}' with the "
                                f"task it records; plan another with 'dynshape plan ... {given[0]} ...', or "
                                "judge this one by another ball or tolerance with 'dynshape predict' or "
                                "'simulate'")
    plan, arm = plan_from_args(args)
    noise = noise_from_args(args, arm.n, arm=arm)
    if args.trials and noise is None:
        raise InvalidInputError("--trials needs --noise-variance (or another noise: --noise-model, "
                                "--gain-error; the ghosts are noisy trials)")
    model_error = model_error_from_args(args)
    if model_error is not None and not args.trials:
        raise InvalidInputError("--model-error needs --trials (it draws the ghosts' plants)")
    controller = controller_from_args(args, arm)
    if controller is not None and noise is None:
        raise InvalidInputError(f"--controller {args.controller} needs a noise (--noise-variance, "
                                "--noise-model, --gain-error): it changes the ghosts and the predicted "
                                "noise direction only, the noise-free swing drawn is the plan's")
    geometry = plan_geometry(plan, arm, judged_task(args, plan, arm, command="animate"))
    from dynshape.report.animation import frame_count

    check_frame_count(frame_count(plan.t.size, round(period / plan.control_period), fps), "--frame-period",
                      "--fps")
    frames = swing_frames(arm, plan, geometry=geometry, noise=noise, trials=args.trials, seed=args.seed,
                          frame_period=period, model_error=model_error, controller=controller)
    bars: list[Progress] = []  # made at the first frame drawn, which knows how many frames there are

    def drawn(done: int, total: int) -> None:
        if not bars:
            enabled = False if args.quiet else None
            bars.append(Progress(total, label="drawing", unit="frames", enabled=enabled))
        bars[0].advance_to(done)

    try:
        save_animation(frames, out, fps=fps, progress=drawn)
    finally:
        for bar in bars:
            bar.close()
    payload = {"out": str(out), "bytes": out.stat().st_size, "frames": frames.frames,
               "ghosts": frames.ghosts, "ghost_hits": int(np.count_nonzero(frames.ghost_hit))
               } | controller_payload(controller)
    ghosts = f", ghosts {payload['ghost_hits']}/{frames.ghosts} hit" if frames.ghosts else ""
    emit(args, payload, f"wrote {out} ({payload['bytes'] / 1e6:.2f} MB, {frames.frames} frames{ghosts})")
    return 0
