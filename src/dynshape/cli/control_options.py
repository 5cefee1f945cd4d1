"""The controller's flags (``--controller``, ``--kp``, ``--kd``, ...) and the one reader every command calls.

:func:`add_controller_args` puts the group on a command's parser; :func:`controller_from_args` turns the
parsed flags into one :class:`~dynshape.control.Controller` (``None``: open loop, the default, the
commands' numbers of old), checked against the arm, every contradiction one line naming the flag
(docs/cli.md, "The controller"); the commands pass it on as ``controller=`` (open loop: ``None``, the
library's default), and :func:`controller_payload` / :func:`controller_lines` say what it prints.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from dynshape.errors import InvalidInputError

__all__ = ["CONTROLLER_FLAGS", "add_controller_args", "controller_flags_given", "controller_from_args",
           "controller_lines", "controller_payload", "rate_limit_from_args"]

#: The flags of :func:`add_controller_args` other than ``--controller``, by their ``args`` names.
CONTROLLER_FLAGS = {"kp": "--kp", "kd": "--kd", "stiff_gains": "--stiff-gains",
                    "control_delay": "--control-delay", "measurement_noise": "--measurement-noise",
                    "encoder_resolution": "--encoder-resolution", "torque_rate_limit": "--torque-rate-limit",
                    "gain_scale": "--gain-scale"}
_FEEDBACK = ("pd", "computed-torque")


def add_controller_args(p: argparse.ArgumentParser, *, what: str = "every noisy trial and the prediction",
                        rate_help: str | None = None) -> None:
    """The controller's flags (read by :func:`controller_from_args`); ``what`` says what runs it."""
    from dynshape.control import CONTROLLER_KINDS, MAX_DELAY

    g = p.add_argument_group("controller (default: open loop, the plan's torque alone; "
                             "docs/design.md §8)")
    g.add_argument("--controller", choices=CONTROLLER_KINDS, default=None, metavar="|".join(CONTROLLER_KINDS),
                   help=f"the controller {what} runs: open-loop (default), pd (the plan's torque plus "
                        "Kp (q_d - q) + Kd (q'_d - q') at every control period, zero-order hold) or "
                        "computed-torque (the same gains weighted by the model's inertia M(q_d))")
    g.add_argument("--kp", type=float, nargs="+", default=None, metavar="K",
                   help="stiffness in N m/rad (computed torque: 1/s^2), one for all or one per joint")
    g.add_argument("--kd", type=float, nargs="+", default=None, metavar="D",
                   help="damping in N m s/rad (computed torque: 1/s), one for all or one per joint")
    g.add_argument("--stiff-gains", action="store_true", default=None,
                   help="the arm's stated stiff gain set as --kp/--kd (the reference arm: 1000 300 30 and "
                        "50 15 1.5; any other arm Kp = 5 tau_max per rad, Kd = Kp / 20 s)")
    g.add_argument("--gain-scale", type=float, default=None, metavar="S",
                   help="multiplies --kp and --kd (default 1; 0 keeps the measurement path, no feedback)")
    g.add_argument("--control-delay", type=int, default=None, metavar="N",
                   help=f"measurement delay in control periods, 0 to {MAX_DELAY} (default 0)")
    g.add_argument("--measurement-noise", type=float, nargs=2, default=None, metavar=("SQ", "SQD"),
                   help="standard deviations of the measured q in rad and q' in rad/s, every joint, fresh "
                        "every control period (default 0 0: exact)")
    g.add_argument("--encoder-resolution", type=float, nargs="+", default=None, metavar="R",
                   help="encoder resolution in rad, one for all or one per joint: the measured q is "
                        "rounded to it (default none)")
    g.add_argument("--torque-rate-limit", type=float, nargs="+", default=None, metavar="R",
                   help=rate_help or "largest change of the command in N m/s, one for all or one per joint "
                                     "(default none; Franka: 1000)")


def controller_flags_given(args: argparse.Namespace) -> list[str]:
    """The controller's flags (other than ``--controller``) given, as spelled."""
    return [flag for dest, flag in CONTROLLER_FLAGS.items() if getattr(args, dest, None) is not None]


def _values(flag: str, values: Sequence[float], n: int, unit: str, *, positive: bool = False,
            largest: float = math.inf) -> np.ndarray:
    """``values`` one (for every joint) or one per joint, finite, >= 0 (> 0 with ``positive``)."""
    if len(values) not in (1, n):
        raise InvalidInputError(f"{flag} needs 1 value (for every joint) or {n}, one per joint, "
                                f"got {len(values)}")
    arr = np.asarray(values, dtype=float)
    low = "> 0" if positive else ">= 0"
    bad = ~np.isfinite(arr) | (arr < 0) | (arr > largest) | ((arr == 0) if positive else False)
    if np.any(bad):
        bound = "" if math.isinf(largest) else f" and at most {largest:g}"
        raise InvalidInputError(f"{flag} must be finite numbers {low}{bound} in {unit}, got "
                                + " ".join(f"{v:g}" for v in values))
    return np.broadcast_to(arr, (n,)).copy()


