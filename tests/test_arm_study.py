"""`dynshape study`: the whole study for any arm, checked on the reference arm against `reproduce`'s
own numbers, and the command's files and errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arms import reference, ur5, ur5_fast
from dynshape.cli import main
from dynshape.errors import InvalidInputError
from dynshape.experiments.arm_study import ArmStudyConfig, run_arm_study
from dynshape.experiments.experiment import MonteCarloSettings
from dynshape.planning.comparison import baseline_configuration
from dynshape.report.arm_report import is_arm_report_folder, write_arm_report

TARGET, VELOCITY = (0.1, 0.45), (2.0, 0.0)


@pytest.fixture(scope="module")
def result():
    cfg = ArmStudyConfig(target=TARGET, velocity=VELOCITY, mc=MonteCarloSettings(trials=50), check_trials=10,
                         robust_budget=16)
    return run_arm_study(reference(), cfg)


def test_the_reference_arms_study_matches_reproduce(result):
    """Same arm, task, noise, seed and trials as `dynshape reproduce`: the same hits (48/50, 50/50)."""
    s = result.summary()
    assert s["results"]["shaped"]["hits"] == 48 and s["results"]["hit-config-only"]["hits"] == 50
    assert s["results"]["shaped"]["trials"] == 50
    assert set(s["results"]) == {"shaped", "baseline", "hit-config-only", "robust"}
    assert result.replay_error < 1e-4  # the noise-free MuJoCo replay lands on the ball
    for check in s["engine_check"].values():
        assert check["trials"] == 10 and check["max_difference_rad"] < 1e-9
    for check in s["contact_check"].values():
        assert check["agreement"] == 1.0
    assert all(p["verified"] for p in s["plans"].values())


def test_the_noise_direction_follows_u_max_without_gravity(result):
    """Without gravity eq. (2)'s u_max is the small-horizon noise direction (docs/design.md §7)."""
    _, umax, ndir = result.noise_path_angles("shaped")
    ok = np.isfinite(umax) & np.isfinite(ndir)
    assert ok.sum() > 100
    assert np.max(np.abs(umax[ok] - ndir[ok])) < np.deg2rad(2.0)


def test_the_baseline_ends_on_the_target_nearest_the_middle_of_the_ranges():
    arm = ur5()
    p = arm.position(np.array([0.3, -1.2, 1.4, -0.5, 1.2, 0.2]))
    q = baseline_configuration(arm, p)
    assert np.linalg.norm(arm.position(q) - p) < 1e-10 and arm.within_limits(q)
    middle = (arm.lower_limits + arm.upper_limits) / 2
    # a local optimum of |q - middle|^2 on the target: the gradient has no part in the null space
    jac = arm.jacobian(q)
    null = np.eye(arm.n) - np.linalg.pinv(jac) @ jac
    assert np.linalg.norm(null @ (q - middle)) < 1e-5 * max(1.0, np.linalg.norm(q - middle))


def test_the_report_folder_holds_the_summary_figures_and_plans(result, tmp_path):
    out = write_arm_report(result, tmp_path / "study")
    assert is_arm_report_folder(out)
    s = json.loads((out / "summary.json").read_text())
    assert {"hits", "trials", "hit_rate", "ball_direction_deg"} <= set(s["results"]["shaped"])
    assert {p.name for p in (out / "plans").iterdir()} == {f"{n}.npz" for n in result.plans}
    for png in ("loci.png", "directions.png"):
        assert (out / png).stat().st_size > 10_000
    text = (out / "report.md").read_text()
    assert "48/50" in text and "loci.png" in text


def test_config_errors_name_the_value():
    with pytest.raises(InvalidInputError, match="noise_variance"):
        ArmStudyConfig(target=TARGET, velocity=VELOCITY, noise_variance=(-1.0,))
    with pytest.raises(InvalidInputError, match="check_trials"):
        ArmStudyConfig(target=TARGET, velocity=VELOCITY, check_trials=0)


