"""The option groups several commands share, and their readers (the task's: :mod:`.task_options`).

Each ``add_*`` puts a group of flags on a command's parser; the function beside it turns the parsed
flags into the library's value (an :class:`~dynshape.model.Arm`, a noise model, the bat's sizes, a
report folder), checking them with the library's own checks. Defaults that are the
paper's constants are read from :mod:`dynshape.paper`, never restated.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dynshape import paper
from dynshape.errors import InvalidInputError

__all__ = [
    "NOISE_MODELS",
    "PAPER_VARIANCE",
    "add_arm_args",
    "add_bat_args",
    "add_json_arg",
    "add_model_error_arg",
    "add_noise_args",
    "add_plan_arg",
    "add_quiet_arg",
    "add_report_folder_args",
    "add_threads_arg",
    "arm_flags_given",
    "arm_from_args",
    "bat_size",
    "model_error_from_args",
    "noise_from_args",
    "parse_locks",
    "plan_from_args",
    "report_folder",
]


def _numbers(values: Sequence[float]) -> str:
    return " ".join(f"{v:g}" for v in values)


# -- the arm ---------------------------------------------------------------------------------------
def add_arm_args(p: argparse.ArgumentParser) -> None:
    """``--urdf``, ``--tip``, ``--task-axes``, ``--gravity``, ``--lock``, ``--joint-dynamics``
    (read by :func:`arm_from_args`)."""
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
    g.add_argument("--joint-dynamics", choices=("model", "refuse", "ignore"), default="model",
                   help="URDF joint damping [N m s/rad] and friction [N m] (<dynamics damping friction>): "
                        "model them in every engine alike, as viscous and smooth Coulomb friction "
                        "-b q' - f tanh(q'/0.1 rad/s) (default), refuse such an arm, or ignore them in every "
                        "engine alike")
    g.add_argument("--armature", type=float, nargs="+", default=None, metavar="KG_M2",
                   help="reflected rotor inertia in kg m^2 added to each joint's inertia (URDF has none): "
                        "one value for every joint or one per joint (default 0)")


def arm_from_args(args: argparse.Namespace):
    """The :class:`~dynshape.model.Arm` of the flags of :func:`add_arm_args`."""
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
        extra["lock"] = parse_locks(args.lock)
    if getattr(args, "joint_dynamics", "model") != "model":
        extra["joint_dynamics"] = args.joint_dynamics
    arm = Arm(path, args.tip or REFERENCE_TIP, task_axes=axes, gravity=gravity, **extra)
    armature = getattr(args, "armature", None)
    if armature is None:
        return arm
    if len(armature) not in (1, arm.n):
        raise InvalidInputError(f"--armature needs one value or {arm.n}, one per joint "
                                f"({', '.join(arm.joint_names)}), got {len(armature)}")
    return arm.with_joint_dynamics(armature=armature * arm.n if len(armature) == 1 else armature)


def parse_locks(items: Sequence[str]) -> dict[str, float]:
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


# -- a plan file ---------------------------------------------------------------------------------
def add_plan_arg(p: argparse.ArgumentParser) -> None:
    """The positional ``PLAN.npz`` and ``--other-arm`` (read by :func:`plan_from_args`)."""
    p.add_argument("plan", metavar="PLAN.npz", help="a plan written by 'dynshape plan'")
    p.add_argument("--other-arm", action="store_true",
                   help="use the arm of the arm flags even where it is not the one the plan records "
                        "(default: the plan's own arm; arm flags must describe that same arm)")


def arm_flags_given(args: argparse.Namespace) -> bool:
    """Whether any flag of :func:`add_arm_args` was given."""
    return any(getattr(args, name, None) is not None for name in ("urdf", "tip", "task_axes", "gravity")) or (
        bool(getattr(args, "lock", None)) or getattr(args, "joint_dynamics", "model") != "model"
        or getattr(args, "armature", None) is not None)


def plan_from_args(args: argparse.Namespace) -> tuple[Any, Any]:
    """The :class:`~dynshape.planning.HittingPlan` of ``PLAN.npz`` and the arm to use with it: the
    arm the plan records (built again from the file), or the arm of the arm flags once it is checked
    to be that one (``--other-arm`` accepts another arm with the plan's joints). A plan file that
    records no arm (written before plans did) takes the arm flags' arm (default the reference arm)."""
    from dynshape.planning import HittingPlan, plan_arm

    plan = HittingPlan.load(args.plan)
    flags = arm_flags_given(args)
    given = arm_from_args(args) if flags or plan.arm is None else None  # no flags: the reference arm
    if plan.arm is None and not flags and tuple(plan.joint_names) != given.joint_names:
        raise InvalidInputError(
            f"'{args.plan}' records no arm (a file from before plans recorded theirs) and is a plan "
            f"for joints {list(plan.joint_names)}, not the reference arm's: give its --urdf and --tip")
    arm = plan_arm(plan, given, source=f"'{args.plan}'", allow_other_arm=args.other_arm,
                   override="--other-arm")
    return plan, arm


def bat_size(args: argparse.Namespace) -> Any:
    """The :class:`~dynshape.analysis.bat.BatSize` of ``--bat-width`` / ``--ball-diameter`` (the
    paper's where not given)."""
    from dynshape.analysis.bat import BatSize

    sizes = {k: v for k, v in (("bat_width", args.bat_width), ("ball_diameter", args.ball_diameter))
             if v is not None}
    return BatSize(**sizes)


# -- the noise -------------------------------------------------------------------------------------
#: The paper's torque-noise variance of one joint [N^2 m^2] (the same on every joint).
PAPER_VARIANCE = (paper.NOISE_VARIANCE[0],)


#: ``--noise-model`` choices (docs/guide/noise.md).
NOISE_MODELS = ("additive", "signal-dependent", "per-motor")


def add_noise_args(p: argparse.ArgumentParser, *, default: str, models: bool = True,
                   model_default: str = "additive") -> None:
    """``--noise-variance`` / ``--noise-period`` and, with ``models``, ``--noise-model`` /
    ``--noise-k`` / ``--gain-error`` (read by :func:`noise_from_args`); ``default`` and
    ``model_default`` say what happens without them."""
    p.add_argument("--noise-variance", type=float, nargs="+", default=None, metavar="S2",
                   help="per-sample torque-noise variance in N^2 m^2, one per joint or one for all "
                        f"({default}); with --noise-model signal-dependent the floor sigma_0^2 (default 0)")
    p.add_argument("--noise-period", type=float, default=None, metavar="SECONDS",
                   help=f"noise sample period in s (default {paper.NOISE_PERIOD:g}): one draw held this long")
    if not models:
        return
    p.add_argument("--noise-model", default=None, choices=NOISE_MODELS,
                   help="the torque noise: 'additive' (sigma^2 of --noise-variance on every joint), "
                        "'signal-dependent' (sigma_i^2 = sigma_0i^2 + k_i^2 tau_i^2 on the held nominal "
                        "torque tau [N m]; needs --noise-k) or 'per-motor' (sigma_i = (4/60) tau_max,i from "
                        "the URDF's effort limits: sigma^2 = 16 N^2 m^2 on a 60 N m motor); "
                        f"default: {model_default}")
    p.add_argument("--noise-k", type=float, nargs="+", default=None, metavar="K",
                   help="with --noise-model signal-dependent: the coefficient k (dimensionless: N m of "
                        "standard deviation per N m of command), one per joint or one for all")
    p.add_argument("--gain-error", type=float, nargs="+", default=None, metavar="S",
                   help="a torque gain error on top of the noise: tau_applied = (1 + delta) tau, delta ~ "
                        "N(0, S^2) drawn once per trial per joint (relative: 0.05 = 5 %%; on the nominal "
                        "command, not on the braking damper); one S per joint or one for all")


def noise_from_args(args: argparse.Namespace, n: int, *, default: Sequence[float] | None = None,
                    arm: Any = None, per_motor_default: bool = False) -> Any:
    """The noise model of the noise flags (docs/guide/noise.md).

    Without ``--noise-model``: additive white noise of ``--noise-variance``, else of the ``default``
    variance (one for every joint, or one per joint), else None (``singular``: W = identity); with
    ``per_motor_default`` and no variance given, per-motor noise of ``arm``. ``--gain-error`` adds a
    :class:`~dynshape.noise.GainError` (a :class:`~dynshape.noise.NoiseSum`). The period is the
    paper's unless given. Contradictory flags are one clear error.
    """
    from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum, SignalDependentNoise

    kind = getattr(args, "noise_model", None)
    k = getattr(args, "noise_k", None)
    gain = getattr(args, "gain_error", None)
    if k is not None and kind != "signal-dependent":
        raise InvalidInputError("--noise-k is the signal-dependent coefficient: it needs --noise-model "
                                "signal-dependent")
    if kind == "signal-dependent" and k is None:
        raise InvalidInputError("--noise-model signal-dependent needs --noise-k K (one per joint or one "
                                "for all)")
    if kind is None and per_motor_default and args.noise_variance is None:
        kind = "per-motor"
    elif kind is None:
        kind = "additive"
        if args.noise_variance is None and default is None and gain is None:
            if args.noise_period is not None:
                raise InvalidInputError("--noise-period needs --noise-variance (without both, W = identity)")
            return None
    if kind == "per-motor" and args.noise_variance is not None:
        raise InvalidInputError("--noise-variance does not go with --noise-model per-motor (sigma_i = (4/60) "
                                "tau_max,i); for given variances use --noise-model additive")
    period = paper.NOISE_PERIOD if args.noise_period is None else args.noise_period
    try:
        if kind == "per-motor":
            if arm is None:
                raise InvalidInputError("--noise-model per-motor needs the arm's effort limits")
            base = GaussianWhiteNoise.per_motor(arm, period=period)
        elif kind == "signal-dependent":
            floor = (0.0,) if args.noise_variance is None else args.noise_variance
            base = SignalDependentNoise.for_joints(_per_joint("--noise-variance", floor, n),
                                                   _per_joint("--noise-k", k, n), n, period=period)
        else:
            given = args.noise_variance if args.noise_variance is not None else default
            if given is None and gain is None:  # --noise-model additive where no variance is the default
                raise InvalidInputError("--noise-model additive needs --noise-variance here (this command "
                                        "has no default noise)")
            base = None if given is None else GaussianWhiteNoise(
                _per_joint("--noise-variance", given, n), period=period)
        if gain is None:
            return base
        errors = GainError(_per_joint("--gain-error", gain, n))
        return errors if base is None else NoiseSum(base, errors)
    except InvalidInputError as exc:
        text = str(exc)
        if text.startswith("--"):
            raise
        flag = ("--noise-period" if "period" in text else "--gain-error" if "spread" in text
                else "--noise-k" if "`k`" in text or "noise_k" in text else "--noise-variance")
        raise InvalidInputError(f"{flag}: {exc}") from None


def _per_joint(flag: str, values: Sequence[float], n: int) -> np.ndarray:
    """``values`` as one per joint: 1 value (for every joint) or n."""
    if len(values) not in (1, n):
        raise InvalidInputError(f"{flag} needs 1 value (for every joint) or {n}, one per joint, "
                                f"got {len(values)}")
    return np.broadcast_to(np.asarray(values, dtype=float), (n,)).copy()


# -- the bat ---------------------------------------------------------------------------------------
def add_bat_args(p: argparse.ArgumentParser) -> None:
    """``--bat-width`` / ``--ball-diameter`` (read by :func:`bat_size`; default the paper's)."""
    p.add_argument("--bat-width", type=float, default=None, metavar="M",
                   help=f"bat width in m (default {paper.BAT_WIDTH:g})")
    p.add_argument("--ball-diameter", type=float, default=None, metavar="M",
                   help=f"ball diameter in m (default {paper.BALL_DIAMETER:g})")


# -- running -------------------------------------------------------------------------------------
def add_threads_arg(p: argparse.ArgumentParser) -> None:
    """``--threads N`` of the Monte Carlo."""
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of the Monte Carlo (default: numba 1, mujoco every core); the numbers "
                        "are the same on any count")


