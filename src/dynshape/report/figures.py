"""The report's figures: a :class:`~dynshape.experiments.study.StudyResult` drawn as the paper's figures.

Each function takes the study result (and an output folder for :func:`write_figures`) and returns
a matplotlib ``Figure``; :func:`write_figures` saves them all as PNG and returns
``{figure name: caption}``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from dynshape import paper
from dynshape.experiments.study_values import CONFIGURED, ROBUST, TRAJECTORY_NAMES, StudyResult
from dynshape.report import plots

__all__ = ["FIGURES", "write_figures"]


def _poses(study: StudyResult, q: np.ndarray, count: int) -> list[np.ndarray]:
    idx = np.linspace(0, len(q) - 1, count).round().astype(int)
    return [study.arm.joint_positions(q[i]) for i in idx]


def fig3(study: StudyResult):
    """Fig. 3: the comparison motion of section II-B with u_max along it."""
    s2 = study.section2[0]
    pos = s2.ensemble.nominal_position
    return plots.path_with_directions(
        pos, s2.path_u_max, every=15, length=0.05, arm_poses=_poses(study, s2.nominal.q, 5),
        marks={"start": pos[0], "goal": pos[-1]},
        title=f"Fig. 3: Fig. 3 quintic ({paper.FIG3_DURATION:g} s) and u_max along its path",
    )


def fig4(study: StudyResult):
    """Fig. 4: error clouds at t = 0.18 s and at the goal, with u_max and the principal axis."""
    s2 = study.section2[-1]
    pred = study.section2_prediction
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 4.5), layout="constrained")
    for ax, point in zip(axes, s2.points):
        predicted = None
        if pred is not None:  # the noise-free plant motion about the cloud's origin, and its covariance
            k = pred.index(point.t)
            predicted = (pred.position[k] - s2.ensemble.nominal_position[s2.ensemble.sample_index(point.t)],
                         pred.task_covariance[k])
        plots.error_cloud(
            s2.ensemble.errors_at(point.t), point.u_max, principal_axis=point.principal_axis,
            predicted=predicted, ax=ax,
            title=f"t = {point.t:.2f} s: {point.angle_deg:.2f}° from u_max, {point.elongation:.1f}× long",
        )
    fig.suptitle(f"Fig. 4: end-point error, {s2.ensemble.trials} trials, σ² = 4 N²m² per joint")
    return fig


def fig5a(study: StudyResult):
    """Fig. 5(a): the randomized phase-1 search (run by the study) converging on the desired direction."""
    shaped = study.plans["shaped"]
    p1 = study.phase1_random
    hist = p1.history
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10.5, 4.2), layout="constrained")
    plots.search_history(np.rad2deg(hist.deviation), restarts=np.flatnonzero(hist.restart), ax=ax1,
                         title=f"random search: {p1.iterations} iterations",
                         eps_deg=float(np.rad2deg(study.config.planner.eps)))
    chosen = shaped.q[shaped.hit_index]
    for i, (fam, u) in enumerate(zip(p1.families, study.phase1_u_max, strict=True)):
        pose = study.arm.joint_positions(fam.q)
        is_chosen = np.allclose(fam.q, chosen, atol=1e-4)
        ax2.plot(pose[:, 0], pose[:, 1], "-o", ms=3, color="C0" if is_chosen else "0.6",
                 label=f"family {i + 1}{' (chosen)' if is_chosen else ''}: "
                       f"σ1/σ2 = {fam.ratio:.1f}")
        seg = np.vstack([pose[-1] - 0.06 * u, pose[-1] + 0.06 * u])
        ax2.plot(seg[:, 0], seg[:, 1], "-", color="C3", lw=2, label="u_max" if i == 0 else None)
    tg = shaped.target
    ax2.annotate("", xy=tg + 0.08 * shaped.hit_velocity / np.linalg.norm(shaped.hit_velocity), xytext=tg,
                 arrowprops={"arrowstyle": "->", "color": "k"})
    ax2.plot([], [], "-", color="k", label="desired hitting direction")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    ax2.set_title("hitting configurations found (u_max along the hit)")
    fig.suptitle("Fig. 5(a): phase 1, hitting configuration")
    return fig


def fig5b(study: StudyResult):
    """Fig. 5(b): the phase-2 reference path from the hit backwards, with u_max along it."""
    ref = study.plans["shaped"].details.reference
    return plots.path_with_directions(
        ref.p, ref.u_max, every=20, length=0.05, arm_poses=_poses(study, ref.q, 4),
        marks={"hitting point p_h": ref.p[0], "initial point p_0": ref.p[-1]},
        title=f"Fig. 5(b): reference path (stopped: {ref.stop_reason})",
    )


def fig5c(study: StudyResult):
    """Fig. 5(c): the planned hitting path with u_max along it."""
    plan = study.plans["shaped"]
    h = plan.hit_index
    stats = {k: np.rad2deg(v) for k, v in plan.alignment_stats.items()}
    return plots.path_with_directions(
        plan.p[: h + 1], plan.u_max[: h + 1], every=20, length=0.05,
        arm_poses=_poses(study, plan.q[: h + 1], 4), marks={"p_0": plan.p[0], "p_h": plan.p[h]},
        title=f"Fig. 5(c): hitting path\nu_max to tangent: mean {stats['mean']:.1f}°, "
              f"max {stats['max']:.1f}°",
    )


def fig6(study: StudyResult):
    """Fig. 6: the joint trajectories of the swing and braking with the via configurations."""
    plan = study.plans["shaped"]
    sw = plan.details.swing
    return plots.joint_trajectories(
        plan.t, plan.q, via_t=sw.via_times + plan.t[0], via_q=sw.via_q, joint_names=plan.joint_names,
        t_hit=plan.t_hit, title="Fig. 6: swing (spline through 9 via points) and braking",
    )


def _loci(study: StudyResult, name: str, *, window: float | None, ax=None, verdict: str = "fast",
          prefix: str = "", band: bool = False):
    ex = study.experiments[name]
    hit = ex.outcome.hit if verdict == "fast" else study.contact[name].mujoco_hit
    geo = study.geometries[name]
    pred = study.predictions.get(CONFIGURED, {}).get(name) if band else None
    title = f"{prefix}{name}: {int(hit.sum())}/{hit.size} hits"
    if pred is not None:
        title += f", predicted {100 * pred.hit_probability:.0f} %"
    if pred is None:
        return plots.loci(ex.ensemble.position, hit, ex.plan.p[: ex.plan.hit_index + 1], geo.target,
                          ball_radius=geo.ball_radius, window=window, ax=ax, title=title)
    half = 2 * pred.errors.std_across
    return plots.loci(ex.ensemble.position, hit, ex.plan.p[: ex.plan.hit_index + 1], geo.target,
                      ball_radius=geo.ball_radius, window=window, ax=ax, title=title,
                      band=(pred.errors.position, half),
                      band_label=f"predicted ±2σ across (±{1e3 * half[ex.plan.hit_index]:.0f} mm at the hit)")


def fig7(study: StudyResult):
    """Fig. 7: end-point loci of the shaped trajectory under noise."""
    return _loci(study, "shaped", window=None, prefix="Fig. 7: loci under noise, ")


def fig8(study: StudyResult):
    """Fig. 8: end-point loci of the comparison (baseline) trajectory under noise."""
    return _loci(study, "baseline", window=None, prefix="Fig. 8: loci under noise, ")


def fig10(study: StudyResult):
    """Fig. 10: at the ball, (a) shaped and (b) baseline, hits as MuJoCo's contact saw them."""
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.8), layout="constrained")
    for ax, name, tag in zip(axes, ("shaped", "baseline"), "ab"):
        _loci(study, name, window=0.05, ax=ax, verdict="mujoco", prefix=f"({tag}) ", band=True)
    fig.suptitle("Fig. 10: end-point loci near the ball (MuJoCo plant with bat and ball)")
    return fig


