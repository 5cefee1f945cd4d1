"""Hittability maps: where, in which direction and how fast an arm hits reliably (docs/design.md §7 "Maps").

A map is an :class:`xarray.Dataset` over the dimensions ``(x, y, direction, speed)`` for a planar
task (2 task axes) and ``(x, y, z, direction, speed)`` for a spatial one (3 task axes): the targets
on an x-by-y(-by-z) grid of task coordinates [m] (in the arm's ``task_axes`` order), the hitting
directions [deg] and the hitting speeds [m/s]. A direction ``a`` is the angle from +x in the task
plane, velocity ``speed * (cos a, sin a)``, for a planar task; for a spatial task it is the azimuth
from +x in the x-y plane with the velocity horizontal, ``speed * (cos a, sin a, 0)`` (x-y is the
horizontal plane for ``task_axes`` (0, 1, 2) and gravity along -z, as a URDF arm's default). For
every planner (``paper``: the paper's three phases; ``robust``: the robust planner) it
holds, per cell,

* ``{planner}_feasible`` (bool) and ``{planner}_reason`` (str, empty when feasible): whether the
  planner found a plan within the arm's limits, and why not, whole (a variable-length string: the
  planner's error, or a plan over a torque, joint-velocity or joint limit with the measured excess,
  :mod:`~dynshape.experiments.rows`);
* ``{planner}_predicted``: the predicted hit probability (:func:`~dynshape.analysis.predict_hit`),
  ``{planner}_valid`` its validity verdict;
* ``{planner}_simulated`` with ``{planner}_simulated_lo`` / ``_hi`` (Wilson 95 % interval): the
  hit rate of ``trials`` noisy coasting trials on the compiled engine; ``{planner}_success``: the
  share of them that hit with the ball within the task's direction tolerance (NaN where the
  evaluator does not report it yet);
* ``{planner}_swing_duration`` [s]: the plan's time to the hit.

Infeasible cells hold NaN in the numeric variables: a plan over a limit gets no hit rate.
``done`` (bool) marks the finished cells. Each planner is a row of its own (docs/design.md §8
"Rows"): the paper's plan of a cell is made once and seeds ``robust``
(:func:`~dynshape.experiments.robust_jobs.task_robust_plan`, the task planner), which is planned
without it where the paper's planner fails.

A ``task`` (:class:`~dynshape.task.HitTask`) gives the constraints every cell shares (start, hit
time or window, minimum run-up, ball velocity, direction tolerance, bat): each cell plans
``dataclasses.replace(task, target=..., velocity=...)``; its summary without the target and
velocity is the map's ``task`` attribute.

Every cell is a pure function of its coordinates and the configuration: its Monte Carlo seed comes
from ``numpy.random.SeedSequence(seed, spawn_key=(cell,))`` with ``cell`` its flat (C-order) index,
and both planners of a cell see the same noise draws. So a map is the same on any number of workers
and in any order. A task is one target: every direction, speed and planner there (about 1–10 s of
work); the arm and the noise are scattered to the workers once.

With ``store`` (a Zarr directory) the map is a template written first (all NaN, ``done`` False),
each finished target is written into its region as it arrives and then marked done, and a rerun on
the same store computes only the targets not yet done; :func:`xarray.open_zarr` opens it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dynshape.errors import DynshapeError, InvalidInputError
from dynshape.experiments.map_store import definition, encoding, open_store, store_block, task_attr
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise, NoiseModel, SignalDependentNoise, as_noise, noise_parts

__all__ = ["MAP_PLANNERS", "MAX_WORKERS", "check_cell_memory", "direction_vector", "hittability_map",
           "map_dims", "wilson_interval"]

#: The planners a map compares: name -> plan_hit objective.
MAP_PLANNERS = {"paper": "paper", "robust": "robust"}
#: Most worker processes of the map's own LocalCluster (each is a Python process of a few hundred MB).
MAX_WORKERS = 64
#: The fewest plant steps a cell's swing takes, for the memory check made before any cell.
MIN_CELL_STEPS = 200
#: The numeric per-planner variables (NaN when infeasible).
_FLOAT_VARS = ("predicted", "simulated", "simulated_lo", "simulated_hi", "success", "swing_duration")
DIMS = ("x", "y", "direction", "speed")
#: The dimensions of a spatial (3 task axes) map.
DIMS_3D = ("x", "y", "z", "direction", "speed")
#: The 3-D direction convention, stored as the map's ``direction`` attribute.
DIRECTION_3D = "azimuth from +x in the x-y plane; velocity speed * (cos a, sin a, 0)"


def check_cell_memory(trials: int, n: int) -> None:
    """Refuse ``trials`` per cell whose Monte Carlo (trials x steps states of ``n`` joints) would not
    fit in memory even for the shortest swing (:data:`MIN_CELL_STEPS` plant steps): checked before
    any cell, or every cell would fail with the same reason."""
    from dynshape.validation import check_trials_memory

    check_trials_memory("a cell's Monte Carlo", trials, n, steps=MIN_CELL_STEPS)


def map_dims(m: int) -> tuple[str, ...]:
    """The dimensions of a map over ``m`` (2 or 3) task coordinates."""
    return DIMS if m == 2 else DIMS_3D


def direction_vector(direction_deg: float, m: int) -> np.ndarray:
    """The unit hitting direction (m,) of angle ``direction_deg`` (see the module doc)."""
    angle = np.deg2rad(direction_deg)
    unit = np.array([np.cos(angle), np.sin(angle)])
    return unit if m == 2 else np.append(unit, 0.0)


def wilson_interval(hits: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (default 95 %)."""
    if trials <= 0:
        return float("nan"), float("nan")
    p = hits / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    lo = 0.0 if hits == 0 else max(0.0, centre - half)
    hi = 1.0 if hits == trials else min(1.0, centre + half)
    return lo, hi