def rate_limit_from_args(args: argparse.Namespace, n: int) -> np.ndarray | None:
    """``--torque-rate-limit`` as one value per joint [N m/s], or ``None`` where not given."""
    given = getattr(args, "torque_rate_limit", None)
    return None if given is None else _values("--torque-rate-limit", given, n, "N m/s", positive=True)


def controller_from_args(args: argparse.Namespace, arm: Any, *, rate_alone: bool = False) -> Any:
    """The :class:`~dynshape.control.Controller` of the flags, for ``arm``, or ``None`` (open loop).

    ``rate_alone``: ``--torque-rate-limit`` may go without a feedback controller (``plan``'s export
    reads it as the arm's limit).

    Raises
    ------
    InvalidInputError
        One line naming the flag: a gain, delay or sensor flag without ``--controller pd`` or
        ``computed-torque``, a feedback controller without gains, ``--kp`` without ``--kd``, a count
        other than 1 or one per joint, a negative or non-finite value, a delay out of range.
    """
    from dynshape.control import MAX_DELAY, Controller, stiff_gains

    kind = getattr(args, "controller", None)
    given = controller_flags_given(args)
    if kind in (None, "open-loop"):
        loose = [f for f in given if not (rate_alone and f == "--torque-rate-limit")]
        if loose:
            said = "--controller open-loop" if kind else "no --controller (open loop)"
            raise InvalidInputError(f"{loose[0]} needs a feedback controller, --controller pd or "
                                    f"computed-torque (with {said} the plan's torque runs alone)")
        return None
    n = arm.n
    stiff = bool(getattr(args, "stiff_gains", None))
    if stiff and (args.kp is not None or args.kd is not None):
        raise InvalidInputError("give the gains once: --stiff-gains or --kp K ... --kd D ..., not both")
    if not stiff and (args.kp is None or args.kd is None):
        missing = "--kd" if args.kp is not None else "--kp" if args.kd is not None else "--kp and --kd"
        raise InvalidInputError(f"--controller {kind} needs {missing} (the gains, one for all or one per "
                                f"joint of {', '.join(arm.joint_names)}), or --stiff-gains for the arm's "
                                "stiff set")
    if stiff:
        kp, kd = stiff_gains(arm)
    else:
        kp = _values("--kp", args.kp, n, "N m/rad" if kind == "pd" else "1/s^2")
        kd = _values("--kd", args.kd, n, "N m s/rad" if kind == "pd" else "1/s")
    scale = 1.0 if args.gain_scale is None else float(_values("--gain-scale", [args.gain_scale], 1, "")[0])
    delay = 0 if args.control_delay is None else args.control_delay
    if not 0 <= delay <= MAX_DELAY:
        raise InvalidInputError(f"--control-delay must be a whole number of control periods in "
                                f"[0, {MAX_DELAY}], got {delay}")
    options: dict[str, Any] = {"gain_scale": scale, "delay": delay}
    if args.measurement_noise is not None:
        sq, sqd = _values("--measurement-noise", args.measurement_noise, 2, "rad and rad/s")
        options["measurement_std"] = np.array([[sq] * n, [sqd] * n])
    if args.encoder_resolution is not None:
        options["resolution"] = _values("--encoder-resolution", args.encoder_resolution, n, "rad",
                                        largest=1.0)
    rate = rate_limit_from_args(args, n)
    if rate is not None:
        options["torque_rate"] = rate
    try:
        return Controller(kind, kp, kd, **options)
    except InvalidInputError as exc:  # a bound of the value's own (a gain beyond any drive, a huge scale)
        text = str(exc)
        for name, flag in (("kp", "--kp"), ("kd", "--kd"), ("gain_scale", "--gain-scale"),
                           ("measurement_std", "--measurement-noise"), ("resolution", "--encoder-resolution"),
                           ("torque_rate", "--torque-rate-limit"), ("delay", "--control-delay")):
            text = text.replace(f"`{name}`", flag)
        raise InvalidInputError(text) from None


def controller_payload(controller: Any) -> dict[str, Any]:
    """The ``--json`` key ``controller`` ({} for open loop): kind, gains, scale, delay, sensor, rate
    limit (``null``: none), and ``label``, the text line's :meth:`~dynshape.control.Controller.describe`."""
    if controller is None:
        return {}
    rate = [None if math.isinf(r) else float(r) for r in controller.torque_rate]
    return {"controller": {
        "kind": controller.kind, "kp": controller.kp.tolist(), "kd": controller.kd.tolist(),
        "gain_scale": controller.gain_scale, "delay_periods": controller.delay,
        "measurement_std": {"q_rad": controller.measurement_std[0].tolist(),
                            "qd_rad_s": controller.measurement_std[1].tolist()},
        "encoder_resolution_rad": controller.resolution.tolist(), "torque_rate_limit_nm_s": rate,
        "label": controller.describe()}}


def controller_lines(controller: Any) -> list[str]:
    """The text report's line ``controller: <describe()>`` ([] for open loop)."""
    return [] if controller is None else [f"controller: {controller.describe()}"]