def fig11(study: StudyResult):
    """Fig. 11: directions of the balls hit by the shaped trajectory."""
    ex = study.experiments["shaped"]
    stats = ex.stats()["ball_direction_deg"]
    within = stats["within_10"]
    return plots.ball_directions(
        np.rad2deg(ex.outcome.ball_angle[ex.outcome.hit]), target_direction=ex.plan.hit_velocity,
        title=f"Fig. 11: ball directions, shaped ({100 * within:.0f}% within ±10°)"
        if within is not None else "Fig. 11: ball directions (no hits)",
    )


def robust_loci(study: StudyResult):
    """At the ball, (a) shaped and (b) robust, hits as MuJoCo's contact saw them."""
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.8), layout="constrained")
    for ax, name, tag in zip(axes, ("shaped", ROBUST), "ab"):
        _loci(study, name, window=0.05, ax=ax, verdict="mujoco", prefix=f"({tag}) ", band=True)
    fig.suptitle("End-point loci near the ball: the paper's plan and the robust plan (MuJoCo)")
    return fig


def noise_sweep(study: StudyResult):
    """Hit rate against noise intensity for every trajectory, the paper's readings marked."""
    cfg = study.config
    var, period = paper.NOISE_VARIANCE[0], paper.NOISE_PERIOD  # docs/design.md §4: the readings of the noise
    other_var, other_period = paper.PRINTED_NOISE_VARIANCE[0], paper.OTHER_NOISE_PERIOD
    marks = {f"default reading: σ²={var:g} at Δn={1e3 * period:g} ms": var * period,
             f"σ²={other_var:g} at Δn={1e3 * other_period:g} ms": other_var * other_period}
    points = {}
    if "sigma2_16_16_0_at_0.1ms" in study.readings:  # not isotropic: drawn at its mean intensity
        row = study.readings["sigma2_16_16_0_at_0.1ms"]
        points["σ²=(16, 16, 0) at 0.1 ms"] = (
            var * period * 2 / 3, {n: 100 * row[n]["hit_rate"] for n in study.sweep_hit_rate if n in row}
        )
    return plots.sweep(
        study.sweep_intensity, {n: 100 * study.sweep_hit_rate[n] for n in study.sweep_hit_rate},
        marks=marks, points=points, xlabel="noise intensity σ²Δn, mean over joints [N² m² s]",
        predicted={n: 100 * study.sweep_predicted_hit_rate[n] for n in study.sweep_predicted_hit_rate},
        title=f"Hit rate against torque-noise intensity ({cfg.mc.trials} trials per point)"
              + (f"\n'{ROBUST}' planned for each intensity" if ROBUST in study.sweep_hit_rate else ""),
    )


