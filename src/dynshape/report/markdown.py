"""Render a :class:`~dynshape.experiments.study.StudyResult` as a report folder.

``write_report(study, folder)`` writes, atomically as a whole (the folder appears complete or not
at all, and an existing one is replaced only with ``force=True`` and only if it holds a report,
:func:`is_report_folder`):

- ``report.md``: the paper's number beside ours for every claim, the readings and choices of
  DESIGN §4, and the figures;
- ``summary.json`` (DESIGN §5 keys and more);
- the figures as PNG (:mod:`dynshape.report.figures`);
- with ``animation``, ``swing.gif``: the shaped swing animated (:mod:`dynshape.report.animation`);
- ``plans/{shaped,baseline,hit-config-only,fig3,robust}.npz`` (DESIGN §5 plan format; ``robust`` is
  the hit-probability plan for the configured noise).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from dynshape import paper
from dynshape.analysis import axis_angle, singular_directions
from dynshape.experiments.frames import SwingFrames
from dynshape.experiments.study import (
    ATTRIBUTION_1MS,
    ATTRIBUTION_ROWS,
    CONFIGURED,
    ROBUST,
    TRAJECTORY_NAMES,
    StudyResult,
)
from dynshape.fileio import atomic_folder

__all__ = ["ANIMATION_FILE", "DEFAULT_OUT", "is_report_folder", "render_markdown", "write_report"]

#: Default report folder.
DEFAULT_OUT = "dynshape-report"


#: File name of the animation in the report folder.
ANIMATION_FILE = "swing.gif"


def write_report(study: StudyResult, folder: str | Path = DEFAULT_OUT, *, force: bool = False,
                 animation: SwingFrames | None = None) -> Path:
    """Write the report of ``study`` into ``folder`` (see the module docstring); returns its path.

    ``animation`` (from :func:`~dynshape.experiments.frames.swing_frames`) is written as
    :data:`ANIMATION_FILE` and shown in ``report.md``.
    """
    from dynshape.report.animation import start_animation
    from dynshape.report.figures import write_figures

    target = Path(folder)
    with atomic_folder(target, force=force, replaceable=is_report_folder) as tmp:
        (tmp / "plans").mkdir()
        for name, plan in study.plans.items():
            plan.save(tmp / "plans" / f"{name}.npz")
        swing = None if animation is None else _animation_caption(animation)
        with start_animation(animation, tmp / ANIMATION_FILE):  # on the other core, beside the figures
            captions = write_figures(study, tmp)
        summary = study.summary()
        (tmp / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
        (tmp / "report.md").write_text(render_markdown(study, captions, swing=swing))
    return target


def is_report_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a report of :func:`write_report` (the only kind ``force`` replaces):
    a ``report.md`` and a ``summary.json`` whose object has the study's ``results`` and ``section2``."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return (isinstance(summary, dict) and {"results", "section2"} <= summary.keys()
            and (folder / "report.md").is_file())


def _jsonable(value: object) -> object:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.0f} %"


def _deg(x: float | None, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}°"


def _animation_caption(frames: SwingFrames) -> str:
    ghosts = (f"; {frames.ghosts} noisy trials as ghosts, {int(frames.ghost_hit.sum())} of them hit "
              f"(green hit, red miss)" if frames.ghosts else "")
    return (f"The '{frames.name}' swing and its coast, ten times slower than real time: the arm, its bat and "
            f"the ball, the end-point path, u_max (blue) and the predicted noise direction (red, "
            f"{frames.noise_label or 'no noise'}){ghosts}.")


def render_markdown(study: StudyResult, captions: dict[str, str], *, swing: str | None = None) -> str:
    """The text of ``report.md``; ``swing`` is the caption of :data:`ANIMATION_FILE` when there is one."""
    cfg = study.config
    s = study.summary()
    res = s["results"]
    plans = s["plans"]
    shaped_plan = study.plans["shaped"]
    s2 = study.section2
    lines = [
        "# dynshape — reproduction of *Robust Hitting with Dynamics Shaping*",
        "",
        f"Reference arm (DESIGN §3), target p_h = {tuple(cfg.target)} m, hitting velocity "
        f"{tuple(cfg.velocity)} m/s; {cfg.mc.trials} noisy trials per trajectory, seed {cfg.mc.seed}. "
        f"Monte Carlo engine: `{study.engine}` (RK4, 1 ms); contact check: MuJoCo with bat and ball. "
        f"Noise: σ² = {tuple(cfg.noise(study.arm.n).variance.tolist())} N² m² per sample, held over "
        f"Δn = {cfg.noise_period * 1e3:g} ms; braking trigger `{cfg.brake_trigger}`.",
        "",
        "Regenerate with: `dynshape reproduce --trials "
        f"{cfg.mc.trials} --seed {cfg.mc.seed} --brake-trigger {cfg.brake_trigger} --engine {study.engine}`.",
        "",
        "## The paper's claims beside ours",
        "",
        "| claim | paper | dynshape |",
        "|---|---|---|",
    ]
    for r in s2:
        goal, mid = r.point("goal"), r.points[0]
        lines.append(
            f"| §II-B: the error gathers along u_max ({r.ensemble.trials} trials) | near u_max "
            f"(Fig. 4) | principal axis {mid.angle_deg:.2f}° from u_max at t = {mid.t:.2f} s "
            f"({mid.elongation:.1f}× elongated), {goal.angle_deg:.2f}° at the goal "
            f"({goal.elongation:.1f}×) |"
        )
    dev = np.rad2deg(float(axis_angle(
        singular_directions(study.arm, shaped_plan.q[shaped_plan.hit_index]).u_max,
        shaped_plan.hit_velocity)))
    lines += [
        f"| Phase 1: u_max at the hit along u_t | < ε = {_g(np.rad2deg(cfg.planner.eps))}° | {dev:.1e}° at "
        f"{_fmt_deg(s['hitting_configuration_deg'])} |",
        f"| Phase 3: u_max along the hitting path | \"almost\" tangential (Fig. 5(c)) | mean "
        f"{_deg(plans['shaped']['alignment_deg']['mean'])}, "
        f"max {_deg(plans['shaped']['alignment_deg']['max'])}"
        f" (baseline: mean {_deg(plans['baseline']['alignment_deg']['mean'])}) |",
    ]
    sh, bl = res["shaped"], res["baseline"]
    paper_n, band = paper.RESULTS["trials"], _g(paper.RESULTS["direction_band_deg"])
    paper_sh, paper_bl = paper.RESULTS["shaped_hits"], paper.RESULTS["baseline_hits"]
    lines += [
        f"| Hits with dynamics shaping | {paper_sh}/{paper_n} ({_pct(paper_sh / paper_n)}) | "
        f"{sh['hits']}/{sh['trials']} ({_pct(sh['hit_rate'])}) |",
        f"| Hits without (comparison trajectory) | {paper_bl}/{paper_n} ({_pct(paper_bl / paper_n)}) | "
        f"{bl['hits']}/{bl['trials']} ({_pct(bl['hit_rate'])}) |",
        f"| Ball direction, shaped | within ±{band}° | {_pct(sh['ball_direction_deg']['within_10'])} of hits "
        f"within ±10°; mean {_deg(sh['ball_direction_deg']['mean'])}, "
        f"std {_deg(sh['ball_direction_deg']['std'])} |",
        f"| Loci closer to the nominal path (Figs. 7, 8, 10) | shaped closer | lateral offset at the "
        f"ball: std {_mm(sh['lateral_offset_mm']['std'])} shaped vs {_mm(bl['lateral_offset_mm']['std'])} "
        "baseline |",
        "",
        "## Hits and ball direction",
        "",
        "| trajectory | hits | hit rate | ball direction mean | std | within ±10° | lateral offset "
        "mean | std | swing [s] | u_max–tangent mean |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in TRAJECTORY_NAMES:
        r = res[name]
        b = r["ball_direction_deg"]
        lat = r["lateral_offset_mm"]
        lines.append(
            f"| {name} | {r['hits']}/{r['trials']} | {_pct(r['hit_rate'])} | {_deg(b['mean'])} | "
            f"{_deg(b['std'])} | {_pct(b['within_10'])} | {_mm(lat['mean'])} | {_mm(lat['std'])} | "
            f"{plans[name]['swing_duration_s']:.3f} | {_deg(plans[name]['alignment_deg']['mean'])} |"
        )
    lines += [
        "", f"`{ROBUST}` is the hit-probability plan (`plan_hit(..., objective=\"hit-probability\")`): the "
        "quintic swing that maximises the predicted P_hit under the noise it is judged under (its hitting "
        "configuration, path, duration and null-space speed; budget "
        f"{cfg.robust_budget} predictions at the configured noise).",
    ]
    lines += ["", "### The paper's noise, read three ways", "",
              f"`{ROBUST}` is planned anew for each reading (budget {cfg.robust_other_budget}).", "",
              "| reading | " + " | ".join(TRAJECTORY_NAMES) + " |",
              "|---|" + "---|" * len(TRAJECTORY_NAMES)]
    lines.append(f"| σ² = {tuple(cfg.noise_variance)} at Δn = {cfg.noise_period * 1e3:g} ms (this run) | "
                 + " | ".join(_pct(res[n]["hit_rate"]) for n in TRAJECTORY_NAMES) + " |")
    for label, row in s["readings"].items():
        lines.append(f"| {label} | " + " | ".join(_pct(row[n]["hit_rate"]) for n in TRAJECTORY_NAMES) + " |")
    lines += _sweep_table(study, s)
    lines += ["", "### Braking trigger", "", "| trigger | " + " | ".join(TRAJECTORY_NAMES) + " |",
              "|---|" + "---|" * len(TRAJECTORY_NAMES)]
    for trig, row in s["brake_ablation"].items():
        lines.append(f"| {trig} | " + " | ".join(_pct(row[n]["hit_rate"]) for n in TRAJECTORY_NAMES) + " |")
    lines += ["", "### Fast hit evaluator against MuJoCo contact (same trials)", "",
              "| trajectory | agreement | hits fast / MuJoCo | ball direction difference median / max |",
              "|---|---|---|---|"]
    for name, c in s["contact_check"].items():
        d = c["direction_difference_deg"]
        lines.append(f"| {name} | {100 * c['agreement']:.1f} % | {c['fast_hits']} / {c['mujoco_hits']} | "
                     f"{_deg(d['median'], 2)} / {_deg(d['max'], 2)} |")
    lines += _prediction_table(study, s)
    lines += _robust_table(study, s)
    lines += _attribution_table(study, s)
    lines += ["", "## Readings and choices (DESIGN §4)", "", *_choices(study), "", "## Figures", ""]
    if swing is not None:
        lines += [f"![{swing}]({ANIMATION_FILE})", "", f"*{swing}*", ""]
    for file, caption in captions.items():
        lines += [f"![{caption}]({file})", "", f"*{caption}*", ""]
    lines += ["## Timing", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in s["seconds"].items()]
    return "\n".join(lines) + "\n"


def _prediction_table(study: StudyResult, s: dict) -> list[str]:
    """The predicted hit beside the simulated one for every (reading, trajectory)."""
    if "prediction" not in s:
        return []
    cfg = study.config
    lines = [
        "", "### Predicted and simulated", "",
        "The prediction needs no Monte Carlo (DESIGN §7): the plant's RK4 step, linearised along each "
        "coasting swing, carries the torque noise's covariance to the ball (linear covariance); the arrival "
        "time, the one strongly nonlinear variable, is integrated by Gauss-Hermite quadrature through the "
        "exact bat-ball crossing, and the rest of the error shifts the lateral offset as a Gaussian. Each "
        "cell is predicted on the same plan, bat, ball and noise object as its Monte Carlo "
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
            verdict = "valid" if p["valid"] else "not valid: " + "; ".join(_short_flag(f) for f in p["flags"])
            lines.append(
                f"| {label} | {name} | {100 * p['hit_probability']:.1f} % | "
                f"{100 * p['simulated_hit_rate']:.0f} % | {_mm(p['lateral_offset_mm']['std'])} | "
                f"{_mm(p['simulated_lateral_std_mm'])} | {verdict} |"
            )
    return lines


def _sweep_table(study: StudyResult, s: dict) -> list[str]:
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


def _robust_table(study: StudyResult, s: dict) -> list[str]:
    """What the hit-probability planner chose for each noise, and how it did there."""
    if "robust" not in s:
        return []
    rob = s["robust"]
    lines = [
        "", f"### `{ROBUST}`, planned for each noise", "",
        "The decision variables the hit-probability planner chose: the hitting configuration, the path "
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


def _attribution_table(study: StudyResult, s: dict) -> list[str]:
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
        "From the paper's plan, one decision variable of the hit-probability planner freed at a time "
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


def _short_flag(flag: str) -> str:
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


def _fmt_deg(q: list[float]) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in q) + ")°"


def _mm(x: float | None) -> str:
    return "—" if x is None else f"{x:.1f} mm"


def _g(x: float) -> str:
    return f"{float(x):g}"


def _diag(values: tuple[float, ...] | np.ndarray) -> str:
    return "diag(" + ", ".join(_g(v) for v in values) + ")"


_COUNTS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine", 10: "ten"}


def _choices(study: StudyResult) -> list[str]:
    """The readings and choices of DESIGN §4, with the numbers of the settings this study ran with."""
    st = study.config.planner
    geo = study.geometries["shaped"]
    n_via = _COUNTS.get(st.n_via, str(st.n_via))
    noise_var, joints = set(paper.NOISE_VARIANCE), len(paper.NOISE_VARIANCE)
    noise_text = (f"σ² = {_g(next(iter(noise_var)))} on all {_COUNTS.get(joints, joints)} joints"
                  if len(noise_var) == 1 else f"σ² = {tuple(paper.NOISE_VARIANCE)}")
    return [
        "- **N** is built as C[B AB … A^(2n−1)B] of the arm linearised at rest (eq. (2)); without "
        "gravity its u_max is the top left singular vector of J M⁻¹. Angles to u_max are sign-free.",
        "- **Phase 1** searches the redundancy (θ1) as the paper does and also scans it for every solution "
        f"family (ε = {_g(np.rad2deg(st.eps))}°, Δθ1 = q/{_g(1 / st.step_ratio)}); the family whose phase-2 "
        "path keeps u_max best aligned is chosen.",
        f"- **Phase 2**: f = −k_s sgn(u_maxᵀ(p_h − p)) u_max, k_s = {_g(st.gain)}, "
        f"C_p = {_diag(st.path_damping)}, from rest at the hitting configuration, leaving along −u_t; "
        f"stop at ‖p_h − p‖ > {_g(st.max_distance)} m or a joint limit.",
        f"- **Phase 3**: {n_via} via configurations equally spaced along the reference path; clamped cubic "
        "spline; q̇_h from eq. (6) with k = auto (continues the reference path's joint velocity); via times "
        "t_i = T√(s_i/L) with T the shortest on the 1 ms grid within the torque limits.",
        f"- **Braking**: τ = −C_b q̇, C_b = {_diag(st.brake_damping)}, saturated at the torque limits, "
        "integrated in substeps (it is stiff); the planned braking ends when the end point is slower "
        f"than {_g(st.stop_speed)} m/s. Trigger `after-hit`: once the bat touched the ball or passed its "
        "plane; the arm coasts (zero command, noise on) between the nominal hit and the trigger. "
        f"`nominal`: at the nominal hitting time. This run: `{study.config.brake_trigger}`.",
        "- **Comparisons**: `baseline` is a joint-space quintic from the shaped plan's start to the paper's "
        "q_f, ending with q̇ = J⁺ṗ_h, same duration (the paper's IV-B comparison); `hit-config-only` is a "
        "quintic to the shaped plan's own hitting state (an ablation: hitting configuration without the "
        "shaped path); `fig3` is the paper's Fig. 3 motion.",
        "- **Noise**: Gaussian white torque noise per joint, per-sample variance σ² held over Δn. The "
        f"paper's \"(16, 16)\" for a three-joint arm is read as {noise_text} at "
        f"Δn = {_g(paper.NOISE_PERIOD * 1e3)} ms (default); the other readings are in the table above.",
        f"- **Bat and ball**: a {_g(geo.bat_width * 1e3)} mm plate, {_g(geo.bat_thickness * 1e3)} mm thick, "
        "rigid on link 3 with its front face through the task point; each trajectory's bat faces u_t at "
        "that trajectory's own hitting configuration (so a comparison is not penalised by a bat mounted "
        f"for another pose). A {_g(2e3 * geo.ball_radius)} mm ball rests at p_h. The fast evaluator sweeps "
        "the bat between samples (continuous) and sends the ball along the contact normal; MuJoCo's "
        "frictionless soft contact is the independent check.",
    ]
