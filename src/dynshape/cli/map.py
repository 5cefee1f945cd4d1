"""``dynshape map``: a hittability map, P(hit) over targets, directions and speeds, computed on Dask.

The planners are named as everywhere else at the command line: ``paper`` and ``robust``. The task
flags (a ready pose as ``--start-deg``, a hit time, a run-up, a moving ball, the success tolerance;
docs/design.md §8) hold for every cell: they go to the map as one
:class:`~dynshape.task.HitTask` (``task=``), built at the grid's first cell, whose target and
velocity the map replaces cell by cell.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from dynshape.cli.control_options import (
    add_controller_args,
    controller_from_args,
    controller_lines,
    controller_payload,
)
from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_json_arg,
    add_model_error_arg,
    add_noise_args,
    add_quiet_arg,
    arm_from_args,
    model_error_from_args,
    noise_from_args,
)
from dynshape.cli.output import emit
from dynshape.cli.task_options import add_hit_task_args, hit_task_flags_given, task_from_args, task_keyword
from dynshape.errors import InvalidInputError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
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
    add_hit_task_args(p, where=" of every cell (docs/design.md §8)")
    p.add_argument("--planners", default="paper,robust", help="comma-separated: paper, robust (default both)")
    add_noise_args(p, default=f"default {PAPER_VARIANCE[0]:g} for every joint of the reference arm",
                   model_default="additive for the reference arm, per-motor for a URDF arm")
    add_model_error_arg(p, what="every Monte Carlo trial of every cell (the prediction: its mean and spread)")
    add_controller_args(p, what="every Monte Carlo trial of every cell and the prediction assume")
    p.add_argument("--trials", type=int, default=2000, help="Monte Carlo trials per cell and planner (2000)")
    p.add_argument("--seed", type=int, default=0, help="the map's seed (default 0)")
    p.add_argument("--robust-budget", type=int, default=40, help="predictions per robust plan (default 40)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="worker processes of a LocalCluster (default 2)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler")
    p.add_argument("--out", required=True, metavar="STORE.zarr", help="the Zarr store (resumed if it exists)")
    p.add_argument("--plot", default=None, metavar="MAP.png", help="also draw the heat maps")
    add_arm_args(p)
    add_quiet_arg(p)
    add_json_arg(p)


def _grids(args: argparse.Namespace, arm: Any) -> list[np.ndarray]:
    """The target grids of ``--x``, ``--y`` (and ``--z`` for a task with 3 axes)."""
    grids = []
    axes = (("--x", args.x), ("--y", args.y)) + ((("--z", args.z),) if arm.m == 3 else ())
    for flag, (lo, hi, count) in axes:
        if not float(count).is_integer() or count < 1 or not (np.isfinite(lo) and np.isfinite(hi)):
            raise InvalidInputError(f"{flag} needs START STOP COUNT with a whole COUNT >= 1, "
                                    f"got {lo} {hi} {count}")
        grids.append(np.linspace(lo, hi, int(count)))
    return grids


def _store_path(text: str) -> Path:
    """``--out`` checked before any work: a map store to resume, or a new path in an existing,
    writable folder (a missing folder is not created)."""
    from dynshape.errors import OutputError
    from dynshape.fileio import check_writable_folder

    if not text.strip():
        raise InvalidInputError("--out must be a path, got an empty one")
    out = Path(text)
    if out.exists() or out.is_symlink():
        if out.is_symlink() or not out.is_dir() or not (out / ".zgroup").exists():
            raise InvalidInputError(f"--out '{out}' exists and is not a map store; choose a new path")
        return out
    try:
        check_writable_folder(out.parent)
    except OutputError as exc:
        raise OutputError(f"--out '{out}': {exc}") from None
    return out


def quiet_dask() -> None:
    """Keep Dask's own logging (worker-kill warnings at every normal close, tracebacks when the
    cluster is stopped while it starts) off the terminal: errors only, here and in the workers
    (through the environment they inherit). A map's own failures are reported by the map."""
    import logging
    import os

    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
    os.environ.setdefault("DASK_DISTRIBUTED__LOGGING__DISTRIBUTED", "critical")
    import dask

    dask.config.set({"logging.distributed": "critical", "distributed.logging.distributed": "critical",
                     "distributed.admin.tick.limit": "1h"})
    for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker",
                 "distributed.core", "distributed.comm", "distributed.process", "distributed.utils_perf",
                 "distributed.client", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _check_address(address: str) -> None:
    """One line unless ``address`` reads as a Dask scheduler's address (checked before any work)."""
    ok = bool(address.strip()) and not any(c.isspace() for c in address)
    if ok:
        from distributed.comm.addressing import get_address_host_port

        try:
            get_address_host_port(address)  # a scheme (tcp:// by default), a host and a port
        except (ValueError, TypeError):
            ok = False
    if not ok:
        raise InvalidInputError(f"--scheduler '{address}' is not an address of a Dask scheduler; give one "
                                "such as tcp://HOST:PORT")