def brake_ablation(study: StudyResult):
    """Hit rates with the two braking triggers."""
    series = {trigger: [100 * study.ablation[trigger][n]["hit_rate"] for n in TRAJECTORY_NAMES]
              for trigger in study.ablation}
    return plots.bars(list(TRAJECTORY_NAMES), series, ylabel="hit rate [%]",
                      title="Braking-trigger ablation")


def held_task_success(study: StudyResult):
    """P(success) against the swing duration, the paper's task held (``None`` without the section)."""
    from dynshape.report.task_tables import task_success_figure

    return None if study.held_task is None else task_success_figure(study.held_task)


def disturbance_success(study: StudyResult):
    """P(success) against the swing duration under additive and signal-dependent noise (``None``
    without the section)."""
    from dynshape.report.disturbance_tables import disturbance_figure

    return None if study.disturbances is None else disturbance_figure(study.disturbances)


def gain_success(study: StudyResult):
    """P(success) against the feedback's gain scale (``None`` without the section)."""
    from dynshape.report.gain_tables import gain_figure

    return None if study.gains is None else gain_figure(study.gains)


#: Figure file stem -> (function, caption).
FIGURES = {
    "fig3_path_umax": (fig3, "Fig. 3 — the comparison motion of §II-B and u_max along its path."),
    "fig4_error_clouds": (fig4, "Fig. 4 — end-point errors at t = 0.18 s and at the goal with the "
                                "u_max line (red), the errors' principal axis (dashed) and the "
                                "predicted 2σ ellipse of the linear covariance (orange)."),
    "fig5a_phase1": (fig5a, "Fig. 5(a) — phase 1: the randomized search and the hitting "
                            "configurations with u_max."),
    "fig5b_reference_path": (fig5b, "Fig. 5(b) — phase 2: the reference path with u_max."),
    "fig5c_hitting_path": (fig5c, "Fig. 5(c) — phase 3: the hitting path with u_max."),
    "fig6_joint_trajectories": (fig6, "Fig. 6 — joint trajectories and via configurations."),
    "fig7_loci_shaped": (fig7, "Fig. 7 — loci of the end-point, shaped trajectory (green hit, red miss)."),
    "fig8_loci_baseline": (fig8, "Fig. 8 — loci of the end-point, baseline trajectory."),
    "fig10_loci_at_ball": (fig10, "Fig. 10 — loci near the ball, hits by MuJoCo contact: "
                                  "(a) shaped, (b) baseline; shaded: the predicted ±2σ "
                                  "across the noise-free path."),
    "fig11_ball_directions": (fig11, "Fig. 11 — directions of the balls hit with dynamics shaping."),
    "robust_loci_at_ball": (robust_loci, "Loci near the ball, hits by MuJoCo contact: (a) shaped, (b) "
                                         "robust (the robust plan for the configured noise); "
                                         "shaded: the predicted ±2σ across the noise-free path."),
    "noise_sweep": (noise_sweep, "Hit rate against noise intensity, simulated (solid) "
                                 "and predicted (dashed), the paper's readings marked; robust is "
                                 "planned for each intensity."),
    "brake_ablation": (brake_ablation, "Hit rates with the after-hit and the nominal braking trigger."),
    "held_task_success": (held_task_success, "The paper's task, held: P(success) against the swing "
                                             "duration — the best predicted success the duration-free "
                                             "task planner found at each duration (lines) and every "
                                             "trajectory's simulated success at its own (markers)."),
    "disturbance_success": (disturbance_success, "Real disturbances: P(success) against the swing duration "
                                                 "for the task planned under additive noise (1 ms) and under "
                                                 "signal-dependent noise (k = 1.23): the best predicted "
                                                 "success each search found at each duration searched "
                                                 "(dots) and every plan's simulated success under that "
                                                 "noise (circles, squares)."),
    "gain_success": (gain_success, "Closed loop: P(success) against the gain scale s of joint PD on top of "
                                   "each plan's torque (Kp, Kd = s x the arm's stiff set), simulated (lines) "
                                   "and predicted (squares), under the configured noise and the 1 ms "
                                   "reading; dashed: where shaping's advantage over the baseline falls "
                                   "below 2 pp."),
}


def write_figures(study: StudyResult, folder: Path) -> dict[str, str]:
    """Save every figure of :data:`FIGURES` the study has as ``folder/<name>.png``; returns
    ``{file: caption}``."""
    out = {}
    for name, (draw, caption) in FIGURES.items():
        fig = draw(study)
        if fig is None:  # a figure of a section the study did not run
            continue
        plots.save(fig, folder / f"{name}.png")
        out[f"{name}.png"] = caption
    return out
