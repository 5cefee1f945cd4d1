"""The table of ``dynshape``'s commands: name -> (module, one-line summary).

Each command is one module of this package with two functions, ``add_arguments(parser)`` and
``run(args) -> int``; it is imported only when it runs or its ``--help`` is asked for, so the table
(and ``dynshape --help``, which lists it) costs no import of the library's heavy dependencies. A new
command is a module and a row here.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from typing import NamedTuple, Protocol

__all__ = ["COMMANDS", "Command", "CommandModule", "load_command"]


class Command(NamedTuple):
    """A row of :data:`COMMANDS`: the module that implements the command, and what it does."""

    module: str
    summary: str


class CommandModule(Protocol):
    """What a command's module offers."""

    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


#: Every command, in the order ``dynshape --help`` lists them.
COMMANDS: dict[str, Command] = {
    "info": Command("dynshape.cli.info", "the arm's joints, limits, link parameters and inertia maxima"),
    "singular": Command("dynshape.cli.singular", "sigma, u_max and the task point at a configuration"),
    "plan": Command("dynshape.cli.plan",
                    "plan a hit (the paper's planner or the robust one) and write it as NPZ"),
    "predict": Command("dynshape.cli.predict",
                       "predict a plan's hit probability under torque noise (no Monte Carlo)"),
    "simulate": Command("dynshape.cli.simulate",
                        "Monte-Carlo a plan file: contact, success, ball direction, lateral offset"),
    "animate": Command("dynshape.cli.animate",
                       "animate a plan's swing: arm, bat, ball, u_max, noise, ghosts"),
    "reproduce": Command("dynshape.cli.reproduce", "regenerate the paper's figures and numbers as a report"),
    "study": Command("dynshape.cli.study",
                     "the whole study for any arm: plans, Monte Carlo, MuJoCo checks, a report"),
    "map": Command("dynshape.cli.map",
                   "a hittability map: P(hit) over targets, directions and speeds, on Dask"),
    "trace": Command("dynshape.cli.trace",
                     "trace an end-effector path with u_max along its tangent, predicted and simulated"),
    "bench": Command("dynshape.cli.bench", "throughput of the simulators, planning and reproduce times"),
}


def load_command(name: str) -> CommandModule:
    """The module of command ``name`` (a key of :data:`COMMANDS`), imported now."""
    return importlib.import_module(COMMANDS[name].module)  # type: ignore[return-value]
