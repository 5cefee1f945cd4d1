"""Hittability maps: where, in which direction and how fast an arm hits reliably (DESIGN §7 "Maps").

A map is an :class:`xarray.Dataset` over the dimensions ``(x, y, direction, speed)``: the task-plane
targets on an x-by-y grid, the hitting directions [deg] in the task plane and the hitting speeds
[m/s]. For every planner (``paper``: the paper's three phases; ``robust``: the hit-probability
planner) it holds, per cell,

* ``{planner}_feasible`` (bool) and ``{planner}_reason`` (str, empty when feasible): whether the
  planner found a plan, and why not;
* ``{planner}_predicted``: the predicted hit probability (:func:`~dynshape.analysis.predict_hit`),
  ``{planner}_valid`` its validity verdict;
* ``{planner}_simulated`` with ``{planner}_simulated_lo`` / ``_hi`` (Wilson 95 % interval): the
  hit rate of ``trials`` noisy coasting trials on the compiled engine;
* ``{planner}_swing_duration`` [s]: the plan's time to the hit.

Infeasible cells hold NaN in the numeric variables. ``done`` (bool) marks the finished cells.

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

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dynshape.errors import DynshapeError, InvalidInputError
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise

__all__ = ["MAP_PLANNERS", "hittability_map", "wilson_interval"]

#: The planners a map compares: name -> plan_hit objective.
MAP_PLANNERS = {"paper": "paper", "robust": "hit-probability"}
#: The numeric per-planner variables (NaN when infeasible).
_FLOAT_VARS = ("predicted", "simulated", "simulated_lo", "simulated_hi", "swing_duration")
#: Longest stored reason (characters).
REASON_WIDTH = 200
DIMS = ("x", "y", "direction", "speed")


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


def cell_seed(seed: int, cell: int) -> int:
    """The Monte Carlo seed of flat cell ``cell`` (an int >= 0)."""
    return int(np.random.SeedSequence(seed, spawn_key=(cell,)).generate_state(1)[0])


def _cell(arm: Arm, noise: GaussianWhiteNoise, target: np.ndarray, direction_deg: float, speed: float,
          planner: str, mc_seed: int, config: _Config) -> dict[str, Any]:
    """One planner at one cell: a pure function of its arguments."""
    from dynshape.analysis import bat_and_ball, predict_hit
    from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
    from dynshape.planning import plan_hit

    angle = np.deg2rad(direction_deg)
    velocity = speed * np.array([np.cos(angle), np.sin(angle)])
    out: dict[str, Any] = {"feasible": False, "valid": False, "reason": ""}
    out.update({k: float("nan") for k in _FLOAT_VARS})
    try:
        if planner == "paper":
            plan = plan_hit(arm, target, velocity)
        else:
            plan = plan_hit(arm, target, velocity, objective=MAP_PLANNERS[planner], noise=noise,
                            budget=config.robust_budget)
        geometry = bat_and_ball(arm, plan.q[plan.hit_index], plan.hit_velocity, target=plan.target)
        pred = predict_hit(arm, plan, geometry, noise)
        outcome = coasting_outcome(arm, plan, geometry, noise,
                                   mc=MonteCarloSettings(trials=config.trials, seed=mc_seed))[1]
    except DynshapeError as exc:
        out["reason"] = (f"{type(exc).__name__}: {exc}")[:REASON_WIDTH]
        return out
    lo, hi = wilson_interval(int(outcome.hits), int(outcome.trials))
    out.update(feasible=True, valid=bool(pred.valid), predicted=float(pred.hit_probability),
               simulated=float(outcome.hit_rate), simulated_lo=lo, simulated_hi=hi,
               swing_duration=float(plan.swing_duration))
    return out


def _target_block(arm: Arm, noise: GaussianWhiteNoise, i: int, j: int, x: float, y: float,
                  directions: np.ndarray, speeds: np.ndarray, shape: tuple[int, int, int, int],
                  config: _Config) -> dict[str, Any]:
    """Every direction, speed and planner at target (x[i], y[j]): arrays of shape (nd, ns)."""
    clock = time.perf_counter()
    nd, ns = len(directions), len(speeds)
    block: dict[str, Any] = {"i": i, "j": j}
    for planner in config.planners:
        for name in (*_FLOAT_VARS,):
            block[f"{planner}_{name}"] = np.full((nd, ns), np.nan)
        block[f"{planner}_feasible"] = np.zeros((nd, ns), bool)
        block[f"{planner}_valid"] = np.zeros((nd, ns), bool)
        block[f"{planner}_reason"] = np.full((nd, ns), "", dtype=f"<U{REASON_WIDTH}")
    target = np.array([x, y])
    for a, d in enumerate(directions):
        for b, v in enumerate(speeds):
            cell = int(np.ravel_multi_index((i, j, a, b), shape))
            mc_seed = cell_seed(config.seed, cell)
            for planner in config.planners:
                res = _cell(arm, noise, target, float(d), float(v), planner, mc_seed, config)
                for key, value in res.items():
                    block[f"{planner}_{key}"][a, b] = value
    block["seconds"] = time.perf_counter() - clock
    return block


def _template(xs: np.ndarray, ys: np.ndarray, directions: np.ndarray, speeds: np.ndarray,
              config: _Config, noise: GaussianWhiteNoise, arm: Arm) -> Any:
    import json
    from importlib.metadata import PackageNotFoundError, version

    import xarray as xr

    try:
        dynshape_version = version("dynshape")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree without metadata
        dynshape_version = "unknown"

    shape = (len(xs), len(ys), len(directions), len(speeds))
    data: dict[str, Any] = {}
    for planner in config.planners:
        for name in _FLOAT_VARS:
            data[f"{planner}_{name}"] = (DIMS, np.full(shape, np.nan))
        data[f"{planner}_feasible"] = (DIMS, np.zeros(shape, bool))
        data[f"{planner}_valid"] = (DIMS, np.zeros(shape, bool))
        data[f"{planner}_reason"] = (DIMS, np.full(shape, "", dtype=f"<U{REASON_WIDTH}"))
    data["done"] = (DIMS, np.zeros(shape, bool))
    ds = xr.Dataset(data, coords={"x": xs, "y": ys, "direction": directions, "speed": speeds})
    ds["x"].attrs["units"] = "m"
    ds["y"].attrs["units"] = "m"
    ds["direction"].attrs["units"] = "deg"
    ds["speed"].attrs["units"] = "m/s"
    for planner in config.planners:
        ds[f"{planner}_swing_duration"].attrs["units"] = "s"
        for name in ("predicted", "simulated", "simulated_lo", "simulated_hi"):
            ds[f"{planner}_{name}"].attrs["long_name"] = f"{planner} planner: {name} hit probability"
    ds.attrs.update(
        noise=json.dumps(noise.describe()), seed=int(config.seed), trials=int(config.trials),
        planners=",".join(config.planners), robust_budget=int(config.robust_budget),
        arm=f"{arm.urdf_path.name}: {', '.join(arm.joint_names)} -> {arm.tip_frame}",
        dynshape_version=dynshape_version,
        interval="Wilson 95 %", cell_seed="SeedSequence(seed, spawn_key=(flat C-order cell index,))",
    )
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
    targets: tuple[ArrayLikeSeq, ArrayLikeSeq],
    directions: ArrayLikeSeq,
    speeds: ArrayLikeSeq,
    *,
    planners: Sequence[str] = ("paper", "robust"),
    noise: GaussianWhiteNoise,
    trials: int,
    seed: int,
    client: Any = None,
    store: str | Path | None = None,
    robust_budget: int = 40,
    workers: int = 2,
    on_block: Callable[[int, int], None] | None = None,
) -> Any:
    """The hittability map of ``arm`` (see the module doc) as an :class:`xarray.Dataset`.

    Parameters
    ----------
    targets
        ``(xs, ys)``: the grid of task-plane targets [m].
    directions, speeds
        Hitting directions [deg] (angle from +x in the task plane) and speeds [m/s].
    planners
        Any of ``"paper"`` and ``"robust"``.
    noise, trials, seed
        The torque noise of the prediction, the robust planner and the Monte Carlo; trials per cell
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
    """
    import xarray as xr

    if len(targets) != 2:
        raise InvalidInputError("`targets` must be (xs, ys): a 2-D grid of task-plane targets")
    xs, ys = _grid("xs", targets[0]), _grid("ys", targets[1])
    dirs, spd = _grid("directions", directions), _grid("speeds", speeds)
    if np.any(spd <= 0):
        raise InvalidInputError("`speeds` must be > 0 m/s")
    if arm.m != 2:
        raise InvalidInputError(f"a map over an x-y grid needs a planar task (m = 2), the arm has "
                                f"m = {arm.m}")
    planners = tuple(planners)
    unknown = [p for p in planners if p not in MAP_PLANNERS]
    if not planners or unknown or len(set(planners)) != len(planners):
        raise InvalidInputError(f"`planners` must be distinct names among {', '.join(MAP_PLANNERS)}, "
                                f"got {list(planners)}")
    if not isinstance(noise, GaussianWhiteNoise):
        raise InvalidInputError("`noise` must be a GaussianWhiteNoise")
    config = _Config(planners=planners, trials=int(trials), seed=int(seed), robust_budget=int(robust_budget))
    from dynshape.validation import as_count

    as_count("trials", config.trials, minimum=1)
    as_count("seed", config.seed, minimum=0)
    as_count("workers", workers, minimum=1)
    as_count("robust_budget", config.robust_budget, minimum=1)
    shape = (len(xs), len(ys), len(dirs), len(spd))
    template = _template(xs, ys, dirs, spd, config, noise, arm)

    path = None if store is None else Path(store)
    if path is not None and (path / ".zgroup").exists():
        result = xr.open_zarr(path).load()
        _check_same(result, template, path)
    else:
        result = template.copy(deep=True)
        if path is not None:
            template.to_zarr(path, mode="w", encoding=_encoding(template), consolidated=True, zarr_format=2)
    todo = [(i, j) for i in range(shape[0]) for j in range(shape[1])
            if not bool(result["done"].values[i, j].all())]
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
            done_cells = _run(client, arm, noise, todo, xs, ys, dirs, spd, shape, config, result, path,
                              on_block, done_cells, total_cells)
        finally:
            if own:
                client.close()
                cluster.close()
    if path is not None:
        return xr.open_zarr(path).load()
    return result


def _run(client: Any, arm: Arm, noise: GaussianWhiteNoise, todo: list[tuple[int, int]], xs: np.ndarray,
         ys: np.ndarray, dirs: np.ndarray, spd: np.ndarray, shape: tuple[int, int, int, int],
         config: _Config, result: Any, path: Path | None, on_block: Callable[[int, int], None] | None,
         done_cells: int, total_cells: int) -> int:
    from distributed import as_completed

    arm_f = client.scatter(arm, broadcast=True)
    noise_f = client.scatter(noise, broadcast=True)
    futures = [client.submit(_target_block, arm_f, noise_f, i, j, float(xs[i]), float(ys[j]), dirs, spd,
                             shape, config, pure=False)
               for i, j in todo]
    per_block = shape[2] * shape[3]
    try:
        for fut in as_completed(futures):
            block = fut.result()
            _store_block(result, block, path)
            done_cells += per_block
            fut.release()
            if on_block is not None:
                on_block(done_cells, total_cells)
    finally:
        for fut in futures:
            fut.cancel()
    return done_cells


def _store_block(result: Any, block: dict[str, Any], path: Path | None) -> None:
    i, j = block["i"], block["j"]
    names = [k for k in result.data_vars if k != "done"]
    for name in names:
        result[name].values[i, j] = block[name]
    result["done"].values[i, j] = True
    if path is None:
        return
    region = {"x": slice(i, i + 1), "y": slice(j, j + 1)}
    part = result[names].isel(region).drop_vars(list(DIMS))
    part.to_zarr(path, region=region, consolidated=True, zarr_format=2)
    # done last, so that an interrupted write leaves the target to be redone
    done = result[["done"]].isel(region).drop_vars(list(DIMS))
    done.to_zarr(path, region=region, consolidated=True, zarr_format=2)


def _encoding(ds: Any) -> dict[str, Any]:
    nd, ns = ds.sizes["direction"], ds.sizes["speed"]
    return {name: {"chunks": (1, 1, nd, ns)} for name in ds.data_vars}


def _check_same(stored: Any, template: Any, path: Path) -> None:
    """An existing store must be the same map (coordinates, variables, configuration)."""
    for key in ("noise", "seed", "trials", "planners", "robust_budget"):
        if str(stored.attrs.get(key)) != str(template.attrs.get(key)):
            raise InvalidInputError(f"the store {path} holds another map ({key}: {stored.attrs.get(key)!r}, "
                                    f"asked {template.attrs.get(key)!r}); use a new --out or delete it")
    for dim in DIMS:
        if stored.sizes.get(dim) != template.sizes[dim] or not np.allclose(stored[dim].values,
                                                                           template[dim].values):
            raise InvalidInputError(f"the store {path} holds another map (its {dim} grid differs)")
    if set(stored.data_vars) != set(template.data_vars):
        raise InvalidInputError(f"the store {path} holds another map (its variables differ)")
