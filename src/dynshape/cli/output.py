"""What the commands print: JSON or text, number formats, the results table (progress on stderr is
:mod:`dynshape.progress`)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["ANIMATION_GHOSTS", "emit", "fmt", "results_table", "run_up", "task_keys"]

#: Noisy trials drawn as ghosts in the animation of ``dynshape reproduce`` and ``dynshape study``.
ANIMATION_GHOSTS = 10


def emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    """Print ``payload`` as one JSON object with ``--json``, else ``text``."""
    if getattr(args, "json", False):
        print(json.dumps(payload, indent=2))
    else:
        print(text)


def fmt(v: np.ndarray, digits: int = 4) -> str:
    """``(1.0000, 2.0000)``: a vector in parentheses."""
    return "(" + ", ".join(f"{x:.{digits}f}" for x in np.ravel(v)) + ")"


def results_table(results: dict[str, Any], names: Sequence[str]) -> str:
    """The table ``dynshape reproduce`` and ``study`` print: hits and ball direction of each trajectory."""
    lines = [f"{'trajectory':<18}{'hits':>10}{'hit rate':>10}{'ball dir. mean':>16}{'std':>8}"
             f"{'within 10°':>12}"]
    for name in names:
        r = results[name]
        b = r["ball_direction_deg"]
        mean = "—" if b["mean"] is None else f"{b['mean']:.1f}°"
        std = "—" if b["std"] is None else f"{b['std']:.1f}°"
        within = "—" if b["within_10"] is None else f"{100 * b['within_10']:.0f} %"
        lines.append(f"{name:<18}{r['hits']:>5}/{r['trials']:<4}{100 * r['hit_rate']:>9.0f}%{mean:>16}"
                     f"{std:>8}{within:>12}")
    return "\n".join(lines)


def run_up(plan: Any) -> float:
    """The task point's path length [m] from the swing's start to the hit (``plan.p`` up to
    ``plan.hit_index``): the run-up of docs/design.md §8."""
    path = np.asarray(plan.p)[: plan.hit_index + 1]
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def task_keys(plan: Any, task: Any, p_contact: float | None, p_direction: float | None,
              p_success: float | None) -> dict[str, Any]:
    """The keys every plan's JSON carries (``plan``, ``predict``): ``run_up_m``, ``duration_s``,
    ``p_contact``, ``p_direction``, ``p_success`` (``None`` where nothing predicted them), and the
    ``task`` it was planned or judged by (:meth:`HitTask.summary <dynshape.task.HitTask.summary>`,
    ``None`` without one)."""
    def number(x: float | None) -> float | None:
        return None if x is None or not np.isfinite(x) else float(x)

    return {"run_up_m": run_up(plan), "duration_s": float(plan.swing_duration),
            "p_contact": number(p_contact), "p_direction": number(p_direction),
            "p_success": number(p_success),
            "task": None if task is None else task.summary()}
