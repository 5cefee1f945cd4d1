"""The hittability map's Zarr store (:func:`~dynshape.experiments.maps.hittability_map`): what defines a
map (its ``definition`` attribute: the arm by its effective URDF's hash, the noise, every field of the
configuration, the grids, the version), each finished target's digest, writing a target into its
region, and opening an existing store only when it is the same map, whole and undamaged
(docs/guide/errors.md; issue 26).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dynshape.errors import InvalidInputError
from dynshape.model import Arm

__all__ = ["STORE_FORMAT", "definition", "digest", "encoding", "open_store", "plain", "store_block",
           "task_attr"]

#: The format of a store's ``definition`` attribute (a store without one, or another, is not resumed).
STORE_FORMAT = 1


def plain(value: Any) -> Any:
    """``value`` as JSON-able plain data: a model's ``describe()`` or ``summary()`` where it has one
    (a noise model, a model error, a task), numbers and text as they are."""
    for method in ("describe", "summary"):
        if callable(getattr(value, method, None)):
            return plain(getattr(value, method)())
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def definition(arm: Arm, noise: Any, config: Any, grids: tuple[np.ndarray, ...], directions: np.ndarray,
                speeds: np.ndarray, version: str) -> dict[str, Any]:
    """Everything that defines a map's cells (docs/design.md §7 "Maps"; issue 26): a resume must
    agree on each. The arm by the hash of its effective URDF (locks and rewriting included), its
    tip, task axes, gravity, locks and joint dynamics; the noise by its ``describe()``; every field
    of the configuration (trials, planners, seed, budget, task, and whatever a later option adds to
    it, such as a model error), the grids, and the dynshape version."""
    import dataclasses
    import hashlib

    out: dict[str, Any] = {
        "format": STORE_FORMAT,
        "urdf_sha256": hashlib.sha256(arm.urdf_text.encode("utf-8")).hexdigest(),
        "tip": arm.tip_frame, "task_axes": list(arm.task_axes),
        "gravity": [float(g) for g in arm.gravity], "locks": {k: float(v) for k, v in arm.locked.items()},
        "joint_dynamics": arm.joint_dynamics, "joints": list(arm.joint_names),
        "noise": plain(noise), "version": version,
        "grids": [[float(v) for v in g] for g in grids], "directions": [float(v) for v in directions],
        "speeds": [float(v) for v in speeds],
    }
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if f.name == "task":
            value = json.loads(task_attr(value))
        out[f.name] = plain(value)
    return out


def digest(block: dict[str, Any], names: Sequence[str]) -> str:
    """The sha256 of one target's values (``names``' arrays, NaN written the same everywhere)."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(names):
        arr = np.asarray(block[name])
        if arr.dtype.kind in "biuf":
            h.update(np.ascontiguousarray(np.nan_to_num(arr.astype(np.float64), nan=-1e300)).tobytes())
        else:  # the reasons: variable-length strings, however the store hands them back
            h.update("\x00".join(str(v) for v in arr.ravel()).encode("utf-8"))
        h.update(b"|")
    return h.hexdigest()


def task_attr(task: Any) -> str:
    """The map's ``task`` attribute: the task template's summary without its target and velocity
    (JSON), ``"null"`` without a task."""
    if task is None:
        return "null"
    summary = {k: v for k, v in task.summary().items() if k not in ("target_m", "velocity_m_s")}
    return json.dumps(summary, sort_keys=True)




def store_block(result: Any, block: dict[str, Any], path: Path | None) -> None:
    index = block["index"]
    names = [k for k in result.data_vars if k not in ("done", "digest")]
    for name in names:
        result[name].values[index] = block[name]
    result["digest"].values[index] = digest(block, names)
    names.append("digest")
    result["done"].values[index] = True
    if path is None:
        return
    dims = list(result["done"].dims)
    region = {axis: slice(i, i + 1) for axis, i in zip(dims, index, strict=False)}
    part = result[names].isel(region).drop_vars(dims)
    part.to_zarr(path, region=region, consolidated=True, zarr_format=2)
    # done last, so that an interrupted write leaves the target to be redone
    done = result[["done"]].isel(region).drop_vars(dims)
    done.to_zarr(path, region=region, consolidated=True, zarr_format=2)


