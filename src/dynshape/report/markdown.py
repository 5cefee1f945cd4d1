"""Render a :class:`~dynshape.experiments.study.StudyResult` as a report folder.

``write_report(study, folder)`` writes, atomically as a whole (the folder appears complete or not
at all, and an existing one is replaced only with ``force=True`` and only if it holds a report,
:func:`is_report_folder`):

- ``report.md``: the paper's number beside ours for every claim, the readings and choices of
  docs/design.md §4, and the figures;
- ``summary.json`` (docs/design.md §5 keys and more);
- the figures as PNG (:mod:`dynshape.report.figures`);
- with ``animation``, ``swing.gif``: the shaped swing animated (:mod:`dynshape.report.animation`);
- ``plans/{shaped,baseline,hit-config-only,fig3,robust}.npz`` (docs/design.md §5 plan format; ``robust`` is
  the robust plan for the configured noise).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dynshape import paper
from dynshape.analysis import axis_angle, singular_directions
from dynshape.experiments.frames import SwingFrames
from dynshape.experiments.study_values import ROBUST, TRAJECTORY_NAMES, StudyResult
from dynshape.fileio import atomic_folder
from dynshape.report._format import animation_caption as _animation_caption
from dynshape.report._format import deg as _deg
from dynshape.report._format import diag as _diag
from dynshape.report._format import fmt_deg as _fmt_deg
from dynshape.report._format import g as _g
from dynshape.report._format import jsonable as _jsonable
from dynshape.report._format import mm as _mm
from dynshape.report._format import pct as _pct
from dynshape.report.disturbance_tables import disturbance_lines
from dynshape.report.gain_tables import gain_lines
from dynshape.report.study_tables import attribution_table, prediction_table, robust_table, sweep_table
from dynshape.report.task_tables import task_lines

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
        if study.held_task is not None:
            for (case, reading), plan in study.held_task.plans.items():
                plan.save(tmp / "plans" / f"{case}-{reading}.npz")
        if study.disturbances is not None:
            for name, plan in study.disturbances.plans.items():
                plan.save(tmp / "plans" / f"disturbances-{name}.npz")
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
        f"Reference arm (docs/design.md §3), target p_h = {tuple(cfg.target)} m, hitting velocity "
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
        "| trajectory | hits | hit rate | success (±10°) | ball direction mean | std | within ±10° | "
        "lateral offset mean | std | swing [s] | u_max–tangent mean |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in TRAJECTORY_NAMES:
        r = res[name]
        b = r["ball_direction_deg"]
        lat = r["lateral_offset_mm"]
        mark = " (over the limits)" if name in study.limits else ""
        lines.append(
            f"| {name}{mark} | {r['hits']}/{r['trials']} | {_pct(r['hit_rate'])} | "
            f"{_pct(r.get('success_rate'))} | {_deg(b['mean'])} | "
            f"{_deg(b['std'])} | {_pct(b['within_10'])} | {_mm(lat['mean'])} | {_mm(lat['std'])} | "
            f"{plans[name]['swing_duration_s']:.3f} | {_deg(plans[name]['alignment_deg']['mean'])} |"
        )
    lines += ["", "Success: contact and the ball within ±10° of the hitting direction (— where the evaluator "
              "does not report it)."]
    if study.limits:  # the paper's rows as the paper reports them, the breach marked (docs/design.md §8)
        lines += ["", "Over the arm's limits (kept as the paper's experiment reports them; `dynshape study` "
                  "reports such a row infeasible): "
                  + "; ".join(f"`{n}`: {why}" for n, why in study.limits.items()) + "."]
    else:
        lines += ["", "Every plan keeps the arm's torque, joint-velocity and joint limits."]
    lines += [
        "", f"`{ROBUST}` is the robust plan (`plan_hit(..., objective=\"robust\")`): the "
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
    lines += sweep_table(study, s)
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
    lines += prediction_table(study, s)
    lines += robust_table(study, s)
    lines += attribution_table(study, s)
    if study.held_task is not None:
        lines += ["", *task_lines(study.held_task)]
    if study.disturbances is not None:
        lines += ["", *disturbance_lines(study.disturbances)]
    if study.gains is not None:
        lines += ["", *gain_lines(study.gains)]
    lines += ["", "## Readings and choices (docs/design.md §4)", "", *_choices(study), "", "## Figures", ""]
    if swing is not None:
        lines += [f"![{swing}]({ANIMATION_FILE})", "", f"*{swing}*", ""]
    for file, caption in captions.items():
        lines += [f"![{caption}]({file})", "", f"*{caption}*", ""]
    lines += ["## Timing", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in s["seconds"].items()]
    return "\n".join(lines) + "\n"


_COUNTS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine", 10: "ten"}


def _choices(study: StudyResult) -> list[str]:
    """The readings and choices of docs/design.md §4, with the numbers of the settings this study ran with."""
    st = study.config.planner
    geo = study.geometries["shaped"]
    n_via = _COUNTS.get(st.n_via, str(st.n_via))
    noise_var, joints = set(paper.NOISE_VARIANCE), len(paper.NOISE_VARIANCE)
    printed = "(" + ", ".join(_g(v) for v in paper.PRINTED_NOISE_VARIANCE) + ")"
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
        f"paper's \"{printed}\" for a three-joint arm is read as {noise_text} at "
        f"Δn = {_g(paper.NOISE_PERIOD * 1e3)} ms (default); the other readings are in the table above.",
        f"- **Bat and ball**: a {_g(geo.bat_width * 1e3)} mm plate, {_g(geo.bat_thickness * 1e3)} mm thick, "
        "rigid on link 3 with its front face through the task point; each trajectory's bat faces u_t at "
        "that trajectory's own hitting configuration (so a comparison is not penalised by a bat mounted "
        f"for another pose). A {_g(2e3 * geo.ball_radius)} mm ball rests at p_h. The fast evaluator sweeps "
        "the bat between samples (continuous) and sends the ball along the contact normal; MuJoCo's "
        "frictionless soft contact is the independent check.",
    ]
