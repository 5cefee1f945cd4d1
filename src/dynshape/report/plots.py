"""Figures: small functions that draw arrays onto a matplotlib ``Axes`` and return the figure.

This is the only module that imports matplotlib (inside the functions' module, never from the core),
so the library imports fast. It never chooses matplotlib's backend: that is the application's call
(``dynshape reproduce`` picks the non-interactive ``Agg``, as it only writes files). Every function
takes the numbers to draw, an optional ``ax=`` and returns the ``Figure``. Lengths are drawn in
[mm] relative to the figure's own origin where noted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from dynshape import paper

__all__ = [
    "ball_directions",
    "bars",
    "covariance_ellipse",
    "error_cloud",
    "joint_trajectories",
    "loci",
    "new_axes",
    "path_with_directions",
    "save",
    "search_history",
    "sweep",
]

_MM = 1e3


def new_axes(ax: Axes | None = None, *, size: tuple[float, float] = (5.5, 4.5)) -> tuple[Figure, Axes]:
    """``ax``'s figure and ``ax``, or a new figure with one axes."""
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig, ax = plt.subplots(figsize=size, layout="constrained")
    return fig, ax


def save(fig: Figure, path) -> None:
    """Write ``fig`` as PNG at ``path`` (the caller handles atomic replacement) and close it."""
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def _finish(ax: Axes, xlabel: str | None, ylabel: str, title: str, *, grid: str = "major") -> None:
    """Axis labels, a light grid (``'major'``, ``'both'`` or ``'y'``), the legend and the title."""
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if grid == "y":
        ax.grid(alpha=0.3, axis="y")
    else:
        ax.grid(alpha=0.3, which=grid)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)


def covariance_ellipse(ax: Axes, center: ArrayLike, covariance: ArrayLike, *, sigmas: float = 2.0,
                       scale: float = 1.0, **style) -> None:
    """The ``sigmas``-sigma ellipse of a 2 x 2 ``covariance`` around ``center``, both times ``scale``."""
    vals, vecs = np.linalg.eigh(np.asarray(covariance, float))
    th = np.linspace(0.0, 2 * np.pi, 121)
    circle = np.stack([np.cos(th), np.sin(th)])
    pts = (vecs * np.sqrt(np.maximum(vals, 0.0))) @ circle * sigmas
    c = np.asarray(center, float)
    ax.plot(scale * (c[0] + pts[0]), scale * (c[1] + pts[1]), **style)


def path_with_directions(
    path: ArrayLike,
    directions: ArrayLike,
    *,
    every: int = 1,
    length: float = 0.04,
    ax: Axes | None = None,
    label: str = "end-point path",
    direction_label: str = "u_max (axis)",
    marks: Mapping[str, ArrayLike] | None = None,
    arm_poses: Sequence[ArrayLike] | None = None,
    title: str = "",
) -> Figure:
    """A task-space path (K, 2) [m] with an axis segment of ``length`` [m] along each direction (K, 2).

    ``marks`` adds labelled points; ``arm_poses`` draws arm outlines, each (J, 2) joint positions.
    """
    fig, ax = new_axes(ax)
    p = np.asarray(path, float)
    d = np.asarray(directions, float)
    for pose in arm_poses or ():
        pose = np.asarray(pose, float)
        ax.plot(pose[:, 0], pose[:, 1], "-o", color="0.75", lw=1.2, ms=3, zorder=1)
    ax.plot(p[:, 0], p[:, 1], "-", color="C0", lw=2, label=label, zorder=2)
    idx = np.arange(0, len(p), max(1, every))
    for j, k in enumerate(idx):
        seg = np.vstack([p[k] - 0.5 * length * d[k], p[k] + 0.5 * length * d[k]])
        ax.plot(seg[:, 0], seg[:, 1], "-", color="C3", lw=1, label=direction_label if j == 0 else None)
    for j, (name, point) in enumerate((marks or {}).items()):
        point = np.asarray(point, float)
        ax.plot(point[0], point[1], "o*sD^"[j % 5], ms=9, label=name, zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, "x [m]", "y [m]", title)
    return fig


