"""The study end to end on a reduced scale: files, keys, figures, and the CLI's errors."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dynshape.analysis import predict_hit
from dynshape.cli import build_parser, main
from dynshape.errors import InvalidInputError
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.experiments.robust_jobs import robust_plan
from dynshape.experiments.study import run_study
from dynshape.experiments.study_values import (
    ATTRIBUTION_1MS,
    ATTRIBUTION_ROWS,
    CONFIGURED,
    ROBUST,
    TRAJECTORY_NAMES,
    StudyConfig,
)
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan, plan_hit
from dynshape.planning.settings import DEFAULT_SETTINGS
from dynshape.report.markdown import render_markdown, write_report

FIGURES = [
    "fig3_path_umax", "fig4_error_clouds", "fig5a_phase1", "fig5b_reference_path", "fig5c_hitting_path",
    "fig6_joint_trajectories", "fig7_loci_shaped", "fig8_loci_baseline", "fig10_loci_at_ball",
    "fig11_ball_directions", "robust_loci_at_ball", "noise_sweep", "brake_ablation", "held_task_success",
    "disturbance_success",
]


@pytest.fixture(scope="module")
def study():
    return run_study(StudyConfig(mc=MonteCarloSettings(trials=6), section2_trials=(5,),
                                 sweep_scales=(0.25, 1.0), sweep_extend=(), task_budget=12, task_trials=6,
                                 task_mujoco_trials=4))


def test_study_defaults_are_the_papers_and_monte_carlo_settings_are_checked():
    cfg = StudyConfig()
    assert (cfg.mc.trials, cfg.mc.seed, cfg.mc.engine, cfg.brake_trigger) == (50, 0, "numba", "after-hit")
    assert cfg.planner == DEFAULT_SETTINGS
    for bad, match in (({"trials": 0}, "`trials`"), ({"seed": -1}, "`seed`"), ({"engine": "warp"}, "warp")):
        with pytest.raises(InvalidInputError, match=match):
            MonteCarloSettings(**bad)
    with pytest.raises(InvalidInputError, match="unknown brake trigger 'soon'"):
        StudyConfig(brake_trigger="soon")


def test_each_trajectorys_coasting_trials_are_shared_by_every_stage(study):
    assert study.config.sweep_scales[-1] == 1.0 and study.sweep_scales == study.config.sweep_scales
    assert study.sweep_robust_plans[-1] is study.plans[ROBUST]  # scale 1: the configured plan and trials
    for name in TRAJECTORY_NAMES:
        outcome = study.experiments[name].outcome  # after-hit: decided on the coasting trials
        assert study.sweep_hit_rate[name][-1] == outcome.hit_rate
        np.testing.assert_array_equal(study.contact[name].fast_hit, outcome.hit)
    p1 = study.phase1_random
    assert p1.history is not None and len(study.phase1_u_max) == len(p1.families) >= 1


def test_report_renders_the_settings_it_ran_with(study):
    text = render_markdown(study, {})
    assert "k_s = 0.2, C_p = diag(0, 0, 0.2)" in text and "C_b = diag(500, 250, 300)" in text
    assert "> 0.42 m" in text and "nine via configurations" in text
    other = dataclasses.replace(DEFAULT_SETTINGS, gain=0.3, brake_damping=(400.0, 250.0, 300.0))
    changed = dataclasses.replace(study, config=dataclasses.replace(study.config, planner=other))
    text = render_markdown(changed, {})
    assert "k_s = 0.3" in text and "C_b = diag(400, 250, 300)" in text


def test_brake_trigger_flag_and_its_hidden_old_name(capsys):
    parse = build_parser().parse_args
    assert parse(["reproduce"]).brake_trigger == "after-hit"
    assert parse(["reproduce", "--brake-trigger", "nominal"]).brake_trigger == "nominal"
    assert parse(["reproduce", "--brake", "nominal"]).brake_trigger == "nominal"
    with pytest.raises(SystemExit):
        parse(["reproduce", "--help"])
    helptext = capsys.readouterr().out
    assert "--brake-trigger" in helptext and "--brake " not in helptext


def test_the_report_modules_leave_matplotlibs_backend_alone():
    code = ("import matplotlib; matplotlib.use('svg'); import dynshape.report.figures, "
            "dynshape.report.plots; print(matplotlib.get_backend())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "svg"


def test_report_folder_has_every_file_and_key(study, tmp_path):
    out = write_report(study, tmp_path / "rep")
    summary = json.loads((out / "summary.json").read_text())
    for name in TRAJECTORY_NAMES:
        r = summary["results"][name]
        assert r["trials"] == 6 and 0 <= r["hits"] <= 6 and r["hit_rate"] == r["hits"] / 6
        assert set(r["ball_direction_deg"]) >= {"mean", "std", "within_10"}
        assert set(r) == set(summary["results"]["shaped"])
        for section in (summary["readings"].values(), summary["brake_ablation"].values()):
            assert all(set(row[name]) == set(row["shaped"]) for row in section)
        assert set(summary["contact_check"][name]) == set(summary["contact_check"]["shaped"])
        assert len(summary["sweep"]["hit_rate"][name]) == len(summary["sweep"]["intensity_n2m2s"])
    assert {"noise", "seed", "hitting_configuration_deg"} <= set(summary)
    for point in ("t018", "goal"):
        assert summary["section2"][point]["axis_vs_umax_deg"] >= 0
    for plan in ("shaped", "baseline", "hit-config-only", "fig3", ROBUST):
        assert (out / "plans" / f"{plan}.npz").stat().st_size > 1000
    robust = HittingPlan.load(out / "plans" / f"{ROBUST}.npz")
    assert robust.objective == "robust" and robust.name == ROBUST
    np.testing.assert_array_equal(robust.tau_hold, study.plans[ROBUST].tau_hold)
    for fig in FIGURES:
        png = (out / f"{fig}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    report = (out / "report.md").read_text()
    assert "50/50 (100 %)" in report and "10/50 (20 %)" in report  # the paper's numbers beside ours
    assert f"| {ROBUST} | {summary['results'][ROBUST]['hits']}/6 |" in report  # the hits table's row
    assert "### Noise sweep" in report and f"### `{ROBUST}`, planned for each noise" in report
    assert all(f"({fig}.png)" in report for fig in FIGURES)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary leftovers


def test_existing_report_is_kept_without_force(study, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    for force in (False, True):  # a folder of the user's is never replaced, --force or not
        with pytest.raises(OSError, match="holds no earlier report of this command"):
            write_report(study, out, force=force)
    assert (out / "mine.txt").read_text() == "keep me"
    (out / "mine.txt").unlink()
    write_report(study, out, force=True)  # an empty folder may go
    write_report(study, out, force=True)  # and a report
    assert (out / "report.md").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--brake", "soon"], "unknown brake trigger 'soon'"),
        (["--brake-trigger", "soon"], "unknown brake trigger 'soon'"),
        (["--trials", "-3"], "`trials` must be an integer from 1 to"),
        (["--noise-variance", "-1"], "`noise_variance` must be >= 0"),
        (["--noise-period", "0"], "`noise_period` must be > 0"),
        (["--engine", "warp"], "unknown engine 'warp'"),
    ],
)
def test_reproduce_bad_options_are_one_line(capsys, tmp_path, extra, match):
    code = main(["reproduce", "--out", str(tmp_path / "rep"), "--quiet", *extra])
    _, err = capsys.readouterr()
    assert code == 2 and match in err and err.count("\n") == 1
    assert not (tmp_path / "rep").exists()


def test_reproduce_refuses_bad_output_paths(capsys, tmp_path):
    afile = tmp_path / "a.txt"
    afile.write_text("x")
    foreign = "holds no earlier report of this command"
    for out, match in ((afile, "is a file"), (afile / "sub", "is a file"), (tmp_path, foreign)):
        code = main(["reproduce", "--out", str(out), "--quiet"])
        _, err = capsys.readouterr()
        assert code == 2 and match in err, err
    assert afile.read_text() == "x"


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs a Linux /proc")
def test_reproduce_refuses_a_folder_it_cannot_write_into(capsys):
    # /proc refuses new entries even to root, for whom a chmod 555 folder is still writable
    code = main(["reproduce", "--out", "/proc/dynshape-report", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2 and "is not writable" in err and err.count("\n") == 1


def test_reproduce_command_end_to_end_and_again(tmp_path):
    """The command as a user runs it, a second time: the folder holds an earlier report (here a
    small one, with a file the new report does not have), which is replaced without --force."""
    out = tmp_path / "rep"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"results": {}, "section2": {}}))
    (out / "report.md").write_text("# the earlier report\n")
    (out / "earlier.txt").write_text("from the earlier run")
    proc = subprocess.run(
        [sys.executable, "-m", "dynshape.cli", "reproduce", "--out", str(out), "--trials", "3", "--json",
         "--task-budget", "12", "--task-trials", "4"],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert Path(payload["out"]) == out and set(payload["results"]) == set(TRAJECTORY_NAMES)
    assert f"replacing the earlier report in {out}/\n" in proc.stderr
    assert "[15/15]" in proc.stderr and (out / "report.md").exists() and (out / "swing.gif").exists()
    report = (out / "report.md").read_text()
    assert "## The paper's task, held" in report and "## Closed loop" in report
    assert (out / "gain_success.png").exists() and "gains" in json.loads((out / "summary.json").read_text())
    assert (out / "held_task_success.png").exists() and (out / "plans" / "task-held-configured.npz").exists()
    assert "## Real disturbances" in (out / "report.md").read_text()
    assert (out / "disturbance_success.png").exists()
    assert (out / "plans" / "disturbances-task-signal-dependent.npz").exists()
    assert not (out / "earlier.txt").exists() and "earlier" not in (out / "report.md").read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]  # no temporary folder left beside it


def test_reproduce_refuses_a_folder_that_is_not_its_report(capsys, tmp_path):
    """Only reproduce's own earlier report is replaced without --force: a folder of the user's, a
    study's report, a link to a report are refused, with --force too, and left as they were."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    study = tmp_path / "study"
    study.mkdir()
    (study / "summary.json").write_text(json.dumps({"results": {}, "arm": {}}))  # `dynshape study`'s
    (study / "report.md").write_text("# a study\n")
    report = tmp_path / "report"
    report.mkdir()
    (report / "summary.json").write_text(json.dumps({"results": {}, "section2": {}}))
    (report / "report.md").write_text("# report\n")
    (tmp_path / "link").symlink_to(report)
    before = {p: p.read_text() for p in tmp_path.rglob("*") if p.is_file()}
    foreign = "holds no earlier report of this command"  # with or without --force: never replaced
    for folder, plain, forced in ((mine, foreign, foreign), (study, foreign, foreign),
                                  (tmp_path / "link", "symbolic link", "symbolic link")):
        for force, match in (([], plain), (["--force"], forced)):
            code = main(["reproduce", "--out", str(folder), "--quiet", *force])
            err = capsys.readouterr().err
            assert code == 2 and err.count("\n") == 1 and match in err and "replacing" not in err, err
    assert {p: p.read_text() for p in tmp_path.rglob("*") if p.is_file()} == before


