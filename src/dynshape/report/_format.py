"""The report's number formats (percent, degrees, millimetres, a compact float, a diagonal), the
JSON cleaning of ``summary.json`` and the animation's caption, shared by the study's and the arm's
reports. Private to :mod:`dynshape.report`.
"""

from __future__ import annotations

import numpy as np

from dynshape.experiments.frames import SwingFrames

__all__ = ["animation_caption", "deg", "diag", "fmt_deg", "g", "jsonable", "mm", "pct"]


def jsonable(value: object) -> object:
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    return value


def pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.0f} %"


def deg(x: float | None, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}°"


def animation_caption(frames: SwingFrames) -> str:
    ghosts = (f"; {frames.ghosts} noisy trials as ghosts, {int(frames.ghost_hit.sum())} of them hit "
              f"(green hit, red miss)" if frames.ghosts else "")
    return (f"The '{frames.name}' swing and its coast, ten times slower than real time: the arm, its bat and "
            f"the ball, the end-point path, u_max (blue) and the predicted noise direction (red, "
            f"{frames.noise_label or 'no noise'}){ghosts}.")


def fmt_deg(q: list[float]) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in q) + ")°"


def mm(x: float | None) -> str:
    return "—" if x is None else f"{x:.1f} mm"


def g(x: float) -> str:
    return f"{float(x):g}"


def diag(values: tuple[float, ...] | np.ndarray) -> str:
    return "diag(" + ", ".join(g(v) for v in values) + ")"


def budget_text(budget: int | None) -> str:
    """A task section's prediction budget in words (``None``: the task planner's own defaults)."""
    if budget is None:
        return ("the task planner's default number of predictions (250 with the duration held, 800 with "
                "it free or in a window)")
    return f"{budget} predictions"