def error_cloud(
    errors: ArrayLike,
    u_max: ArrayLike,
    *,
    principal_axis: ArrayLike | None = None,
    predicted: tuple[ArrayLike, ArrayLike] | None = None,
    ax: Axes | None = None,
    title: str = "",
) -> Figure:
    """Position errors (B, 2) [m] around the nominal point, drawn in [mm], with the u_max line.

    ``predicted = (mean (2,) [m], covariance (2, 2) [m^2])`` adds the predicted 2-sigma ellipse.
    """
    fig, ax = new_axes(ax, size=(4.5, 4.5))
    e = np.asarray(errors, float) * _MM
    u = np.asarray(u_max, float)
    ax.plot(e[:, 0], e[:, 1], "x", color="C0", ms=4, alpha=0.6, label=f"error, {len(e)} trials")
    reach = max(float(np.abs(e).max()) * 1.2, 1e-3)
    if predicted is not None:
        mean, cov = (np.asarray(a, float) for a in predicted)
        reach = max(reach, 1.1 * _MM * float(np.max(np.abs(mean) + 2 * np.sqrt(np.diag(cov)))))
        covariance_ellipse(ax, mean, cov, scale=_MM, color="C1", lw=1.8, label="predicted 2σ ellipse")
    ax.plot([-reach * u[0], reach * u[0]], [-reach * u[1], reach * u[1]], "-", color="C3", label="u_max")
    if principal_axis is not None:
        a = np.asarray(principal_axis, float)
        ax.plot([-reach * a[0], reach * a[0]], [-reach * a[1], reach * a[1]], "--", color="k", lw=1,
                label="error principal axis")
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    _finish(ax, "x error [mm]", "y error [mm]", title)
    return fig


def search_history(
    deviation_deg: ArrayLike, *, restarts: ArrayLike | None = None, ax: Axes | None = None, title: str = "",
    eps_deg: float = paper.EPS_DEG,
) -> Figure:
    """Phase-1 search: deviation angle [deg] per iteration (log scale), restarts marked, and the
    stopping angle ``eps_deg`` (the paper's by default)."""
    fig, ax = new_axes(ax, size=(5.5, 3.8))
    q = np.abs(np.asarray(deviation_deg, float))
    ax.semilogy(np.arange(len(q)), np.maximum(q, 1e-6), "-", color="C0", label="deviation |q|")
    if restarts is not None and len(restarts):
        r = np.asarray(restarts, int)
        ax.semilogy(r, np.maximum(q[r], 1e-6), "v", color="C1", label="random restart")
    ax.axhline(eps_deg, color="C3", ls="--", lw=1, label=f"ε = {eps_deg:g}°")
    _finish(ax, "iteration", "angle between u_max and u_t [deg]", title, grid="both")
    return fig


def joint_trajectories(
    t: ArrayLike,
    q: ArrayLike,
    *,
    via_t: ArrayLike | None = None,
    via_q: ArrayLike | None = None,
    joint_names: Sequence[str] = (),
    t_hit: float | None = None,
    ax: Axes | None = None,
    title: str = "",
) -> Figure:
    """Joint angles (K, n) [rad] drawn in [deg] against time (K,) [s], with via points."""
    fig, ax = new_axes(ax, size=(6.0, 4.0))
    qa = np.rad2deg(np.asarray(q, float))
    for j in range(qa.shape[1]):
        name = joint_names[j] if j < len(joint_names) else f"joint {j + 1}"
        ax.plot(t, qa[:, j], color=f"C{j}", label=name)
        if via_t is not None and via_q is not None:
            ax.plot(via_t, np.rad2deg(np.asarray(via_q))[:, j], "o", color=f"C{j}", ms=5,
                    label="via configurations" if j == 0 else None)
    if t_hit is not None:
        ax.axvline(t_hit, color="k", ls=":", lw=1, label="hit")
    _finish(ax, "time [s]", "joint angle [deg]", title)
    return fig


def loci(
    positions: ArrayLike,
    hit: ArrayLike,
    nominal: ArrayLike,
    target: ArrayLike,
    *,
    ball_radius: float,
    band: tuple[ArrayLike, ArrayLike] | None = None,
    band_label: str = "predicted ±2σ across",
    ax: Axes | None = None,
    window: float | None = None,
    title: str = "",
) -> Figure:
    """End-point loci (B, K, 2) [m] of noisy trials, hits and misses told apart, the nominal path.

    ``band = (path (K, 2) [m], half width (K,) [m])`` shades a band of that half width across the
    path (along its normal), e.g. the predicted ±2σ; NaN widths are left out.
    """
    fig, ax = new_axes(ax, size=(5.0, 4.6))
    pos = np.asarray(positions, float)
    h = np.asarray(hit, bool)
    if band is not None:
        path, half = np.asarray(band[0], float), np.asarray(band[1], float)
        tangent = np.gradient(path, axis=0)
        norm = np.linalg.norm(tangent, axis=1)
        ok = np.isfinite(half) & (norm > 0)
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / np.where(norm > 0, norm, 1.0)[:, None]
        lo, hi = path - half[:, None] * normal, path + half[:, None] * normal
        poly = np.vstack([hi[ok], lo[ok][::-1]])
        ax.fill(poly[:, 0], poly[:, 1], color="C0", alpha=0.18, lw=0, zorder=0, label=band_label)
        for edge in (lo, hi):
            ax.plot(edge[ok, 0], edge[ok, 1], "--", color="C0", lw=1.0, zorder=3)
    for b in range(len(pos)):
        ax.plot(pos[b, :, 0], pos[b, :, 1], "-", lw=0.6, alpha=0.5, color="C2" if h[b] else "C3")
    nom = np.asarray(nominal, float)
    ax.plot(nom[:, 0], nom[:, 1], "-", color="k", lw=1.6, label="nominal path")
    ax.plot([], [], "-", color="C2", label=f"hit ({int(h.sum())})")
    ax.plot([], [], "-", color="C3", label=f"miss ({int((~h).sum())})")
    tg = np.asarray(target, float)
    ax.add_patch(plt.Circle(tg, ball_radius, color="orange", alpha=0.8, label="ball"))
    if window is not None:
        ax.set_xlim(tg[0] - window, tg[0] + window)
        ax.set_ylim(tg[1] - window, tg[1] + window)
    ax.set_aspect("equal", adjustable="box" if window is not None else "datalim")
    _finish(ax, "x [m]", "y [m]", title)
    return fig


