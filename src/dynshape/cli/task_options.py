"""The task's option groups, the same in every command, and their readers (docs/design.md §8).

``--target`` / ``--velocity`` (:func:`add_task_args`, :func:`task_vector`), and the task group
(:func:`add_hit_task_args`): ``--start-deg``, ``--start-velocity-deg``, ``--hit-time`` |
``--hit-time-window``, ``--min-run-up``, ``--ball-velocity``, ``--direction-tolerance-deg``, read
into a :class:`~dynshape.task.HitTask` by :func:`task_from_args` (a command that plans) or
:func:`judged_task` (a command that reads a plan file, whose swing is planned already). Degrees at
the command line, radians inside; every error one line naming the flag.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

from dynshape import paper
from dynshape.cli.options import bat_size
from dynshape.errors import InvalidInputError

__all__ = [
    "HIT_TASK_FLAGS",
    "JUDGE_FLAGS",
    "SWING_FLAGS",
    "add_hit_task_args",
    "add_task_args",
    "hit_task_flags_given",
    "judged_task",
    "plan_geometry",
    "task_from_args",
    "task_keyword",
    "task_vector",
]


def _numbers(values: Sequence[float]) -> str:
    return " ".join(f"{v:g}" for v in values)


# -- the task --------------------------------------------------------------------------------------
def add_task_args(p: argparse.ArgumentParser) -> None:
    """``--target`` / ``--velocity``, as many numbers as the task has coordinates (:func:`task_vector`)."""
    p.add_argument("--target", type=float, nargs="+", required=True, metavar="X",
                   help="ball position in m, one number per task coordinate (e.g. X Y, or X Y Z; the "
                        f"paper's: {_numbers(paper.TARGET)})")
    p.add_argument("--velocity", type=float, nargs="+", required=True, metavar="V",
                   help="hitting velocity in m/s, one number per task coordinate (the paper's: "
                        f"{_numbers(paper.HIT_VELOCITY)})")


def task_vector(arm: Any, flag: str, values: Sequence[float], unit: str) -> np.ndarray:
    """``--target`` / ``--velocity``: exactly as many numbers as the task has coordinates."""
    axes = "".join("xyz"[a] for a in arm.task_axes)
    if len(values) != arm.m:
        raise InvalidInputError(f"{flag} takes {arm.m} numbers in {unit}, one per task coordinate ({axes}), "
                                f"got {len(values)}")
    return np.asarray(values, dtype=float)


# -- the user's task: start, hit time, run-up, ball, success (docs/design.md §8) -------------------
#: The task group's flags (dest -> flag), spelled the same in every command that takes them.
HIT_TASK_FLAGS = {
    "start_deg": "--start-deg", "start_velocity_deg": "--start-velocity-deg", "hit_time": "--hit-time",
    "hit_time_window": "--hit-time-window", "min_run_up": "--min-run-up", "ball_velocity": "--ball-velocity",
    "direction_tolerance_deg": "--direction-tolerance-deg",
}
#: The flags that shape a swing (a plan file's swing already has its start, duration and run-up).
SWING_FLAGS = ("start_deg", "start_velocity_deg", "hit_time", "hit_time_window", "min_run_up")
#: The flags that judge a swing: the ball's motion and what counts as a success.
JUDGE_FLAGS = ("ball_velocity", "direction_tolerance_deg")
#: dynshape.task.DEFAULT_MIN_RUN_UP as the help shows it (importing the task module here would load
#: Pinocchio for every --help; tests/test_cli_task.py checks the two agree).
MIN_RUN_UP_HELP = "0.1"
#: The task's names in the library's messages -> the flags that set them.
_TASK_NAMES = {"start_velocity": "--start-velocity-deg", "start": "--start-deg",
               "hit_time_window": "--hit-time-window", "hit_time": "--hit-time", "min_run_up": "--min-run-up",
               "ball_velocity": "--ball-velocity", "direction_tolerance": "--direction-tolerance-deg",
               "target": "--target", "velocity": "--velocity"}


def add_hit_task_args(p: argparse.ArgumentParser, *, shown: Sequence[str] = tuple(HIT_TASK_FLAGS),
                      where: str = "", plan_file: bool = False) -> None:
    """The task group (read by :func:`task_from_args`, or :func:`judged_task` for a plan file):
    ``--start-deg``, ``--start-velocity-deg``, ``--hit-time`` | ``--hit-time-window``,
    ``--min-run-up``, ``--ball-velocity``, ``--direction-tolerance-deg``. Every flag is parsed the
    same in every command; those not in ``shown`` are left out of ``--help`` (the command refuses
    them with the reason and the command that takes them). Every default is ``None``: not given;
    ``plan_file``: the command reads a plan file, whose task gives the defaults."""
    g = p.add_argument_group(f"the task: start, hit time, run-up, ball, success{where}")
    own = "the plan's task's"
    tolerance = own if plan_file else f"{paper.RESULTS['direction_band_deg']:g}"

    def helped(dest: str, text: str) -> str:
        return text if dest in shown else argparse.SUPPRESS

    g.add_argument("--start-deg", type=float, nargs="+", default=None, metavar="Q",
                   help=helped("start_deg", "the arm's joint configuration at the swing's start in deg, one "
                               "per joint (a ready pose; default: the planner chooses)"))
    g.add_argument("--start-velocity-deg", type=float, nargs="+", default=None, metavar="V",
                   help=helped("start_velocity_deg", "joint velocity at the start in deg/s, one per joint "
                               "(default 0; needs --start-deg)"))
    g.add_argument("--hit-time", type=float, default=None, metavar="T",
                   help=helped("hit_time", "the hit time in s from the swing's start: the ball is at "
                               "--target then (default: the planner chooses)"))
    g.add_argument("--hit-time-window", type=float, nargs=2, default=None, metavar=("T0", "T1"),
                   help=helped("hit_time_window", "the planner chooses the hit time within [T0, T1] s "
                               "(not with --hit-time)"))
    g.add_argument("--min-run-up", type=float, default=None, metavar="M",
                   help=helped("min_run_up", "shortest bat path before the hit in m (default "
                               f"{MIN_RUN_UP_HELP} where the planner chooses the start, 0 where --start-deg "
                               "fixes it)"))
    g.add_argument("--ball-velocity", type=float, nargs="+", default=None, metavar="V",
                   help=helped("ball_velocity", "the ball's constant velocity in m/s, one number per task "
                               "coordinate; it is at the target at the hit (default: "
                               f"{own if plan_file else 'at rest'})"))
    g.add_argument("--direction-tolerance-deg", type=float, default=None, metavar="D",
                   help=helped("direction_tolerance_deg", "a success is contact with the ball leaving "
                               f"within D deg of the hitting direction (default {tolerance})"))


def hit_task_flags_given(args: argparse.Namespace, dests: Sequence[str] = tuple(HIT_TASK_FLAGS)) -> list[str]:
    """The flags of :func:`add_hit_task_args` among ``dests`` that were given, as spelled."""
    return [HIT_TASK_FLAGS[d] for d in dests if getattr(args, d, None) is not None]


def _flag_vector(flag: str, values: Sequence[float] | None, size: int, unit: str,
                 per: str) -> np.ndarray | None:
    """A flag's numbers: exactly ``size`` of them, finite (the message in the flag's own units)."""
    if values is None:
        return None
    if len(values) != size:
        raise InvalidInputError(f"{flag} takes {size} numbers in {unit}, one per {per}, got {len(values)}")
    if not all(np.isfinite(values)):
        raise InvalidInputError(f"{flag} must be finite numbers in {unit}, got {_numbers(values)}")
    return np.asarray(values, dtype=float)


def _flag_scalar(flag: str, value: float | None, unit: str) -> float | None:
    if value is not None and not np.isfinite(value):
        raise InvalidInputError(f"{flag} must be a finite number in {unit}, got {value:g}")
    return value


def _task_keywords(args: argparse.Namespace, arm: Any, dests: Sequence[str]) -> dict[str, Any]:
    """The HitTask keywords of the task flags among ``dests`` that were given, in SI units."""
    joints = f"joint ({', '.join(arm.joint_names)})"
    axis = f"task coordinate ({''.join('xyz'[a] for a in arm.task_axes)})"
    given = {d: getattr(args, d, None) for d in dests}
    kw: dict[str, Any] = {}
    start = _flag_vector("--start-deg", given.get("start_deg"), arm.n, "deg", joints)
    if start is not None:
        kw["start"] = np.deg2rad(start)
    start_velocity = _flag_vector("--start-velocity-deg", given.get("start_velocity_deg"), arm.n, "deg/s",
                                  joints)
    if start_velocity is not None:
        if start is None:
            raise InvalidInputError("--start-velocity-deg needs --start-deg, the configuration it moves from")
        kw["start_velocity"] = np.deg2rad(start_velocity)
    if given.get("hit_time") is not None and given.get("hit_time_window") is not None:
        raise InvalidInputError("give the hit time once: --hit-time T (fixed) or --hit-time-window T0 T1, "
                                "not both")
    hit_time = _flag_scalar("--hit-time", given.get("hit_time"), "s")
    if hit_time is not None:
        kw["hit_time"] = hit_time
    window = _flag_vector("--hit-time-window", given.get("hit_time_window"), 2, "s", "end (T0 T1)")
    if window is not None:
        if window[0] > window[1]:
            raise InvalidInputError(f"--hit-time-window {_numbers(window)} must be T0 T1 with T0 <= T1 "
                                    "(the earliest hit time first)")
        kw["hit_time_window"] = (float(window[0]), float(window[1]))
    run_up = _flag_scalar("--min-run-up", given.get("min_run_up"), "m")
    if run_up is not None:
        kw["min_run_up"] = run_up
    ball = _flag_vector("--ball-velocity", given.get("ball_velocity"), arm.m, "m/s", axis)
    if ball is not None:
        kw["ball_velocity"] = ball
    tol = _flag_scalar("--direction-tolerance-deg", given.get("direction_tolerance_deg"), "deg")
    if tol is not None:
        if not 0 < tol <= 180:
            raise InvalidInputError(f"--direction-tolerance-deg must be in (0, 180] deg, got {tol:g}")
        kw["direction_tolerance"] = float(np.deg2rad(tol))
    return kw


def _flagged(exc: InvalidInputError) -> InvalidInputError:
    """The task's own error with its names as the flags that set them."""
    text = str(exc)
    for name, flag in _TASK_NAMES.items():
        text = text.replace(f"`{name}`", flag).replace(f"`{name}[0]`", f"{flag} T0").replace(f"`{name}[1]`",
                                                                                          f"{flag} T1")
    return InvalidInputError(text)