@dataclass(frozen=True)
class _Config:
    planners: tuple[str, ...]
    trials: int
    seed: int
    robust_budget: int
    task: Any = None  # a HitTask template (its target and velocity replaced per cell), or None
    model_error: Any = None  # a ModelUncertainty (a plant per trial, predicted too), or None
    controller: Any = None  # a feedback Controller every trial runs and the prediction predicts, or None


def _reasons(shape: tuple[int, ...]) -> np.ndarray:
    """Empty reasons of ``shape``: variable-length strings, so that each reason is kept whole."""
    out = np.empty(shape, dtype=object)
    out[...] = ""
    return out


def _cell_task(arm: Arm, target: np.ndarray, velocity: np.ndarray, template: Any) -> Any:
    """The task of one cell: ``template``'s constraints at ``target`` and ``velocity``, checked for
    ``arm``."""
    from dataclasses import replace

    from dynshape.task import HitTask

    if template is None:
        return HitTask.for_arm(arm, target, velocity)
    return replace(template, target=target, velocity=velocity).check(arm)


def cell_seed(seed: int, cell: int) -> int:
    """The Monte Carlo seed of flat cell ``cell`` (an int >= 0)."""
    return int(np.random.SeedSequence(seed, spawn_key=(cell,)).generate_state(1)[0])


def _empty() -> dict[str, Any]:
    out: dict[str, Any] = {"feasible": False, "valid": False, "reason": ""}
    out.update({k: float("nan") for k in _FLOAT_VARS})
    return out


def _feedback(controller: Any, arm: Arm) -> Any:
    """``controller`` checked for ``arm``; ``None`` for open loop (a map of old)."""
    from dynshape.control import as_controller

    c = as_controller(controller, arm)
    return None if c.is_open_loop else c


def _why(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}"


def _cells(arm: Arm, noise: NoiseModel, target: np.ndarray, direction_deg: float, speed: float,
           mc_seed: int, config: _Config) -> dict[str, dict[str, Any]]:
    """Every planner at one cell (a pure function of its arguments): planner -> its variables.

    The paper's plan is made once; it is the ``paper`` row and seeds ``robust``."""
    from dynshape.analysis import plan_bat, predict_hit
    from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
    from dynshape.experiments.robust_jobs import task_robust_plan
    from dynshape.experiments.rows import breach_reason, row_stats
    from dynshape.planning import plan_hit
    from dynshape.planning.settings import PlannerSettings

    velocity = speed * direction_vector(direction_deg, arm.m)
    out = {p: _empty() for p in config.planners}
    try:
        task = _cell_task(arm, target, velocity, config.task)
    except DynshapeError as exc:  # the cell's task itself (e.g. out of reach): every row's reason
        for row in out.values():
            row["reason"] = _why(exc)
        return out
    settings = PlannerSettings.for_arm(arm)
    paper = paper_why = None
    try:
        paper = plan_hit(arm, task.target, task.velocity, settings=settings)
    except DynshapeError as exc:
        paper_why = _why(exc)
    for planner in config.planners:
        row = out[planner]
        try:
            if planner == "paper":
                if paper is None:
                    row["reason"] = paper_why
                    continue
                plan = paper
            else:
                plan = task_robust_plan(arm, task, noise, shaped=paper, budget=config.robust_budget,
                                        settings=settings)
            breach = breach_reason(arm, plan)
            if breach is not None:  # never a hit rate for a plan over a limit
                row["reason"] = f"over the limits: {breach}"
                continue
            geometry = plan_bat(arm, plan.q[plan.hit_index], task.velocity, task.target, task.bat)
            pred = predict_hit(arm, plan, geometry, noise, model_error=config.model_error,
                               controller=config.controller)
            mc = MonteCarloSettings(trials=config.trials, seed=mc_seed, model_error=config.model_error,
                                    controller=config.controller)
            outcome = coasting_outcome(arm, plan, geometry, noise, mc=mc)[1]
        except DynshapeError as exc:
            row["reason"] = _why(exc)
            continue
        lo, hi = wilson_interval(int(outcome.hits), int(outcome.trials))
        success = row_stats(outcome, task.direction_tolerance).get("success_rate")
        row.update(feasible=True, valid=bool(pred.valid), predicted=float(pred.hit_probability),
                   simulated=float(outcome.hit_rate), simulated_lo=lo, simulated_hi=hi,
                   success=float("nan") if success is None else float(success),  # type: ignore[arg-type]
                   swing_duration=float(plan.swing_duration))
    return out