def ball_directions(
    angles_deg: ArrayLike, *, target_direction: ArrayLike, ax: Axes | None = None, title: str = "",
    length: float = 0.1,
) -> Figure:
    """Ball outgoing directions as rays of ``length`` [m] from the ball, ±10° band shaded."""
    fig, ax = new_axes(ax, size=(5.0, 4.0))
    u = np.asarray(target_direction, float)
    base = np.arctan2(u[1], u[0])
    a = np.deg2rad(np.asarray(angles_deg, float)) + base
    a = a[np.isfinite(a)]
    for th in a:
        ax.plot([0, length * np.cos(th)], [0, length * np.sin(th)], "-", color="C0", lw=0.8, alpha=0.6)
    band = np.linspace(base - np.deg2rad(10), base + np.deg2rad(10), 30)
    ax.fill(np.r_[0, length * np.cos(band)], np.r_[0, length * np.sin(band)], color="C2", alpha=0.15,
            label="±10° of the desired direction")
    ax.plot([0, length * np.cos(base)], [0, length * np.sin(base)], "--", color="k", label="desired")
    ax.plot([], [], "-", color="C0", label=f"ball, {len(a)} hits")
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, "x from the ball [m]", "y from the ball [m]", title)
    return fig


def sweep(
    x: ArrayLike,
    curves: Mapping[str, ArrayLike],
    *,
    marks: Mapping[str, float] | None = None,
    points: Mapping[str, tuple[float, Mapping[str, float]]] | None = None,
    predicted: Mapping[str, ArrayLike] | None = None,
    xlabel: str,
    ylabel: str = "hit rate [%]",
    ax: Axes | None = None,
    title: str = "",
    logx: bool = True,
) -> Figure:
    """Curves (one per name) against ``x``; vertical lines at ``marks``.

    ``points`` adds single labelled results: ``{label: (x, {curve name: y})}``, drawn in each
    curve's colour with one marker shape per label. ``predicted`` adds a dashed curve per name in
    that curve's colour.
    """
    own = ax is None
    fig, ax = new_axes(ax, size=(6.5, 4.2))
    colours = {}
    for j, (name, y) in enumerate(curves.items()):
        ax.plot(x, y, "-o", color=f"C{j}", ms=4, label=f"{name} (simulated)" if predicted else name)
        colours[name] = f"C{j}"
    for name, y in (predicted or {}).items():
        ax.plot(x, y, "--", color=colours.get(name, "k"), lw=1.5, label=f"{name} (predicted)")
    for j, (label, (px, values)) in enumerate((points or {}).items()):
        shape = "s^Dv"[j % 4]
        for name, py in values.items():
            ax.plot(px, py, shape, color=colours.get(name, "k"), ms=8, mfc="none", mew=1.5)
        ax.plot([], [], shape, color="k", mfc="none", label=label)
    for j, (name, value) in enumerate((marks or {}).items()):
        ax.axvline(value, color="0.4", ls=[":", "--", "-."][j % 3], lw=1, label=name)
    if logx:
        ax.set_xscale("log")
    _finish(ax, xlabel, ylabel, title, grid="both")
    if own and len(ax.get_legend_handles_labels()[1]) > 8:  # a long legend: beside the axes, off the curves
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
        fig.set_size_inches(9.0, 4.2)
    return fig


def bars(
    groups: Sequence[str], series: Mapping[str, ArrayLike], *, ylabel: str, ax: Axes | None = None,
    title: str = "",
) -> Figure:
    """Grouped bars: one group per entry of ``groups``, one bar per series."""
    fig, ax = new_axes(ax, size=(6.0, 4.0))
    width = 0.8 / max(1, len(series))
    x = np.arange(len(groups))
    for j, (name, values) in enumerate(series.items()):
        vals = np.asarray(values, float)
        rects = ax.bar(x + (j - (len(series) - 1) / 2) * width, vals, width, label=name, color=f"C{j}")
        ax.bar_label(rects, fmt="%.0f", fontsize=7)
    ax.set_xticks(x, groups)
    _finish(ax, None, ylabel, title, grid="y")
    return fig