def task_from_args(args: argparse.Namespace, arm: Any, *, target: Sequence[float] | None = None,
                   velocity: Sequence[float] | None = None, check_reach: bool = True) -> Any:
    """The :class:`~dynshape.task.HitTask` of the task flags: ``--target`` / ``--velocity`` (or the
    ``target`` and ``velocity`` given, e.g. a map's cell), the flags of :func:`add_hit_task_args`
    (degrees converted here) and the bat's and ball's sizes of :func:`bat_size` where the command
    has them, checked for ``arm`` (:meth:`HitTask.for_arm <dynshape.task.HitTask.for_arm>`; without
    ``check_reach`` a target out of reach is left to the caller, as a map reports it per cell).

    Raises
    ------
    InvalidInputError
        One line naming the flag and what it allows.
    """
    from dynshape.errors import InfeasibleError
    from dynshape.task import HitTask

    p_h = task_vector(arm, "--target", args.target if target is None else target, "m")
    v = task_vector(arm, "--velocity", args.velocity if velocity is None else velocity, "m/s")
    kw = _task_keywords(args, arm, tuple(HIT_TASK_FLAGS))
    if hasattr(args, "bat_width"):
        kw["bat"] = bat_size(args)
    try:
        task = HitTask(target=p_h, velocity=v, **kw)
        return task.check(arm)
    except InfeasibleError:
        if check_reach:
            raise
        return task
    except InvalidInputError as exc:
        raise _flagged(exc) from None


