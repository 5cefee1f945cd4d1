"""Write an :class:`~dynshape.experiments.arm_study.ArmStudyResult` as a report folder.

``write_arm_report(result, folder)`` writes, atomically as a whole (an existing folder is replaced
only with ``force=True`` and only if it holds an arm-study report, :func:`is_arm_report_folder`):

- ``report.md``: the arm, the plans and their checks, the hit rates, the engine and contact checks;
- ``summary.json`` (``results.<name>.{hits, trials, hit_rate, ball_direction_deg}`` as in
  ``dynshape reproduce``, and the rest of :meth:`ArmStudyResult.summary`);
- ``plans/<name>.npz`` (docs/design.md §5 plan format);
- ``loci.png``: the noisy trials at the ball — on the task plane for a planar task, on the bat's
  face plane for a 3-D task (where each trial's face crossed the ball's plane);
- ``directions.png``: the angle of u_max and of the predicted noise direction to the path;
- with ``animation``, ``swing.gif``: the shaped swing animated (planar tasks in the task plane, 3-D
  tasks as a 3-D view of the arm and a side view at the ball, :mod:`dynshape.report.animation`).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from dynshape.experiments.arm_study import ArmStudyResult
from dynshape.experiments.frames import SwingFrames
from dynshape.fileio import atomic_folder
from dynshape.report import plots
from dynshape.report._format import animation_caption as _animation_caption
from dynshape.report._format import jsonable as _jsonable
from dynshape.report.animation import start_animation
from dynshape.report.gain_tables import gain_figure, gain_lines
from dynshape.report.markdown import ANIMATION_FILE

__all__ = ["is_arm_report_folder", "render_arm_markdown", "write_arm_report"]

GAIN_FIGURE = "gain_success.png"
GAIN_CAPTION = ("Closed loop: P(success) of every row against the gain scale s of joint PD on top of its "
                "torque (Kp, Kd = s x the arm's stiff set), simulated (lines) and predicted (squares); "
                "dashed: where shaping's advantage over the baseline falls below 2 pp.")

#: The figures of an arm report: file -> caption.
CAPTIONS = {
    "loci.png": "The noisy trials at the ball (green hit, red miss): on the task plane for a planar task; "
                "for a 3-D task, where the bat's face first crossed the ball's plane (the evaluator's "
                "lateral offset; a swing whose face sweeps through that plane far from the ball before it "
                "meets it shows that early crossing, on the frame when beyond the view), in the face's "
                "coordinates, "
                "with the square inside which the ball is met.",
    "directions.png": "Angle between the path tangent and u_max (eq. 2) and the predicted noise direction "
                      "(the principal axis of the task-error covariance), along each swing up to the hit.",
}


def write_arm_report(result: ArmStudyResult, folder: str | Path, *, force: bool = False,
                     animation: SwingFrames | None = None) -> Path:
    """Write the report of ``result`` into ``folder`` (see the module docstring); returns its path.

    ``animation`` (from :func:`~dynshape.experiments.frames.swing_frames`) is written as
    :data:`~dynshape.report.markdown.ANIMATION_FILE` and shown in ``report.md``.
    """
    target = Path(folder)
    with atomic_folder(target, force=force, replaceable=is_arm_report_folder) as tmp:
        (tmp / "plans").mkdir()
        for name, plan in {**result.plans, **result.over_limits}.items():
            plan.save(tmp / "plans" / f"{name}.npz")
        swing = None if animation is None else _animation_caption(animation)
        with start_animation(animation, tmp / ANIMATION_FILE):  # on the other core, beside the figures
            plots.save(loci_figure(result), tmp / "loci.png")
            plots.save(directions_figure(result), tmp / "directions.png")
            if result.gains is not None and result.gains.plans:
                plots.save(gain_figure(result.gains), tmp / GAIN_FIGURE)
        summary = result.summary()
        (tmp / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
        (tmp / "report.md").write_text(render_arm_markdown(result, summary, swing=swing))
    return target


def is_arm_report_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a report of :func:`write_arm_report`: a ``report.md`` and a
    ``summary.json`` whose object has the study's ``results`` and ``arm``."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return (isinstance(summary, dict) and {"results", "arm"} <= summary.keys()
            and (folder / "report.md").is_file())


def loci_figure(result: ArmStudyResult):
    """The trials of each trajectory at the ball, one panel per trajectory (see :data:`CAPTIONS`)."""
    names = list(result.plans)
    if not names:
        return _nothing_judged(result)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.4), layout="constrained")
    for ax, name in zip(np.atleast_1d(axes), names):
        out, geo = result.outcomes[name], result.geometries[name]
        title = f"{name}: {out.hits}/{out.trials} hits"
        if result.arm.m == 2:
            ens = result.ensembles[name]
            drawn = min(200, ens.trials)
            plots.loci(ens.position[:drawn], out.hit[:drawn], ens.nominal_position, geo.target,
                       ball_radius=geo.ball_radius, ax=ax, window=0.06, title=f"{title} ({drawn} drawn)")
            continue
        ab = np.asarray(out.lateral_offset, float).reshape(out.trials, -1) * 1e3
        half = (geo.bat_width / 2 + geo.ball_radius) * 1e3
        ax.add_patch(plt.Rectangle((-half, -half), 2 * half, 2 * half, fill=False, color="k", lw=1.2,
                                   label="bat grown by the ball radius"))
        ok = np.all(np.isfinite(ab), axis=1)
        view = 2.5 * half  # the square and its surroundings; farther crossings sit on the frame as 'x'
        far = ok & (np.abs(ab) > view).any(axis=1)
        shown = np.clip(ab, -view, view)
        for sel, colour, label in ((out.hit & ok, "C2", "hit"), (~out.hit & ok, "C3", "miss")):
            ax.plot(shown[sel & ~far, 0], shown[sel & ~far, 1], ".", ms=3, color=colour, alpha=0.6,
                    label=f"{label} ({int(sel.sum())})")
            ax.plot(shown[sel & far, 0], shown[sel & far, 1], "x", ms=4, color=colour, alpha=0.6)
        if far.any():
            ax.plot([], [], "x", color="0.4", label=f"crossed beyond the view ({int(far.sum())})")
        if (~ok).any():
            ax.plot([], [], " ", label=f"never reached the ball's plane ({int((~ok).sum())})")
        ax.set_xlim(-1.05 * view, 1.05 * view)
        ax.set_ylim(-1.05 * view, 1.05 * view)
        ax.set_aspect("equal")
        plots._finish(ax, "along the face, first axis [mm]", "along the face, second axis [mm]", title)
    fig.suptitle(f"{result.config.mc.trials} noisy swings at the ball")
    return fig


def _nothing_judged(result: ArmStudyResult):
    """A figure that says no row was judged (every one is infeasible)."""
    fig, ax = plots.new_axes(size=(6.5, 2.0))
    ax.axis("off")
    ax.text(0.5, 0.5, "no feasible trajectory: every row is infeasible (see report.md)", ha="center",
            va="center", transform=ax.transAxes)
    return fig


def directions_figure(result: ArmStudyResult):
    """u_max and the noise direction against the path tangent along each swing (deg, up to the hit)."""
    if not result.plans:
        return _nothing_judged(result)
    fig, ax = plots.new_axes(size=(6.5, 4.0))
    for i, name in enumerate(result.plans):
        t, umax, ndir = result.noise_path_angles(name)
        ax.plot(t, np.rad2deg(umax), "-", color=f"C{i}", label=f"{name}: u_max")
        ax.plot(t, np.rad2deg(ndir), "--", color=f"C{i}", label=f"{name}: noise direction")
    ax.set_ylim(0, 90)
    plots._finish(ax, "time [s]", "angle to the path tangent [deg]",
                  "u_max and the noise direction vs the path")
    return fig


def _noise_line(noise: dict) -> str:
    """The report's noise: the white noise's variance and period as of old, else the model's label;
    per-motor noise says why (docs/guide/noise.md)."""
    model = noise.get("model", {})
    if "per_motor_relative" in model:
        return (f"{noise['label']} (per-motor: each motor's noise at the paper's level for its 60 N m middle "
                "joint, σ = 4 N m, the default for a URDF arm; the reference arm keeps the isotropic "
                "16 N² m²)")
    if "variance_n2m2" in noise:
        return f"σ² = {noise['variance_n2m2']} N²m² per sample, held {noise['period_s']:g} s"
    return str(noise.get("label", model.get("kind", "?")))


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f} %"


def _cell(text: str | None) -> str:
    """``text`` whole, safe inside a Markdown table cell."""
    return "—" if text is None else str(text).replace("|", "\\|").replace("\n", " ")


def _num(x: float | None, fmt: str, unit: str = "") -> str:
    return "—" if x is None else format(x, fmt) + unit


def render_arm_markdown(result: ArmStudyResult, summary: dict, *, swing: str | None = None) -> str:
    """The report's text (``summary`` is ``result.summary()``; ``swing`` the animation's caption)."""
    arm, cfg = result.arm, result.config
    s = summary
    task = s["task"]
    tol = task["direction_tolerance_deg"]
    held = [f"{label} {task[key]}" for key, label in (
        ("start_deg", "start [deg]"), ("start_velocity_deg_s", "start velocity [deg/s]"),
        ("hit_time_s", "hit time [s]"), ("hit_time_window_s", "hit-time window [s]"))
        if task.get(key) is not None and (key != "start_velocity_deg_s" or any(task[key]))]
    if cfg.task is not None and cfg.task.min_run_up is not None:
        held.append(f"minimum run-up {task['min_run_up_m']:g} m")
    if any(task.get("ball_velocity_m_s") or ()):
        held.append(f"ball velocity {task['ball_velocity_m_s']} m/s")
    replay = ("- No noise-free MuJoCo replay: 'shaped' is infeasible." if result.replay_error is None
              else "- Noise-free MuJoCo replay of 'shaped': the task point is "
              f"{1e3 * result.replay_error:.4f} mm from the target at the hit.")
    lines = [
        f"# dynshape study: {arm.urdf_path.name}, task frame '{arm.tip_frame}'",
        "",
        f"- Arm: {arm.n} joints ({', '.join(arm.joint_names)}), task {s['arm']['task_axes']} "
        f"({arm.m} coordinates), redundancy r = {arm.n - arm.m}, gravity {arm.gravity.tolist()} m/s².",
        f"- Task: hit the ball at {np.round(cfg.target, 4).tolist()} m with velocity "
        f"{np.round(cfg.velocity, 4).tolist()} m/s "
        f"({float(np.linalg.norm(cfg.velocity)):.3g} m/s); success: contact and the ball within "
        f"±{tol:g}° of the hitting direction"
        + (f"; held: {'; '.join(held)}." if held else "."),
        f"- Noise: {_noise_line(s['noise'])}; "
        f"{cfg.mc.trials} trials per trajectory, seed {cfg.mc.seed}, engine '{result.engine}'."
        + ("" if cfg.mc.model_error is None else
           f" Model error `{cfg.mc.model_error.spec()}`: every trial simulates its own plant "
           "(docs/guide/model-error.md), and the predictions carry its mean and spread."),
        replay,
        "",
        "## Hit rates",
        "",
        "Every trajectory is a row of its own (docs/design.md §8 \"Rows\"): a row whose planner cannot plan "
        "the task, that is built from an infeasible plan, or whose plan breaks a torque, joint-velocity or "
        "joint limit says why, and has no hit rate.",
        "",
        f"| trajectory | hits | hit rate | success (±{tol:g}°) | ball direction mean | std | within 10° | "
        "predicted P(hit) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, row in s["rows"].items():
        if not row["feasible"]:
            lines.append(f"| {name} | infeasible: {_cell(row['reason'])} | — | — | — | — | — | — |")
            continue
        r = s["results"][name]
        b = r["ball_direction_deg"]
        pred = s["prediction"].get(name, {}).get("hit_probability")
        lines.append(f"| {name} | {r['hits']}/{r['trials']} | {_pct(r['hit_rate'])} | "
                     f"{_pct(r.get('success_rate'))} | "
                     f"{_num(b['mean'], '.2f', '°')} | {_num(b['std'], '.2f', '°')} | "
                     f"{_pct(b['within_10'])} | "
                     f"{_pct(pred)} |")
    if arm.m == 3:
        lines += ["", "In 3-D the ball direction is the unsigned angle from the desired direction."]
    lines += ["", "## Plans", "",
              "| trajectory | swing | braking | peak torque / limit | u_max vs path (mean) | "
              "noise direction vs path (mean) | verified |",
              "|---|---|---|---|---|---|---|"]
    for name, p in s["plans"].items():
        over = " (over the limits: not simulated)" if "over_limits" in p else ""
        lines.append(
            f"| {name}{over} | {p['swing_duration_s']:.3f} s | {p['braking_s']:.3f} s | "
            f"{max(p['peak_torque_ratio']):.2f} | "
            f"{_num(p.get('u_max_vs_path_deg', {}).get('mean'), '.1f', '°')} | "
            f"{_num(p.get('noise_direction_vs_path_deg', {}).get('mean'), '.1f', '°')} | "
            f"{'yes' if p['verified'] else 'NO'} |")
    lines += ["", f"Phase 1 found {len(s['families'])} famil{'y' if len(s['families']) == 1 else 'ies'} of "
              "hitting configurations:", "",
              "| family | configuration [deg] | u_max deviation | within limits | path alignment | chosen |",
              "|---|---|---|---|---|---|"]
    for i, f in enumerate(s["families"], 1):
        q = ", ".join(f"{x:.1f}" for x in f["q_deg"])
        lines.append(f"| {i} | ({q}) | {f['deviation_deg']:.2e}° | {'yes' if f['within_limits'] else 'no'} | "
                     f"{_num(f['path_alignment_deg'], '.2f', '°')} | {'yes' if f['chosen'] else ''} |")
    lines += ["", "## Checks", "",
              "| trajectory | engines: largest final Δq | limit crossings flagged | contact: agreement | "
              "fast hits | MuJoCo hits | direction difference (median) |",
              "|---|---|---|---|---|---|---|"]
    for name, c in s["contact_check"].items():
        e = s["engine_check"].get(name, {})
        d = c["direction_difference_deg"]["median"]
        lines.append(f"| {name} | {_num(e.get('max_difference_rad'), '.1e', ' rad')} | "
                     f"{e.get('flagged_limit_crossings', '—')} | {_pct(c['agreement'])} | {c['fast_hits']} | "
                     f"{c['mujoco_hits']} | {_num(d, '.2f', '°')} |")
    lines += ["", "The engine check replays the first trials of each Monte Carlo in the MuJoCo plant "
              "(same noise); the contact check replays them with the bat and ball in MuJoCo."]
    gains = result.gains is not None and bool(result.gains.plans)
    if gains:
        lines += ["", *gain_lines(result.gains, tolerance_deg=float(np.rad2deg(
            result.config.hit_task().direction_tolerance)))]  # type: ignore[arg-type]
    lines += ["", "## Figures", ""]
    for file, caption in CAPTIONS.items():
        lines += [f"![{file}]({file})", "", caption, ""]
    if gains:
        lines += [f"![{GAIN_FIGURE}]({GAIN_FIGURE})", "", GAIN_CAPTION, ""]
    if swing is not None:
        lines += [f"![{ANIMATION_FILE}]({ANIMATION_FILE})", "", swing, ""]
    seconds = ", ".join(f"{k} {v:.1f} s" for k, v in s["seconds"].items())
    lines += [f"Time: {seconds}.", ""]
    return "\n".join(lines)
