"""Figures of a hittability map (:func:`dynshape.experiments.maps.hittability_map`).

One column per (direction, speed); one row per planner with its simulated P(hit) over the targets,
and, with two planners, a last row of the difference (second − first, e.g. robust − paper). A
spatial map (x, y, z) repeats these rows once per z slice, so each panel is an x-y slice.
Infeasible cells are grey and hatched (in the difference row: where either planner is infeasible);
cells not yet computed are white.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_map"]


def _cells(ax: Any, xs: np.ndarray, ys: np.ndarray, values: np.ndarray, feasible: np.ndarray,
           done: np.ndarray, **style: Any) -> Any:
    """``values`` (nx, ny) as a pcolormesh over the target grid; infeasible cells hatched grey."""
    def edges(v: np.ndarray) -> np.ndarray:
        if v.size == 1:
            return np.array([v[0] - 0.05, v[0] + 0.05])
        mid = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])

    ex, ey = edges(xs), edges(ys)
    shown = np.where(feasible & done, values, np.nan)
    mesh = ax.pcolormesh(ex, ey, shown.T, shading="flat", **style)
    for i in range(len(xs)):
        for j in range(len(ys)):
            if done[i, j] and not feasible[i, j]:
                ax.add_patch(_rect(ex[i], ey[j], ex[i + 1] - ex[i], ey[j + 1] - ey[j]))
    ax.set_aspect("equal")
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    return mesh


def _rect(x: float, y: float, w: float, h: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, facecolor="0.82", edgecolor="0.55", hatch="///", linewidth=0.0)


def plot_map(ds: Any, path: str | Path, *, quantity: str = "simulated") -> Path:
    """Draw ``ds``'s ``quantity`` (``'simulated'`` or ``'predicted'``) P(hit) heat maps to ``path``.

    A spatial map (dimension ``z``) is drawn as one band of rows per z slice, top to bottom.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planners = [p for p in str(ds.attrs.get("planners", "paper,robust")).split(",") if p]
    spatial = "z" in ds.dims
    zs = ds["z"].values if spatial else [None]
    columns = [(a, b) for a in range(ds.sizes["direction"]) for b in range(ds.sizes["speed"])]
    band = len(planners) + (1 if len(planners) == 2 else 0)
    rows = band * len(zs)
    fig, axes = plt.subplots(rows, len(columns), figsize=(2.9 * len(columns) + 1.2, 2.7 * rows),
                             squeeze=False, constrained_layout=True)
    lim = 0.1
    if len(planners) == 2:
        both = ds[f"{planners[0]}_feasible"].values & ds[f"{planners[1]}_feasible"].values & ds["done"].values
        delta_all = ds[f"{planners[1]}_{quantity}"].values - ds[f"{planners[0]}_{quantity}"].values
        if both.any():
            lim = max(lim, float(np.ceil(np.nanmax(np.abs(delta_all[both])) * 10) / 10))
    prob_mesh = diff_mesh = None
    for k, z in enumerate(zs):
        part = ds.isel(z=k) if spatial else ds
        meshes = _band(part, axes[k * band:(k + 1) * band], planners, columns, quantity, lim,
                       "" if z is None else f"z = {z:g} m: ")
        prob_mesh, diff_mesh = meshes[0] or prob_mesh, meshes[1] or diff_mesh
    for r in range(rows):
        for c in range(len(columns)):
            axes[r, c].tick_params(labelsize=7)
            if r == rows - 1:
                axes[r, c].set_xlabel("x [m]", fontsize=8)
            if c == 0:
                axes[r, c].set_ylabel("y [m]", fontsize=8)
    if spatial:  # the bands interleave probability and difference rows: one bar right, one below
        if prob_mesh is not None:
            fig.colorbar(prob_mesh, ax=axes.ravel().tolist(), shrink=0.5, fraction=0.05,
                         label=f"{quantity} P(hit)")
        if diff_mesh is not None:
            fig.colorbar(diff_mesh, ax=axes.ravel().tolist(), location="bottom", shrink=0.6, aspect=40,
                         fraction=0.015, pad=0.01, label=f"ΔP(hit) ({planners[1]} − {planners[0]} rows)")
    else:
        if prob_mesh is not None:
            fig.colorbar(prob_mesh, ax=axes[: len(planners), :].ravel().tolist(), shrink=0.8,
                         label=f"{quantity} P(hit)")
        if diff_mesh is not None:
            fig.colorbar(diff_mesh, ax=axes[-1, :].ravel().tolist(), shrink=0.8, label="ΔP(hit)")
    direction = ("; direction: azimuth in x-y, velocity horizontal" if spatial else "")
    fig.suptitle(f"hittability map ({quantity}, {ds.attrs.get('trials')} trials/cell; grey hatched: "
                 f"infeasible{direction})", fontsize=9)
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight" if spatial else None)
    plt.close(fig)
    return out


def _band(ds: Any, axes: np.ndarray, planners: list[str], columns: list[tuple[int, int]], quantity: str,
          lim: float, prefix: str) -> tuple[Any, Any]:
    """One row per planner (and the difference) of an x-y map ``ds`` on ``axes`` (rows, columns)."""
    xs, ys = ds["x"].values, ds["y"].values
    done = ds["done"].values
    prob_mesh = diff_mesh = None
    for c, (a, b) in enumerate(columns):
        d, v = float(ds["direction"].values[a]), float(ds["speed"].values[b])
        for r, p in enumerate(planners):
            ax = axes[r, c]
            feas = ds[f"{p}_feasible"].values[:, :, a, b]
            vals = ds[f"{p}_{quantity}"].values[:, :, a, b]
            prob_mesh = _cells(ax, xs, ys, vals, feas, done[:, :, a, b], cmap="viridis", vmin=0.0, vmax=1.0)
            n_ok = int((feas & done[:, :, a, b]).sum())
            mean = f"mean {100 * np.nanmean(np.where(feas, vals, np.nan)):.0f} %" if n_ok else "none"
            ax.set_title(f"{prefix}{p}: {d:g}°, {v:g} m/s\n{n_ok} feasible, {mean}", fontsize=8)
            ax.arrow(0.0, 0.0, 0.08 * np.cos(np.deg2rad(d)), 0.08 * np.sin(np.deg2rad(d)), width=0.006,
                     color="red", length_includes_head=True, clip_on=True)
        if len(planners) == 2:
            ax = axes[-1, c]
            f0 = ds[f"{planners[0]}_feasible"].values[:, :, a, b]
            f1 = ds[f"{planners[1]}_feasible"].values[:, :, a, b]
            delta = (ds[f"{planners[1]}_{quantity}"].values[:, :, a, b]
                     - ds[f"{planners[0]}_{quantity}"].values[:, :, a, b])
            diff_mesh = _cells(ax, xs, ys, delta, f0 & f1, done[:, :, a, b], cmap="RdBu", vmin=-lim, vmax=lim)
            ax.set_title(f"{prefix}{planners[1]} − {planners[0]}: {d:g}°, {v:g} m/s", fontsize=8)
    return prob_mesh, diff_mesh
