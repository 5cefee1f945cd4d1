"""The figure of ``dynshape trace --plot``: a traced path and the three redundancy resolutions.

Left: the path (task plane, the first two task coordinates) with the arm drawn at a few instants of
the chosen trace, u_max at those instants and the predicted 2-sigma error ellipses. Right, against
path length: the angle between u_max and the tangent, and the predicted cross-track spread, for each
method traced. Written atomically as PNG.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from dynshape.fileio import atomic_write
from dynshape.model import Arm
from dynshape.report.plots import covariance_ellipse

__all__ = ["plot_traces"]

_MM = 1e3
_COLOURS = {"shaped": "tab:blue", "min-norm": "tab:red", "manipulability": "tab:green"}


def plot_traces(arm: Arm, traces: Mapping[str, Any], path: str | Path, *, poses: int = 7) -> Path:
    """Draw ``traces`` (method -> :class:`~dynshape.planning.trace.PathTrace`, the first one the chosen
    trace) and write the PNG at ``path``; returns the path."""
    first = next(iter(traces.values()))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    ax = axes[0]
    ax.plot(_MM * first.p[:, 0], _MM * first.p[:, 1], "k-", lw=2, label="path")
    k = first.nominal.t.size
    picks = np.linspace(0, k - 1, poses).round().astype(int)
    span = np.ptp(first.p[:, :2], axis=0).max()
    for i in picks:
        pts = arm.joint_positions(first.nominal.q[i])
        ax.plot(_MM * pts[:, 0], _MM * pts[:, 1], "o-", color="0.6", lw=1.2, ms=3)
        u = first.u_max[i, :2] * 0.15 * span
        c = first.p[i, :2]
        ax.plot(_MM * np.array([c[0] - u[0], c[0] + u[0]]), _MM * np.array([c[1] - u[1], c[1] + u[1]]),
                color=_COLOURS.get(first.method, "tab:blue"), lw=2)
        cov = first.predicted_covariance[i, :2, :2]
        if np.all(np.isfinite(cov)):
            covariance_ellipse(ax, c, cov, scale=_MM, color="tab:orange", lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"{first.method}: arm, u_max (bars), 2-sigma predicted error")
    ax.grid(alpha=0.3)
    for name, tr in traces.items():
        colour = _COLOURS.get(name, None)
        axes[1].plot(_MM * tr.arc_length, np.rad2deg(tr.alignment), color=colour, label=name)
        axes[2].plot(_MM * tr.arc_length, _MM * tr.predicted_across, color=colour, label=name)
    axes[1].set_ylabel("u_max vs tangent [deg]")
    axes[2].set_ylabel("predicted cross-track std [mm]")
    for a in axes[1:]:
        a.set_xlabel("path length [mm]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()

    def write(fh) -> None:
        fig.savefig(fh, dpi=110, format="png")

    try:
        return atomic_write(path, write)
    finally:
        plt.close(fig)