def encoding(ds: Any) -> dict[str, Any]:
    nd, ns = ds.sizes["direction"], ds.sizes["speed"]
    targets = (1,) * (len(ds["done"].dims) - 2)
    return {name: {"chunks": targets if name == "digest" else (*targets, nd, ns)} for name in ds.data_vars}


def open_store(path: Path, template: Any) -> Any:
    """The map in the existing store ``path``, checked to be the one ``template`` describes, whole
    and undamaged; else one :class:`InvalidInputError` naming what differs or what is wrong."""
    import xarray as xr

    fresh = "use a new --out, or delete the store to start again"
    try:
        with warnings.catch_warnings():  # xarray's advice on consolidating a store that is not ours
            warnings.simplefilter("ignore")
            stored = xr.open_zarr(path)
    except Exception as exc:  # a damaged or foreign store: zarr, JSON, blosc errors of every kind
        raise InvalidInputError(f"the store {path} cannot be read as a map ({type(exc).__name__}: "
                                f"{_first_line(exc)}); {fresh}") from None
    raw = stored.attrs.get("definition")
    if raw is None:
        raise InvalidInputError(f"the store {path} records no map definition (a store of another program, or "
                                f"of a dynshape before stores recorded theirs); {fresh}")
    try:
        had = json.loads(str(raw))
        assert isinstance(had, dict)
    except (ValueError, AssertionError):
        raise InvalidInputError(f"the store {path} holds a damaged map definition; {fresh}") from None
    want = json.loads(template.attrs["definition"])
    for key in want:
        if had.get(key) != want[key]:
            shown = {"urdf_sha256": "effective URDF (sha256)"}.get(key, key)
            raise InvalidInputError(f"the store {path} holds another map: its {shown} is "
                                    f"{_short(had.get(key))}, asked {_short(want[key])}; {fresh}")
    _check_same(stored, template, path)
    try:
        result = stored.load()
    except Exception as exc:  # a chunk that is damaged (blosc, zlib) or of the wrong size
        raise InvalidInputError(f"the store {path} has damaged data ({type(exc).__name__}: "
                                f"{_first_line(exc)}); {fresh}") from None
    names = [k for k in template.data_vars if k not in ("done", "digest")]
    done = result["done"].values
    for index in np.ndindex(*done.shape[:-2]):
        if not done[index].any():
            continue
        block = {name: result[name].values[index] for name in names}
        if not done[index].all() or str(result["digest"].values[index]) != digest(block, names):
            where = ", ".join(f"{d} = {float(result[d].values[i]):g}"
                              for d, i in zip(result["done"].dims, index))
            raise InvalidInputError(f"the store {path} has missing or damaged data at the target {where} "
                                    f"(marked done, but its values are not those written); {fresh}")
    return result


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    return line if len(line) <= 160 else line[:157] + "..."


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _check_same(stored: Any, template: Any, path: Path) -> None:
    """An existing store must be the same map (coordinates, variables, configuration)."""
    for key in ("noise", "seed", "trials", "planners", "robust_budget", "task", "model_error", "controller"):
        if str(stored.attrs.get(key)) != str(template.attrs.get(key)):
            raise InvalidInputError(f"the store {path} holds another map ({key}: {stored.attrs.get(key)!r}, "
                                    f"asked {template.attrs.get(key)!r}); use a new --out or delete it")
    if stored["done"].dims != template["done"].dims:
        raise InvalidInputError(f"the store {path} holds another map (dimensions {stored['done'].dims}, "
                                f"asked {template['done'].dims})")
    for dim in template["done"].dims:
        if stored.sizes.get(dim) != template.sizes[dim] or not np.allclose(stored[dim].values,
                                                                           template[dim].values):
            raise InvalidInputError(f"the store {path} holds another map (its {dim} grid differs)")
    if set(stored.data_vars) != set(template.data_vars):
        raise InvalidInputError(f"the store {path} holds another map (its variables differ)")
