"""The report's section "closed loop": success against the feedback's gain scale, its table and its figure
(:class:`~dynshape.experiments.gain_section.GainSection`)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from dynshape.experiments.gain_section import ADVANTAGE_PP, TARGET, GainSection
from dynshape.report.task_tables import pct

__all__ = ["gain_figure", "gain_lines"]

_LABELS = {"shaped": "paper plan (shaped)", "baseline": "baseline", "hit-config-only": "hit-config-only",
           "robust": "hit-probability plan (open-loop robust)"}
_READINGS = {"configured": "the configured noise", "sigma2_16_at_1ms": "σ² = 16 held 1 ms"}


def _scale(s: float | None) -> str:
    return "not reached" if s is None else f"{s:.3g}"


def gain_lines(section: GainSection, *, tolerance_deg: float = 10.0) -> list[str]:
    """The section in Markdown: per reading a table of success (simulated / predicted) by plan and gain
    scale, then the scales at which each plan reaches 99 % and at which shaping's advantage vanishes."""
    fmt = lambda a: "(" + ", ".join(f"{v:g}" for v in a) + ")"  # noqa: E731
    lines = [
        "## Closed loop: does shaping still matter under feedback?",
        "",
        f"Each plan's feedforward (its held torque) with joint PD on top, Kp = s {fmt(section.kp)} N m/rad, "
        f"Kd = s {fmt(section.kd)} N m s/rad (the arm's stiff gain set), no delay, exact measurements, "
        "1 ms zero-order hold, the feedback acting up to the nominal hit (docs/guide/closed-loop.md). A "
        f"cell is the success (contact and the ball within ±{tolerance_deg:g}°): simulated by "
        f"{section.trials} Monte Carlo trials / predicted by `predict_hit` with the controller (a * marks a "
        "prediction that flags itself as not valid).",
    ]
    for reading in section.readings:
        head = "| plan | " + " | ".join(f"s = {s:g}" for s in section.scales) + " |"
        lines += ["", f"### Under {_READINGS.get(reading.label, reading.label)}", "", head,
                  "|---|" + "---|" * len(section.scales)]
        for name in section.plans:
            row = []
            for s in section.scales:
                c = section.cell(name, reading.label, s)
                pred = c.predicted["p_success"]
                row.append(f"{pct(c.simulated['success'])} / {pct(pred)}"  # type: ignore[arg-type]
                           + ("" if c.predicted.get("valid") else " *"))
            lines.append(f"| {_LABELS.get(name, name)} | " + " | ".join(row) + " |")
        lines += ["", f"Lowest gain scale reaching {pct(TARGET)} success (simulated on the grid; predicted "
                      "by the gain search, `dynshape.planning.gain_search`):", ""]
        for name in section.plans:
            found = reading.searched[name]
            lines.append(f"- {_LABELS.get(name, name)}: grid {_scale(reading.at_target[name])}, "
                         f"predicted {_scale(found.scale)} ({pct(found.success)} predicted there)")
        below = reading.advantage_below
        where = "" if below is None else " (interpolated in log s on the grid)"
        lines += ["", f"Shaping's advantage over the baseline falls below {ADVANTAGE_PP:g} pp at gain scale "
                      f"**{_scale(below)}**{where}."]
    return lines


def gain_figure(section: GainSection) -> Figure:
    """Success against the gain scale, one panel per reading: simulated (lines), predicted (open markers);
    the scale 0 drawn a decade under the grid's smallest non-zero scale."""
    fig, axes = plt.subplots(1, len(section.readings), figsize=(9.0, 4.4), layout="constrained",
                             squeeze=False)
    axes = axes[0]
    positive = [s for s in section.scales if s > 0]
    zero_at = min(positive) / 10.0 if positive else 1e-4
    xs = np.array([s if s > 0 else zero_at for s in section.scales])
    colours = dict(zip(section.plans, ("tab:green", "tab:red", "tab:orange", "tab:blue", "tab:purple")))
    for ax, reading in zip(axes, section.readings):
        for name in section.plans:
            cells = [section.cell(name, reading.label, s) for s in section.scales]
            sim = [100 * c.simulated["success"] for c in cells]
            pred = [100 * float(c.predicted["p_success"]) for c in cells]  # type: ignore[arg-type]
            ax.plot(xs, sim, "-o", color=colours[name], label=_LABELS.get(name, name), markersize=4)
            ax.plot(xs, pred, "s", color=colours[name], markerfacecolor="none", markersize=6)
        ax.axhline(100 * TARGET, color="0.5", linewidth=0.7, linestyle=":")
        if reading.advantage_below is not None:
            ax.axvline(max(reading.advantage_below, zero_at), color="0.3", linewidth=0.8, linestyle="--")
        ax.set_xscale("log")
        ax.set_xticks(xs, [f"{s:g}" for s in section.scales])
        ax.set_xlabel("gain scale s (x the stiff set)")
        ax.set_ylim(0, 101)
        ax.set_title(_READINGS.get(reading.label, reading.label), fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("P(success) [%]")
    fig.suptitle("Success under joint PD (lines: simulated; squares: predicted; dashed: shaping's advantage "
                 f"< {ADVANTAGE_PP:g} pp)", fontsize=9)
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="outside lower center", ncols=2)
    return fig
