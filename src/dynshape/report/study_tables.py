"""The study report's tables beside the main one: predicted against simulated, the noise sweep, what
the robust planner chose, and the attribution of its gain (sections of
:func:`~dynshape.report.markdown.render_markdown`, each from the study and its ``summary()``).
"""

from __future__ import annotations

import re

from dynshape.experiments.study_values import (
    ATTRIBUTION_1MS,
    ATTRIBUTION_ROWS,
    CONFIGURED,
    ROBUST,
    StudyResult,
)
from dynshape.report._format import fmt_deg as _fmt_deg
from dynshape.report._format import g as _g
from dynshape.report._format import mm as _mm
from dynshape.report._format import pct as _pct

__all__ = ["attribution_table", "prediction_table", "robust_table", "short_flag", "sweep_table"]


def prediction_table(study: StudyResult, s: dict) -> list[str]:
    """The predicted hit beside the simulated one for every (reading, trajectory)."""
    if "prediction" not in s:
        return []
    cfg = study.config
    lines = [
        "", "### Predicted and simulated", "",
        "The prediction needs no Monte Carlo (docs/design.md §7): the plant's RK4 step, linearised along "
        "each coasting swing, carries the torque noise's covariance to the ball (linear covariance); the "
        "arrival time, the one strongly nonlinear variable, is integrated by Gauss-Hermite quadrature "
        "through the exact bat-ball crossing, and the rest of the error shifts the lateral offset as a "
        "Gaussian. Each cell is predicted on the same plan, bat, ball and noise object as its Monte Carlo "
        f"(all {len(s['prediction']) - 1} readings and the sweep in "
        f"{s['seconds'].get('prediction', float('nan')):.1f} s). The Monte Carlo ({cfg.mc.trials} coasting "
        "trials; braking does not decide them) is the judge: a simulated rate p carries a standard error "
        f"of about √(p(1−p)/{cfg.mc.trials}). Verdict: `valid`, or why the linear method should not be "
        "trusted there.",
        "",
        "| reading | trajectory | predicted P_hit | simulated hit rate | lateral std predicted | "
        "simulated | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for reading, row in s["prediction"].items():
        if reading == "sweep":
            continue
        label = (f"configured (σ² = {tuple(cfg.noise_variance)} at Δn = {cfg.noise_period * 1e3:g} ms)"
                 if reading == CONFIGURED else reading)
        for name, p in row.items():
            verdict = "valid" if p["valid"] else "not valid: " + "; ".join(short_flag(f) for f in p["flags"])
            lines.append(
                f"| {label} | {name} | {100 * p['hit_probability']:.1f} % | "
                f"{100 * p['simulated_hit_rate']:.0f} % | {_mm(p['lateral_offset_mm']['std'])} | "
                f"{_mm(p['simulated_lateral_std_mm'])} | {verdict} |"
            )
    return lines


def sweep_table(study: StudyResult, s: dict) -> list[str]:
    """Simulated and predicted hit rate of every trajectory at every sweep intensity."""
    names = list(study.sweep_hit_rate)
    sweep = s["sweep"]
    predicted = s.get("prediction", {}).get("sweep", {})
    lines = [
        "", "### Noise sweep", "",
        "Hit rate (simulated / predicted) at multiples of the configured noise intensity"
        + (f"; `{ROBUST}` planned anew for each intensity (budget {study.config.robust_other_budget}; at "
           f"×1 the configured plan, budget {study.config.robust_budget})" if ROBUST in names else "")
        + ". The sweep runs upward past ×16 until "
        + (f"`{ROBUST}`" if ROBUST in names else "every trajectory") + " hits less than half the balls "
        f"(or ×{_g(max(study.config.sweep_extend, default=max(study.config.sweep_scales)))}).",
        "",
        "| scale | intensity [N² m² s] | " + " | ".join(names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for i, (scale, x) in enumerate(zip(study.sweep_scales, sweep["intensity_n2m2s"], strict=True)):
        cells = []
        for n in names:
            sim = _pct(sweep["hit_rate"][n][i])
            cells.append(f"{sim} / {_pct(predicted[n][i])}" if n in predicted else sim)
        lines.append(f"| ×{_g(scale)} | {x:.2e} | " + " | ".join(cells) + " |")
    return lines


def robust_table(study: StudyResult, s: dict) -> list[str]:
    """What the robust planner chose for each noise, and how it did there."""
    if "robust" not in s:
        return []
    rob = s["robust"]
    lines = [
        "", f"### `{ROBUST}`, planned for each noise", "",
        "The decision variables the robust planner chose: the hitting configuration, the path "
        "scale λ (start q_h + λ(q_0 − q_h), q_0 the paper plan's start), the swing duration T and the "
        "null-space speed α; its predicted P_hit (`predict_hit` on the exported plan) and the Monte Carlo "
        f"({study.config.mc.trials} coasting trials) at that noise.",
        "",
        "| noise | budget | q_h [deg] | λ | T [s] | α [rad/s] | predicted P_hit | simulated hit rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    pred = s.get("prediction", {})

    def row(label: str, choice: dict, budget: int, p: float | None, sim: float | None) -> str:
        return (f"| {label} | {budget} | {_fmt_deg(choice['hitting_configuration_deg'])} | "
                f"{choice['path_scale']:.2f} | {choice['duration_s']:.3f} | "
                f"{choice['null_speed_radps']:.2f} | {'—' if p is None else f'{100 * p:.1f} %'} | "
                f"{_pct(sim)} |")

    for label, choice in rob["readings"].items():
        budget = rob["budget"] if label == CONFIGURED else rob["other_budget"]
        sim = (s["results"] if label == CONFIGURED else s["readings"][label])[ROBUST]["hit_rate"]
        p = pred.get(label, {}).get(ROBUST, {}).get("hit_probability")
        lines.append(row("configured" if label == CONFIGURED else label, choice, budget, p, sim))
    for i, choice in enumerate(rob.get("sweep", [])):
        scale = study.sweep_scales[i]
        budget = rob["budget"] if scale == 1.0 else rob["other_budget"]
        p = pred.get("sweep", {}).get(ROBUST, [None] * (i + 1))[i]
        lines.append(row(f"sweep ×{_g(scale)}", choice, budget, p, s["sweep"]["hit_rate"][ROBUST][i]))
    return lines


_ATTRIBUTION_LABELS = {
    "none": "none freed (the paper's hitting state, start and duration; quintic)",
    "configuration": "configuration",
    "path + timing": "path + timing",
    "null-space speed": "null-space speed",
    "all": "all",
}


def attribution_table(study: StudyResult, s: dict) -> list[str]:
    """The gain of each decision variable freed alone, at the configured noise and at 1 ms."""
    if "attribution" not in s:
        return []
    cfg = study.config
    titles = {
        CONFIGURED: f"configured (σ² = {tuple(cfg.noise_variance)} at Δn = {cfg.noise_period * 1e3:g} ms)",
        ATTRIBUTION_1MS: "σ² = 16 per joint held for 1 ms",
    }
    lines = [
        "", "### Attribution: what each decision variable buys", "",
        "From the paper's plan, one decision variable of the robust planner freed at a time "
        f"(`optimise_hit(..., free=...)`, budget {cfg.robust_budget}; the others stay at the paper's: its "
        "hitting configuration, its start, its swing duration, no null-space speed). \"none freed\" is the "
        "quintic from the paper plan's start to its hitting configuration ending with q̇ = J⁺v, in its swing "
        f"duration. Predicted P_hit and the Monte Carlo ({cfg.mc.trials} coasting trials), each with its "
        "gain over \"none freed\" in percentage points.",
        "",
        "| noise | freed | predicted P_hit | gain | simulated hit rate | gain | T [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, rows in s["attribution"].items():
        for key in ATTRIBUTION_ROWS:
            r = rows[key]
            lines.append(
                f"| {titles.get(label, label)} | {_ATTRIBUTION_LABELS[key]} | "
                f"{100 * r['predicted_hit_probability']:.1f} % | {100 * r['predicted_gain']:+.1f} pp | "
                f"{r['hits']}/{r['trials']} ({_pct(r['simulated_hit_rate'])}) | "
                f"{100 * r['simulated_gain']:+.0f} pp | {r['swing_duration_s']:.3f} |"
            )
    return lines


def short_flag(flag: str) -> str:
    """A :class:`~dynshape.analysis.HitPrediction` flag in a few words."""
    if "never reach the ball's plane" in flag:
        pct = re.match(r"\s*([\d.]+ %)", flag)
        return f"{pct.group(1) if pct else 'some'} never cross"
    if "linear flow misses" in flag:  # before "timing spread", which its text also contains
        gap = re.search(r"by (\S+ mm)", flag)
        return f"flow gap {gap.group(1).replace('inf ', '∞ ')}" if gap else "flow gap"
    if "timing spread" in flag:
        return "nonlinear timing"
    return re.split(r"[:(]", flag, maxsplit=1)[0].strip()