def add_json_arg(p: argparse.ArgumentParser, *, what: str = "print one JSON object") -> None:
    """``--json``."""
    p.add_argument("--json", action="store_true", help=what)


def add_quiet_arg(p: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress on stderr."""
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


# -- the report folder ---------------------------------------------------------------------------
def add_report_folder_args(p: argparse.ArgumentParser, *, default: str, what: str) -> None:
    """``--out DIR`` (default ``default``) and ``--force``, read by :func:`report_folder`."""
    p.add_argument("--out", default=default, metavar="DIR",
                   help=f"report folder (default ./{default}); one that holds an earlier {what} is replaced "
                        "(and said so), any other existing folder is refused")
    p.add_argument("--force", action="store_true",
                   help=f"also replace an existing empty folder (a folder that holds anything but an earlier "
                        f"{what} is never replaced)")


def report_folder(args: argparse.Namespace, replaceable: Callable[[Path], bool]) -> bool:
    """Check ``--out`` before the work; returns the ``force`` to write the report with.

    A folder that holds this command's own earlier report (``replaceable(folder)``) is replaced, and
    one line on stderr says so; any other existing folder needs ``--force`` and even then is replaced
    only if it is empty (:func:`~dynshape.fileio.check_output_folder`).
    """
    from dynshape.fileio import check_output_folder, holds_replaceable

    earlier = holds_replaceable(args.out, replaceable)
    force = bool(args.force) or earlier
    check_output_folder(args.out, force=force, replaceable=replaceable, what="--out folder")
    if earlier:
        shown = args.out if os.path.isabs(args.out) or args.out.startswith(".") else f"./{args.out}"
        print(f"replacing the earlier report in {shown.rstrip('/')}/", file=sys.stderr, flush=True)
    return force


# -- the model error -----------------------------------------------------------------------------
def add_model_error_arg(p: argparse.ArgumentParser, *, what: str = "every noisy trial") -> None:
    """``--model-error SPEC`` (read by :func:`model_error_from_args`): a plant per trial."""
    p.add_argument("--model-error", default=None, metavar="SPEC",
                   help=f"a model error: {what} simulates its own plant, drawn from key=value spreads, e.g. "
                        "mass=0.1,inertia=0.1,com=0.005,friction=0.3,armature=0.05 "
                        "(docs/guide/model-error.md). "
                        "mass, inertia, armature: relative half-widths a, each link's (joint's) value times "
                        "U(1-a, 1+a); com: half-width in m of each link's centre-of-mass shift U(-d, d) on "
                        "x, y, z; friction: half-width in N m, each joint's Coulomb friction drawn "
                        "U(max(0, f-F), f+F) around the model's f (so a mean of F/2 on a frictionless arm). "
                        "Default: none (the plant is the model)")


def model_error_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~dynshape.model.ModelUncertainty` of ``--model-error``, or ``None``."""
    from dynshape.model.model_error import ModelUncertainty

    spec = getattr(args, "model_error", None)
    if spec is None:
        return None
    try:
        return ModelUncertainty.parse(spec)
    except InvalidInputError as exc:
        raise InvalidInputError(f"--model-error: {exc}") from None
