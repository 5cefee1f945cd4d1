"""The study end to end on a reduced scale: files, keys, figures, and the CLI's errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dynshape.cli import main
from dynshape.experiments.study import EXPERIMENT_NAMES, StudyConfig, run_study
from dynshape.report.markdown import write_report

FIGURES = [
    "fig3_path_umax", "fig4_error_clouds", "fig5a_phase1", "fig5b_reference_path", "fig5c_hitting_path",
    "fig6_joint_trajectories", "fig7_loci_shaped", "fig8_loci_baseline", "fig10_loci_at_ball",
    "fig11_ball_directions", "noise_sweep", "brake_ablation",
]


@pytest.fixture(scope="module")
def study():
    return run_study(StudyConfig(trials=6, section2_trials=(5,), sweep_scales=(0.25, 1.0)))


def test_report_folder_has_every_file_and_key(study, tmp_path):
    out = write_report(study, tmp_path / "rep")
    summary = json.loads((out / "summary.json").read_text())
    for name in EXPERIMENT_NAMES:
        r = summary["results"][name]
        assert r["trials"] == 6 and 0 <= r["hits"] <= 6 and r["hit_rate"] == r["hits"] / 6
        assert set(r["ball_direction_deg"]) >= {"mean", "std", "within_10"}
    assert {"noise", "seed", "hitting_configuration_deg"} <= set(summary)
    for point in ("t018", "goal"):
        assert summary["section2"][point]["axis_vs_umax_deg"] >= 0
    for plan in ("shaped", "baseline", "hit-config-only", "fig3"):
        assert (out / "plans" / f"{plan}.npz").stat().st_size > 1000
    for fig in FIGURES:
        png = (out / f"{fig}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    report = (out / "report.md").read_text()
    assert "50/50 (100 %)" in report and "10/50 (20 %)" in report  # the paper's numbers beside ours
    assert all(f"({fig}.png)" in report for fig in FIGURES)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary leftovers


def test_existing_report_is_kept_without_force(study, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    with pytest.raises(OSError, match="already exists"):
        write_report(study, out)
    assert (out / "mine.txt").read_text() == "keep me"
    write_report(study, out, force=True)
    assert not (out / "mine.txt").exists() and (out / "report.md").exists()


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--brake", "soon"], "unknown brake 'soon'"),
        (["--trials", "-3"], "`trials` must be an integer >= 1"),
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
    for out, match in ((afile, "is a file"), (afile / "sub", "is a file"), (tmp_path, "already exists")):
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


def test_reproduce_command_end_to_end(tmp_path):
    out = tmp_path / "rep"
    proc = subprocess.run(
        [sys.executable, "-m", "dynshape.cli", "reproduce", "--out", str(out), "--trials", "3", "--json"],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert Path(payload["out"]) == out and set(payload["results"]) == set(EXPERIMENT_NAMES)
    assert "[9/9]" in proc.stderr and (out / "report.md").exists()