@pytest.mark.parametrize("argv, match", [
    (["--target", "0.1", "0.45", "0.2", "--velocity", "2", "0"], "--target takes 2 numbers"),
    (["--target", "0.1", "0.45", "--velocity", "2"], "--velocity takes 2 numbers"),
    (["--target", "0.1", "0.45", "--velocity", "2", "0", "--lock", "joint1"], "JOINT=VALUE"),
])
def test_study_cli_errors_are_one_line_and_exit_2(capsys, tmp_path, argv, match):
    code = main(["study", *argv, "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s").exists()


def test_study_cli_writes_the_report_and_refuses_a_foreign_folder(capsys, tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    argv = ["study", "--target", *map(str, TARGET), "--velocity", *map(str, VELOCITY), "--trials", "8",
            "--check-trials", "2", "--no-robust", "--quiet", "--json"]
    assert main([*argv, "--out", str(foreign), "--force"]) == 2
    assert (foreign / "notes.txt").read_text() == "keep me"
    capsys.readouterr()
    out = tmp_path / "study"
    assert main([*argv, "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload["results"]) == {"shaped", "baseline", "hit-config-only"}
    assert is_arm_report_folder(out) and (out / "swing.gif").is_file()


def test_a_3d_study_on_the_ur5(tmp_path):
    """A 3-D task on a 6-joint arm under gravity: the plan verifies, the noise-free MuJoCo replay lands
    on the ball, the compiled engine equals MuJoCo on the same noisy trials, and the paddle's report.
    The paper's plan runs wrist_1 at 1.59x the UR5's URDF velocity limits here (at any speed: its path
    is long), so the study's rows would all be infeasible: the arm is the UR5 with motors 3x as fast.
    The baseline, to the configuration nearest the middle of the ranges in the same time, still breaks
    its torque limits."""
    arm = ur5_fast()
    target = arm.position(np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0]))
    velocity = 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    cfg = ArmStudyConfig(target=tuple(target), velocity=tuple(velocity), mc=MonteCarloSettings(trials=12),
                         check_trials=4, robust=False)
    result = run_arm_study(arm, cfg)
    s = result.summary()
    assert result.robust_reason == "not asked for"
    assert s["prediction"]["shaped"]["hit_probability"] > 0.9  # the 3-D prediction
    assert set(s["results"]) == set(result.plans) and "shaped" in s["results"]
    for name, row in s["rows"].items():  # every row is judged or says why not, never both
        assert row["feasible"] == (name in s["results"]) == (row["reason"] is None)
    assert s["rows"]["baseline"]["reason"].startswith("over the limits: ")
    assert s["plans"]["shaped"]["verified"]
    assert result.replay_error < 1e-4
    for check in s["engine_check"].values():
        assert check["max_difference_rad"] < 1e-9 or check["flagged_limit_crossings"] > 0
    assert np.asarray(result.outcomes["shaped"].lateral_offset).shape == (12, 2)  # on the face's two axes
    out = write_arm_report(result, tmp_path / "ur5")
    assert (out / "loci.png").stat().st_size > 10_000 and not (out / "swing.gif").exists()


def test_a_study_refused_after_its_compile_helper_started_says_one_line(tmp_path):
    """`study` and `reproduce` fork a compile-ahead helper first; a request refused afterwards ends it
    without a traceback of its own: one line on stderr, exit 2."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import dynshape as ds

    env = os.environ | {"PYTHONPATH": str(Path(ds.__file__).parents[1])}
    argv = ["study", "--target", "5", "5", "--velocity", "2", "0", "--out", str(tmp_path / "s"), "--quiet"]
    run = subprocess.run([sys.executable, "-m", "dynshape.cli", *argv], env=env, capture_output=True,
                         text=True, timeout=120, check=False)
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and "outside the workspace" in run.stderr, run.stderr