def _connect(address: str) -> Any:
    """A client of the Dask scheduler at ``address``, or one line saying why not."""
    from distributed import Client

    try:
        return Client(address, timeout="10s")
    except (OSError, ValueError, TypeError, TimeoutError) as exc:
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InvalidInputError(f"--scheduler '{address}': cannot reach a Dask scheduler there "
                                f"({why[:160]}); give an address such as tcp://HOST:PORT") from None


def run(args: argparse.Namespace) -> int:
    from dynshape.experiments.experiment import MAX_TRIALS
    from dynshape.experiments.maps import MAP_PLANNERS, check_cell_memory, hittability_map
    from dynshape.progress import Progress

    arm = arm_from_args(args)
    if arm.m not in (2, 3):
        raise InvalidInputError(f"'dynshape map' maps a planar (x-y) or spatial (x-y-z) task; the arm's task "
                                f"has {arm.m} axis")
    if arm.m == 2 and args.z is not None:
        raise InvalidInputError("--z applies to an arm with 3 task axes (--task-axes xyz); this arm's task "
                                "is planar (x-y)")
    if arm.m == 3 and args.z is None:
        raise InvalidInputError("an arm with 3 task axes needs --z Z0 Z1 NZ, the target z grid")
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE, arm=arm,
                            per_motor_default=args.urdf is not None)  # docs/guide/noise.md
    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    bad = [p for p in planners if p not in MAP_PLANNERS]
    if bad or not planners:
        raise InvalidInputError(f"--planners must be a comma-separated list of {', '.join(MAP_PLANNERS)}, "
                                f"got '{args.planners}'")
    grids = _grids(args, arm)
    controller = controller_from_args(args, arm)
    extra: dict[str, Any] = {}
    if hit_task_flags_given(args):
        a = np.deg2rad(args.directions_deg[0])
        first = args.speed[0] * np.array([np.cos(a), np.sin(a), 0.0][: arm.m])
        task = task_from_args(args, arm, target=[float(g[0]) for g in grids], velocity=first.tolist(),
                              check_reach=False)  # a cell out of reach is the map's to report
        extra = task_keyword(task, args)
    if args.workers is not None and args.scheduler is not None:
        raise InvalidInputError("give --workers or --scheduler, not both")
    from dynshape.experiments.maps import MAX_WORKERS
    from dynshape.validation import as_count

    workers = 2 if args.workers is None else as_count("--workers", args.workers, minimum=1,
                                                      maximum=MAX_WORKERS)
    as_count("--trials", args.trials, minimum=1, maximum=MAX_TRIALS)
    check_cell_memory(args.trials, arm.n)
    if args.scheduler is not None:
        _check_address(args.scheduler)
    out = _store_path(args.out)
    quiet_dask()
    client = None
    if args.scheduler is not None:
        client = _connect(args.scheduler)
    start = time.perf_counter()
    try:
        total = int(np.prod([len(g) for g in grids])) * len(args.directions_deg) * len(args.speed)
        with Progress(total, label="map", unit="cells", enabled=False if args.quiet else None) as bar:
            def on_block(done: int, total: int) -> None:
                bar.advance_to(done)

            result = hittability_map(arm, tuple(grids), args.directions_deg, args.speed,
                                     planners=planners, noise=noise, trials=args.trials, seed=args.seed,
                                     client=client, store=out, workers=workers,
                                     robust_budget=args.robust_budget, on_block=on_block,
                                     model_error=model_error_from_args(args), **extra,
                                     controller=controller)
    finally:
        if client is not None:
            client.close()
    seconds = time.perf_counter() - start
    if args.plot is not None:
        from dynshape.report.maps import plot_map

        plot_map(result, args.plot)
    payload: dict[str, Any] = {"out": str(out), "seconds": seconds, "cells": int(result["done"].size),
                               "plot": args.plot}
    payload |= controller_payload(controller)
    lines = [f"map of {result['done'].size} cells written to {out} in {seconds:.1f} s"]
    lines += controller_lines(controller)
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
    emit(args, payload, "\n".join(lines))
    return 0
