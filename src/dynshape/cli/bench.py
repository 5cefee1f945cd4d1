"""``dynshape bench``: throughput of the simulators, planning and reproduce times (:mod:`dynshape.bench`)."""

from __future__ import annotations

import argparse

from dynshape.cli.options import add_json_arg, add_quiet_arg

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test, not a measurement")
    add_quiet_arg(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    from dynshape.bench import main as bench_main

    return bench_main(quick=args.quick, as_json=args.json, quiet=args.quiet)
