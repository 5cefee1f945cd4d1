"""The report's section "the paper's task, held": its table and its P(success)-versus-duration figure
(:class:`~dynshape.experiments.task_section.TaskSection`)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from dynshape.experiments.task_section import TASK_CASES, TaskSection
from dynshape.report import plots
from dynshape.report._format import budget_text

__all__ = ["pct", "task_lines", "task_success_figure"]

_LABELS = {
    "shaped": "paper plan (shaped)",
    "hit-config-only": "hit-config-only",
    "robust": "quintic robust (`optimise_hit`)",
    "task-held": "task planner: start and duration held",
    "task-duration-free": "task planner: start held, duration free",
    "task-unconstrained": "task planner: nothing held",
}


def pct(x: float | None) -> str:
    """A rate in percent with two decimals (the section's bars are 99.9 %), or a dash."""
    return "—" if x is None or not np.isfinite(x) else f"{100 * x:.2f} %"


def task_lines(section: TaskSection, *, tolerance_deg: float = 10.0) -> list[str]:
    """The section in Markdown: what is held, then one table per reading."""
    lines = [
        "## The paper's task, held (the task planner)",
        "",
        "The paper's planner picks its own start and duration. The task planner (`plan_task`, "
        "docs/design.md §8) plans the same target and hitting velocity from the paper plan's start in "
        "its duration (`task-held`), from that start with the duration free in [0.1 s, the paper's] "
        "(`task-duration-free`), and with nothing held but a run-up of at least 0.10 m "
        f"(`task-unconstrained`), each planned for the reading it is judged under, in "
        f"{budget_text(section.budget)}. Success = contact and the ball within ±{tolerance_deg:g}° of "
        f"the hitting direction. Simulated: {section.trials} trials (the same draws for every row of a "
        "reading); predicted: `predict_hit` (its verdict beside it); MuJoCo: the share of trials whose "
        "contact verdict matches the fast evaluator's.",
    ]
    for reading in section.readings:
        lines += ["", f"### {reading}", "",
                  "| trajectory | duration | run-up | contact | success | predicted contact | "
                  "predicted success | prediction | MuJoCo agrees |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for row in section.rows:
            if row.reading != reading:
                continue
            label = _LABELS.get(row.name, row.name)
            if row.reason:
                lines.append(f"| {label} | infeasible: {row.reason} | | | | | | | |")
                continue
            sim, pred = row.simulated, row.predicted
            agree = "–" if row.mujoco_agreement is None else (
                f"{pct(row.mujoco_agreement)} of {row.mujoco_trials}")
            p_success = pred.get("p_success")
            lines.append(
                f"| {label} | {1e3 * row.duration:.0f} ms | {1e3 * row.run_up:.0f} mm | "
                f"{pct(sim['contact'])} | {pct(sim['success'])} | {pct(pred['p_contact'])} | "  # type: ignore[arg-type]
                f"{pct(p_success)} | {'valid' if pred['valid'] else 'flagged'} | {agree} |")  # type: ignore[arg-type]
    return lines


def task_success_figure(section: TaskSection) -> Figure:
    """The best predicted success the duration-free search found at each duration, per reading, with
    each trajectory's simulated success at its own duration marked."""
    fig, ax = plots.new_axes(size=(6.5, 4.5))
    colours = ("tab:blue", "tab:red", "tab:green")
    for colour, reading in zip(colours, section.readings):
        curve = section.curves.get(reading)
        if curve is not None and curve.size:
            ax.plot(1e3 * curve[:, 0], 100 * curve[:, 1], "-", color=colour,
                    label=f"best predicted success found, {reading}")
        for row in section.rows:
            if row.reading != reading or row.reason:
                continue
            marker = {"shaped": "s", "hit-config-only": "D", "robust": "^"}.get(
                row.name, "o" if row.name in TASK_CASES else "x")
            ax.plot(1e3 * row.duration, 100 * row.simulated["success"], marker, color=colour,
                    markerfacecolor="none" if row.name not in TASK_CASES else colour)
            ax.annotate(row.name, (1e3 * row.duration, 100 * row.simulated["success"]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("swing duration [ms]")
    ax.set_ylabel("P(success) [%]")
    ax.set_ylim(max(0.0, float(np.nanmin([100 * r.simulated.get("success", 1.0) for r in section.rows
                                          if not r.reason] + [100.0])) - 5), 100.5)
    ax.set_title("Success against duration (line: prediction; markers: simulated)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    return fig