def judged_task(args: argparse.Namespace, plan: Any, arm: Any, *, command: str) -> Any:
    """The task a plan file's swing is judged by: the plan's own (:attr:`HittingPlan.task`; a plan
    without one: its target and hitting velocity, a ball at rest, the paper's tolerance), with
    ``--ball-velocity``, ``--direction-tolerance-deg`` and the bat's and ball's sizes where given.
    The flags that shape a swing (``--start-deg``, ``--hit-time``, ...) are refused: the file's swing
    has them already."""
    from dataclasses import replace

    from dynshape.task import HitTask

    shaping = hit_task_flags_given(args, SWING_FLAGS)
    if shaping:
        raise InvalidInputError(
            f"{shaping[0]} shapes a swing, and the swing in '{args.plan}' is already planned; 'dynshape "
            f"{command}' judges it as it is. Plan another with 'dynshape plan ... {shaping[0]} ...'")
    kw = _task_keywords(args, arm, JUDGE_FLAGS)
    sizes = {k: getattr(args, k, None) for k in ("bat_width", "ball_diameter")}
    try:
        task = plan.task if plan.task is not None else HitTask(target=plan.target, velocity=plan.hit_velocity)
        if any(v is not None for v in sizes.values()):
            kw["bat"] = replace(task.bat, **{k: v for k, v in sizes.items() if v is not None})
        return replace(task, **kw) if kw else task
    except InvalidInputError as exc:
        raise _flagged(exc) from None


def plan_geometry(plan: Any, arm: Any, task: Any) -> Any:
    """The bat ``plan`` hits with on ``arm``, judged by ``task``: facing the plan's hitting velocity at
    its own hitting configuration (:meth:`HittingPlan.bat <dynshape.planning.HittingPlan.bat>`), of
    the task's sizes, the ball moving at the task's ``ball_velocity`` (at the target at ``t_hit``)."""
    return plan.bat(arm, task.bat, ball_velocity=task.ball_velocity)


def task_keyword(task: Any, args: argparse.Namespace) -> dict[str, Any]:
    """``{"task": task}`` to pass to a map's entry point or a study's config when a task flag was
    given, ``{}`` when none was (the entry point's own default task, as before the flags)."""
    return {"task": task} if hit_task_flags_given(args) else {}
