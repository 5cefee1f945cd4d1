"""The report's section "real disturbances": its table and its P(success)-versus-duration figure
(:class:`~dynshape.experiments.disturbance_section.DisturbanceSection`)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from dynshape.experiments.disturbance_section import DISTURBANCE_PLANS, WINDOW, DisturbanceSection
from dynshape.report import plots
from dynshape.report._format import budget_text
from dynshape.report.task_tables import pct

__all__ = ["disturbance_figure", "disturbance_lines"]

_LABELS = {
    "shaped": "paper plan (shaped)",
    "hit-config-only": "hit-config-only",
    "task-additive": "task plan for additive noise (1 ms)",
    "task-signal-dependent": "task plan for signal-dependent noise (k = 1.23)",
}


def disturbance_lines(section: DisturbanceSection, *, tolerance_deg: float = 10.0) -> list[str]:
    """The section in Markdown: the readings, then success (simulated / predicted) per plan and reading."""
    names = list(dict.fromkeys(c.plan for c in section.cells))
    labels = [r.label for r in section.readings]
    lines = [
        "## Real disturbances",
        "",
        "The same task (the paper's target and hitting velocity, from the paper plan's start, the duration "
        f"free in [{1e3 * WINDOW[0]:.0f}, {1e3 * WINDOW[1]:.0f}] ms) planned for two noises "
        f"({', '.join(f'`{n}`: {r}' for n, r in DISTURBANCE_PLANS.items())}; {budget_text(section.budget)} "
        "each), and every plan judged under every reading below (docs/guide/noise.md, "
        "docs/guide/model-error.md). A cell is the success (contact and the ball within "
        f"±{tolerance_deg:g}°): simulated by {section.trials} Monte Carlo trials / predicted by "
        "`predict_hit` (a * marks a prediction that flags itself as not valid).",
        "",
        "Readings:",
        "",
    ]
    for r in section.readings:
        lines.append(f"- **{r.label}**: {_describe(r.describe())}")
    lines += ["", "| plan | duration | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
    for name in names:
        cells = [section.cell(name, label) for label in labels]
        if cells[0].reason:
            lines.append(f"| {_LABELS.get(name, name)} | infeasible: {cells[0].reason} |"
                         + " |" * len(labels))
            continue
        row = [f"{pct(c.simulated['success'])} / {pct(c.predicted['p_success'])}"  # type: ignore[arg-type]
               + ("" if c.predicted.get("valid") else " *") for c in cells]
        lines.append(f"| {_LABELS.get(name, name)} | {1e3 * cells[0].duration:.0f} ms | "
                     + " | ".join(row) + " |")
    for name, curve in section.curves.items():
        if curve.size:
            best = curve[int(np.argmax(curve[:, 1]))]
            lines += ["", f"`{name}`: the best predicted success its search found is {pct(best[1])} at "
                          f"{1e3 * best[0]:.0f} ms."]
    return lines


def _describe(d: dict[str, object]) -> str:
    """One line: the noise's parameters and the ensemble's spec (the distributions are in the guide)."""
    def value(v: object) -> str:
        if isinstance(v, list):
            return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    noise = d["noise"]
    text = ", ".join(f"{k} {value(v)}" for k, v in noise.items()  # type: ignore[union-attr]
                     if k not in ("intensity_N2m2s",))
    if "model_error" in d:
        text += f"; model error `{d['model_error']['spec']}`"  # type: ignore[index]
    return text


def disturbance_figure(section: DisturbanceSection) -> Figure:
    """Each task plan's best predicted success against the swing duration (planned for its own noise),
    with every plan's simulated success under that noise marked at its own duration."""
    fig, ax = plots.new_axes(size=(6.5, 5.0))
    colours = ("tab:blue", "tab:red")
    for colour, (name, label) in zip(colours, DISTURBANCE_PLANS.items()):
        curve = section.curves.get(name)
        if curve is not None and curve.size:
            ax.plot(1e3 * curve[:, 0], 100 * curve[:, 1], ".-", color=colour, linewidth=0.8,
                    label=f"best predicted at each duration searched, planned for {label}")
        for cell in section.cells:
            if cell.reading != label or cell.reason:
                continue
            own = cell.plan in DISTURBANCE_PLANS
            ax.plot(1e3 * cell.duration, 100 * cell.simulated["success"], "o" if own else "s", color=colour,
                    markerfacecolor=colour if own else "none")
            ax.annotate(cell.plan, (1e3 * cell.duration, 100 * cell.simulated["success"]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("swing duration [ms]")
    ax.set_ylabel("P(success) [%]")
    ax.set_ylim(0, 100.5)
    ax.set_title("The best duration under each noise (dots: predicted; circles, squares: simulated)",
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.legend(fontsize=7, loc="outside lower center")  # below the axes: the corners hold markers
    return fig
