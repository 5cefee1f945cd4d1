"""The ``dynshape`` command: thin wrappers that parse, call the public API, print or write.

One module per command (``dynshape.cli.info``, ``.plan``, ...), listed with its summary in the table
:data:`dynshape.cli.commands.COMMANDS` and imported only when that command runs or shows its
``--help``; the option groups several commands share (the arm, the noise, the bat, threads, the
report folder) are :mod:`dynshape.cli.options`, the task's (``--target``, ``--start-deg``, ``--hit-time``,
...) :mod:`dynshape.cli.task_options`; how a command ends (one line on stderr, exit
codes, signals) is :mod:`dynshape.cli.guard`. ``dynshape --version`` and ``dynshape --help`` import
no command and none of MuJoCo, numba or Pinocchio.

Degrees at the command line, radians inside. Every library error becomes one line on stderr and
exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence

from dynshape.cli.commands import COMMANDS, load_command
from dynshape.cli.guard import check_encoding, run_guarded
from dynshape.errors import InvalidInputError

__all__ = ["build_parser", "main", "run_guarded"]


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of the ``dynshape`` command.

    Every command is listed; the options of those in ``commands`` (default: all) are added, which
    imports their modules. ``main`` asks only for the one on its command line.
    """
    import dynshape

    wanted = set(COMMANDS) if commands is None else set(commands)
    parser = argparse.ArgumentParser(
        prog="dynshape",
        description="Robust hitting by dynamics shaping: plan, simulate and reproduce the paper.",
    )
    parser.add_argument("--version", action="version", version=f"dynshape {dynshape.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, command in COMMANDS.items():
        sentence = f"{command.summary[:1].upper()}{command.summary[1:]}."
        p = sub.add_parser(name, help=command.summary, description=sentence)
        if name in wanted:
            load_command(name).add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input, infeasible request or an
    operating-system error such as a full disk, 130 on Ctrl-C, 143 on SIGTERM).

    Every failure is one line on stderr, ``dynshape COMMAND: error: ...``; no traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        check_encoding(argv)
    except InvalidInputError as exc:
        print(f"dynshape: error: {exc}", file=sys.stderr)
        return 2
    chosen = [argv[0]] if argv and argv[0] in COMMANDS else []  # no command: --version, --help, a typo

    def parse_and_run() -> int:  # the heavy imports (NumPy, Pinocchio, MuJoCo) happen in here, guarded
        args = build_parser(chosen).parse_args(argv)
        command = load_command(args.command)
        return command.run(args)

    # the signal handling is in place before anything heavy is imported (this package imports nothing
    # heavy): Ctrl-C or SIGTERM at any moment of the start-up is one line and 130 / 143
    return run_guarded(chosen[0] if chosen else "", parse_and_run)