def _target_block(arm: Arm, noise: NoiseModel, index: tuple[int, ...], target: np.ndarray,
                  directions: np.ndarray, speeds: np.ndarray, shape: tuple[int, ...],
                  config: _Config) -> dict[str, Any]:
    """Every direction, speed and planner at the target of grid ``index``: arrays of shape (nd, ns)."""
    clock = time.perf_counter()
    nd, ns = len(directions), len(speeds)
    block: dict[str, Any] = {"index": index}
    for planner in config.planners:
        for name in (*_FLOAT_VARS,):
            block[f"{planner}_{name}"] = np.full((nd, ns), np.nan)
        block[f"{planner}_feasible"] = np.zeros((nd, ns), bool)
        block[f"{planner}_valid"] = np.zeros((nd, ns), bool)
        block[f"{planner}_reason"] = _reasons((nd, ns))
    for a, d in enumerate(directions):
        for b, v in enumerate(speeds):
            cell = int(np.ravel_multi_index((*index, a, b), shape))
            mc_seed = cell_seed(config.seed, cell)
            for planner, res in _cells(arm, noise, target, float(d), float(v), mc_seed, config).items():
                for key, value in res.items():
                    block[f"{planner}_{key}"][a, b] = value
    block["seconds"] = time.perf_counter() - clock
    return block


def _template(grids: tuple[np.ndarray, ...], directions: np.ndarray, speeds: np.ndarray,
              config: _Config, noise: NoiseModel, arm: Arm) -> Any:
    from importlib.metadata import PackageNotFoundError, version

    import xarray as xr

    try:
        dynshape_version = version("dynshape")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree without metadata
        dynshape_version = "unknown"

    dims = map_dims(len(grids))
    shape = (*(len(g) for g in grids), len(directions), len(speeds))
    data: dict[str, Any] = {}
    for planner in config.planners:
        for name in _FLOAT_VARS:
            data[f"{planner}_{name}"] = (dims, np.full(shape, np.nan))
        data[f"{planner}_feasible"] = (dims, np.zeros(shape, bool))
        data[f"{planner}_valid"] = (dims, np.zeros(shape, bool))
        data[f"{planner}_reason"] = (dims, _reasons(shape))
    data["done"] = (dims, np.zeros(shape, bool))
    coords = dict(zip(dims, (*grids, directions, speeds), strict=True))
    ds = xr.Dataset(data, coords=coords)
    for axis in dims[: len(grids)]:
        ds[axis].attrs["units"] = "m"
    ds["direction"].attrs["units"] = "deg"
    ds["speed"].attrs["units"] = "m/s"
    for planner in config.planners:
        ds[f"{planner}_swing_duration"].attrs["units"] = "s"
        for name in ("predicted", "simulated", "simulated_lo", "simulated_hi"):
            ds[f"{planner}_{name}"].attrs["long_name"] = f"{planner} planner: {name} hit probability"
        ds[f"{planner}_success"].attrs["long_name"] = (
            f"{planner} planner: share of trials that hit with the ball within the direction tolerance")
    ds.attrs.update(
        noise=json.dumps(noise.describe()), seed=int(config.seed), trials=int(config.trials),
        planners=",".join(config.planners), robust_budget=int(config.robust_budget),
        arm=f"{arm.urdf_path.name}: {', '.join(arm.joint_names)} -> {arm.tip_frame}",
        dynshape_version=dynshape_version,
        interval="Wilson 95 %", cell_seed="SeedSequence(seed, spawn_key=(flat C-order cell index,))",
        task=task_attr(config.task),
        definition=json.dumps(definition(arm, noise, config, grids, directions, speeds, dynshape_version),
                              sort_keys=True),
    )
    ds["digest"] = (dims[: len(grids)], _reasons(shape[: len(grids)]))
    ds["digest"].attrs["long_name"] = "sha256 of each finished target's data (empty until it is done)"
    if config.model_error is not None:  # a map without one keeps the attributes it had
        ds.attrs["model_error"] = config.model_error.spec()
    if config.controller is not None:  # nor one without a controller
        ds.attrs["controller"] = config.controller.describe()
    if len(grids) == 3:  # a planar map's attributes stay as they were
        ds.attrs["direction"] = DIRECTION_3D
        ds["direction"].attrs["long_name"] = "hitting azimuth from +x in the x-y plane (velocity horizontal)"
    return ds