def test_reproduce_defaults_are_the_papers():
    from dynshape import paper
    from dynshape.cli.reproduce import DEFAULT_OUT, TASK_BUDGET, TASK_TRIALS
    from dynshape.report.markdown import DEFAULT_OUT as LIBRARY_OUT

    args = build_parser(["reproduce"]).parse_args(["reproduce"])
    assert args.noise_variance == list(paper.NOISE_VARIANCE) and args.noise_period == paper.NOISE_PERIOD
    assert args.trials == paper.RESULTS["trials"] and args.out == DEFAULT_OUT == LIBRARY_OUT
    defaults = StudyConfig()
    assert (args.task_budget, args.task_trials) == (TASK_BUDGET, TASK_TRIALS) == (
        defaults.task_budget, defaults.task_trials)
    assert not args.no_task_section


def test_reproduce_stopped_midway_leaves_nothing(tmp_path):
    """SIGTERM while the study runs (and the compile-ahead process may still be building kernels):
    exit 143, no report and no temporary folder."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "dynshape.cli", "reproduce", "--out", str(tmp_path / "rep"), "--trials", "3",
         "--no-task-section"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    seen = ""
    while "[5/" not in seen:  # midway through the study
        line = proc.stderr.readline()
        assert line, f"reproduce ended early: {seen}"
        seen += line
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    assert "terminated" in proc.stderr.read()
    assert list(tmp_path.iterdir()) == []


def test_reproduce_prints_a_row_per_trajectory_robust_last(study):
    from dynshape.cli.output import results_table

    text = results_table(study.summary()["results"], TRAJECTORY_NAMES)
    rows = [line.split()[0] for line in text.splitlines()[1:]]
    assert rows == list(TRAJECTORY_NAMES) and rows[-1] == ROBUST


def test_predictions_stand_beside_every_simulated_cell(study, tmp_path):
    out = write_report(study, tmp_path / "rep")
    summary = json.loads((out / "summary.json").read_text())
    pred = summary["prediction"]
    assert set(pred) == {CONFIGURED, *study.readings, "sweep"}
    for reading in (CONFIGURED, *study.readings):
        sim = summary["results"] if reading == CONFIGURED else summary["readings"][reading]
        for name in TRAJECTORY_NAMES:
            p = pred[reading][name]
            assert 0.0 <= p["hit_probability"] <= 1.0 and isinstance(p["valid"], bool)
            assert p["simulated_hit_rate"] == sim[name]["hit_rate"]  # after-hit: the coasting trials
            assert p["simulated_lateral_std_mm"] == sim[name]["lateral_offset_mm"]["std"]
            assert {"lateral_offset_mm", "timing_std_ms", "ball_direction_std_deg", "flags"} <= set(p)
    for name in TRAJECTORY_NAMES:
        rates = pred["sweep"][name]
        assert len(rates) == len(study.config.sweep_scales) and all(0.0 <= r <= 1.0 for r in rates)
        assert rates[-1] == pred[CONFIGURED][name]["hit_probability"]  # scale 1 is the configured noise
    assert "prediction" in summary["seconds"]
    s2 = study.section2_prediction
    assert s2 is not None and s2.task_covariance.shape == (study.section2[-1].nominal.t.size, 2, 2)
    report = (out / "report.md").read_text()
    assert "### Predicted and simulated" in report and "Gauss-Hermite" in report
    table = report.split("### Predicted and simulated")[1].split("\n### ")[0]
    assert table.count("| configured (σ²") == len(TRAJECTORY_NAMES)


def test_the_shared_linearisation_changes_no_prediction(study):
    arm, plan, geo = study.arm, study.plans["baseline"], study.geometries["baseline"]
    fresh = predict_hit(arm, plan, geo, study.config.noise(arm.n))
    stored = study.predictions[CONFIGURED]["baseline"]
    assert fresh.hit_probability == stored.hit_probability
    np.testing.assert_array_equal(fresh.errors.state_covariance, stored.errors.state_covariance)
    with pytest.raises(InvalidInputError, match="another nominal"):
        predict_hit(arm, plan, geo, study.config.noise(arm.n),
                    steps=study.predictions[CONFIGURED]["shaped"].errors.steps)


def test_predicted_hit_rate_of_the_shaped_swing_agrees_with_50_trials(study):
    arm, plan, geo = study.arm, study.plans["shaped"], study.geometries["shaped"]
    _, outcome = coasting_outcome(arm, plan, geo, study.config.noise(arm.n), mc=MonteCarloSettings(trials=50))
    predicted = study.predictions[CONFIGURED]["shaped"]
    assert predicted.valid
    assert abs(predicted.hit_probability - outcome.hit_rate) <= 0.1


def test_prediction_flags_are_shortened_for_the_table():
    from dynshape.report.study_tables import short_flag as _short_flag

    flags = (
        "5.2 % of the trials never reach the ball's plane within the window (counted as misses)",
        "the timing spread (30.1 ms) is far from its linear value (12.0 ms): strongly nonlinear crossing",
        "the linear flow misses the real one's crossing by inf mm at 2 sigma of the timing: the dynamics "
        "are nonlinear over the timing spread",
    )
    assert [_short_flag(f) for f in flags] == ["5.2 % never cross", "nonlinear timing", "flow gap ∞ mm"]


def test_robust_is_planned_for_each_noise_it_is_judged_under(study):
    arm = study.arm
    for label, plan in study.robust_plans.items():
        assert plan.objective == "robust" and plan.name == ROBUST
        expected = study.config.robust_budget if label == CONFIGURED else study.config.robust_other_budget
        assert plan.robust.history.shape[0] <= expected
    assert study.robust_plans[CONFIGURED] is study.plans[ROBUST]
    # the reading at 1 ms: the same plan as the quintic robust planner's for that noise (reproduce's
    # robust row is optimise_hit's; plan_hit(objective='robust') is the task planner), and its cell
    # predicted on it
    label = "sigma2_16_at_1ms"
    noise = GaussianWhiteNoise([16.0] * arm.n, period=1e-3)
    shaped = plan_hit(arm, study.config.target, study.config.velocity)
    direct = robust_plan(arm, shaped, noise, study.config.robust_other_budget, study.config.planner)
    np.testing.assert_array_equal(direct.tau_hold, study.robust_plans[label].tau_hold)
    geo = direct.bat(arm)
    fresh = predict_hit(arm, direct, geo, noise)
    assert fresh.hit_probability == study.predictions[label][ROBUST].hit_probability
    _, outcome = coasting_outcome(arm, direct, geo, noise, mc=study.config.mc)
    assert outcome.hit_rate == study.readings[label][ROBUST]["hit_rate"]


def test_attribution_rows_in_the_summary_and_the_report(study, tmp_path):
    out = write_report(study, tmp_path / "rep")
    summary = json.loads((out / "summary.json").read_text())
    attribution = summary["attribution"]
    assert set(attribution) == {CONFIGURED, ATTRIBUTION_1MS}
    for rows in attribution.values():
        assert list(rows) == list(ATTRIBUTION_ROWS)
        assert rows["none"]["predicted_gain"] == 0.0 and rows["none"]["simulated_gain"] == 0.0
        for key, r in rows.items():
            assert r["free"] == list(ATTRIBUTION_ROWS[key]) and r["trials"] == 6
            assert 0.0 <= r["predicted_hit_probability"] <= 1.0
            base = rows["none"]["simulated_hit_rate"]
            assert r["simulated_gain"] == pytest.approx(r["simulated_hit_rate"] - base)
    assert attribution[CONFIGURED]["all"]["predicted_hit_probability"] == pytest.approx(
        summary["prediction"][CONFIGURED][ROBUST]["hit_probability"])  # "all" is robust itself
    report = (out / "report.md").read_text()
    assert "### Attribution" in report
    assert report.count("none freed (the paper's hitting state, start and duration; quintic)") == 2
    assert report.count("| path + timing |") == 2


def test_the_study_records_its_task_and_the_limits_its_plans_break(study):
    s = study.summary()
    assert s["task"]["target_m"] == [0.1, 0.45] and s["task"]["hit_time_s"] is None
    assert s["limits"] == {}  # the reference arm's plans keep every limit
    assert "Every plan keeps the arm's torque, joint-velocity and joint limits." in render_markdown(study, {})


def _slow_square(x: float) -> float:
    import time

    time.sleep(0.05)
    return x * x


def test_the_job_pool_gives_each_batch_in_order_wherever_its_jobs_ran():
    """Batches given to the run's pool come back in order, the same as in this process, also where
    this process took back jobs no worker had started; one worker runs them here."""
    import math

    from dynshape.experiments.parallel import JobPool

    items = [float(i) for i in range(12)]
    with JobPool(2) as pool:
        roots = pool.submit(math.sqrt, items)
        squares = pool.submit(_slow_square, items)
        assert squares.result() == [x * x for x in items] and roots.result() == [math.sqrt(x) for x in items]
    with JobPool(1) as pool:
        assert pool.workers == 1 and pool.submit(_slow_square, items[:3]).result() == [0.0, 1.0, 4.0]
    with pytest.raises(KeyboardInterrupt), JobPool(2) as pool:  # left on an interruption: workers ended
        pool.submit(_slow_square, items * 10)
        raise KeyboardInterrupt


def test_the_cells_both_task_sections_judge_are_made_once_and_equal(study):
    """'Real disturbances' and 'the paper's task, held' judge the paper's plan under the default noise
    on the same draws: one verdict, shared (Judged), and the same numbers in both sections."""
    from dynshape.experiments.judged import Judged

    held = {(r.name, r.reading): r for r in study.held_task.rows}
    for name in ("shaped", "hit-config-only"):
        row, cell = held[(name, CONFIGURED)], study.disturbances.cell(name, "additive")
        assert row.simulated["contact"] == cell.simulated["contact"]
        assert row.simulated["success"] == cell.simulated["success"]
        assert row.predicted["p_success"] == cell.predicted["p_success"]
    arm, plan, noise = study.arm, study.plans["shaped"], study.config.noise(study.arm.n)
    mc = MonteCarloSettings(trials=5, seed=1)
    judged, bat = Judged(), study.geometries["shaped"]
    first = judged.get(arm, plan, bat, noise, mc)
    assert judged.get(arm, plan, bat, noise, mc) is first
    again = judged.get(arm, plan, bat, noise, dataclasses.replace(mc, seed=2))
    assert again is not first and again[0].trials == 5
    assert judged.get(arm, study.plans["baseline"], bat, noise, mc) is not first