def _grid(name: str, values: ArrayLikeSeq) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"`{name}` must be a non-empty 1-D sequence of finite numbers")
    if np.unique(arr).size != arr.size:
        raise InvalidInputError(f"`{name}` must not repeat values")
    return arr


ArrayLikeSeq = Sequence[float] | np.ndarray


def hittability_map(
    arm: Arm,
    targets: tuple[ArrayLikeSeq, ...],
    directions: ArrayLikeSeq,
    speeds: ArrayLikeSeq,
    *,
    planners: Sequence[str] = ("paper", "robust"),
    noise: NoiseModel,
    trials: int,
    seed: int,
    client: Any = None,
    store: str | Path | None = None,
    robust_budget: int = 40,
    workers: int = 2,
    on_block: Callable[[int, int], None] | None = None,
    task: Any = None,
    model_error: Any = None,
    controller: Any = None,
) -> Any:
    """The hittability map of ``arm`` (see the module doc) as an :class:`xarray.Dataset`.

    Parameters
    ----------
    targets
        ``(xs, ys)`` for a planar task (``arm.m == 2``) or ``(xs, ys, zs)`` for a spatial one
        (``arm.m == 3``): the grid of targets [m] in task coordinates.
    directions, speeds
        Hitting directions [deg] and speeds [m/s]. A direction is the angle from +x in the task
        plane (planar) or the azimuth from +x in the x-y plane with the velocity horizontal,
        ``(cos a, sin a, 0)`` (spatial).
    planners
        Any of ``"paper"`` and ``"robust"``.
    noise, trials, seed
        The torque noise of the prediction, the robust planner and the Monte Carlo (any model the
        prediction takes, docs/guide/noise.md; the store records its ``describe()``); trials per cell
        and planner; the map's seed (cells' seeds are spawned from it).
    client
        A ``distributed.Client``; ``None`` makes a ``LocalCluster`` of ``workers`` processes (one
        thread each) and closes it afterwards.
    store
        A Zarr directory: finished targets are written as they arrive; an existing store of the same
        configuration is resumed (its done targets are skipped).
    on_block
        Called as ``on_block(cells_done, cells_total)`` after every finished target (e.g. a progress
        bar); an exception it raises stops the map (the store keeps the targets written so far).
    task
        A :class:`~dynshape.task.HitTask` whose constraints every cell shares (start, hit time or
        window, minimum run-up, ball velocity, direction tolerance, bat); its target and velocity
        are replaced by each cell's (``dataclasses.replace``). ``None``: the target and velocity
        alone, at the paper's bat and tolerance.
    model_error
        A :class:`~dynshape.model.ModelUncertainty`: every trial of every cell simulates its own plant,
        and the prediction carries its mean and spread (the robust planner plans without it); stored
        as the attribute ``model_error``. Default ``None``.
    controller
        A feedback :class:`~dynshape.control.Controller` every trial of every cell runs and the
        prediction predicts (the robust planner plans without it); stored as the attribute
        ``controller`` (its ``describe()``). Default ``None``: open loop.
    """
    import xarray as xr

    if arm.m not in (2, 3):
        raise InvalidInputError(f"a map needs a planar (m = 2) or spatial (m = 3) task, the arm has "
                                f"m = {arm.m}")
    if len(targets) != arm.m:
        raise InvalidInputError(f"`targets` must be {'(xs, ys)' if arm.m == 2 else '(xs, ys, zs)'}: one grid "
                                f"per task coordinate of the arm (m = {arm.m}), got {len(targets)} grids")
    grids = tuple(_grid(f"{axis}s", values) for axis, values in zip("xyz", targets, strict=False))
    dirs, spd = _grid("directions", directions), _grid("speeds", speeds)
    if np.any(spd <= 0):
        raise InvalidInputError("`speeds` must be > 0 m/s")
    planners = tuple(planners)
    unknown = [p for p in planners if p not in MAP_PLANNERS]
    if not planners or unknown or len(set(planners)) != len(planners):
        raise InvalidInputError(f"`planners` must be distinct names among {', '.join(MAP_PLANNERS)}, "
                                f"got {list(planners)}")
    stream, _ = noise_parts(as_noise(noise, arm.n)) if isinstance(noise, NoiseModel) else (noise, None)
    if not isinstance(noise, NoiseModel) or not (stream is None or isinstance(
            stream, (GaussianWhiteNoise, SignalDependentNoise))):
        raise InvalidInputError("`noise` must be a GaussianWhiteNoise, SignalDependentNoise, GainError or a "
                                f"NoiseSum of them (what the prediction takes), got {type(noise).__name__}")
    from dataclasses import replace

    from dynshape.task import HitTask

    if task is not None:
        if not isinstance(task, HitTask):
            raise InvalidInputError(f"`task` must be a HitTask (its target and velocity are replaced per "
                                    f"cell) or None, got {type(task).__name__}")
        if task.target.size != arm.m:
            raise InvalidInputError(f"`task` has {task.target.size} task coordinates, the arm {arm.m}")
        if task.start is not None:  # sized for the arm and within its limits: checked once, for every cell
            replace(task, target=arm.position(arm.check_q(task.start, "start"))).check(arm)
    from dynshape.model.model_error import as_model_error

    config = _Config(planners=planners, trials=int(trials), seed=int(seed), robust_budget=int(robust_budget),
                     task=task, model_error=as_model_error(model_error),
                     controller=_feedback(controller, arm))
    from dynshape.experiments.experiment import MAX_TRIALS
    from dynshape.validation import as_count

    as_count("trials", config.trials, minimum=1, maximum=MAX_TRIALS)
    check_cell_memory(config.trials, arm.n)
    as_count("seed", config.seed, minimum=0)
    as_count("workers", workers, minimum=1, maximum=MAX_WORKERS)
    from dynshape.planning.robust import MIN_BUDGET

    # checked here, or every robust cell would fail with the same InvalidInputError as its "reason"
    as_count("robust_budget", config.robust_budget, minimum=MIN_BUDGET)
    shape = (*(len(g) for g in grids), len(dirs), len(spd))
    template = _template(grids, dirs, spd, config, noise, arm)

    path = None if store is None else Path(store)
    if path is not None and (path / ".zgroup").exists():
        result = open_store(path, template)
    else:
        result = template.copy(deep=True)
        if path is not None:
            template.to_zarr(path, mode="w", encoding=encoding(template), consolidated=True, zarr_format=2)
    todo = [index for index in np.ndindex(*shape[:-2]) if not bool(result["done"].values[index].all())]
    done_cells = int(result["done"].values.sum())
    total_cells = int(np.prod(shape))
    if on_block is not None:
        on_block(done_cells, total_cells)
    if todo:
        own = client is None
        if own:
            from distributed import Client, LocalCluster

            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=":0")
            client = Client(cluster)
        try:
            done_cells = _run(client, arm, noise, todo, grids, dirs, spd, shape, config, result, path,
                              on_block, done_cells, total_cells)
        finally:
            if own:
                client.close()
                cluster.close()
    if path is not None:
        return xr.open_zarr(path).load()
    return result


def _run(client: Any, arm: Arm, noise: NoiseModel, todo: list[tuple[int, ...]],
         grids: tuple[np.ndarray, ...], dirs: np.ndarray, spd: np.ndarray, shape: tuple[int, ...],
         config: _Config, result: Any, path: Path | None, on_block: Callable[[int, int], None] | None,
         done_cells: int, total_cells: int) -> int:
    from distributed import as_completed

    arm_f = client.scatter(arm, broadcast=True)
    noise_f = client.scatter(noise, broadcast=True)
    futures = [client.submit(_target_block, arm_f, noise_f, index,
                             np.array([float(g[i]) for g, i in zip(grids, index, strict=True)]), dirs, spd,
                             shape, config, pure=False)
               for index in todo]
    per_block = shape[-2] * shape[-1]
    try:
        for fut in as_completed(futures):
            block = fut.result()
            store_block(result, block, path)
            done_cells += per_block
            fut.release()
            if on_block is not None:
                on_block(done_cells, total_cells)
    finally:
        for fut in futures:
            fut.cancel()
    return done_cells
