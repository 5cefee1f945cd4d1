"""Hostile command lines (issue 13): bounds checked up front, failed checks are errors, one line, exit 2."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from dynshape.cli import main

SRC = str(Path(__file__).resolve().parents[1] / "src")
PLAN = ["plan", "--target", "0.1", "0.45"]


def _one_line(capsys, argv, match):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and match in err, err
    return err


@pytest.mark.parametrize(("argv", "match"), [
    ([*PLAN, "--velocity", "0.01", "0"], "at least 0.1 m/s"),
    ([*PLAN, "--velocity", "1e-6", "0"], "at least 0.1 m/s"),
    ([*PLAN, "--velocity", "2", "0", "--method", "random", "--seed", "-1"], "`seed` must be an integer >= 0"),
    ([*PLAN, "--velocity", "2", "0", "--gravity", "1e308", "0", "0"], "`gravity`"),
    (["singular", "--q-deg", "1e308", "0", "0"], "|q| <= 1000"),
    (["singular", "--q-deg", "10", "20", "30", "--horizon", "0.1", "--noise-variance", "1",
      "--noise-period", "1e300"], "--noise-period: `period` must be at most 1 s"),
    (["info", "--task-axes", ""], "--task-axes must be 1 to 3 letters"),
    (["info", "--urdf", "x.urdf", "--tip", ""], "--tip must name a frame"),
    (["reproduce", "--trials", "100000000", "--quiet"], "`trials` must be an integer from 1 to 1000000"),
    (["reproduce", "--seed", "-1", "--quiet"], "`seed` must be an integer >= 0"),
])
def test_bad_requests_are_refused_up_front(capsys, tmp_path, argv, match):
    if argv[0] == "plan":
        argv = [*argv, "--out", str(tmp_path / "p.npz")]
    if argv[0] == "reproduce":
        argv = [*argv, "--out", str(tmp_path / "rep")]
    _one_line(capsys, argv, match)
    assert list(tmp_path.iterdir()) == []


def test_a_plan_that_fails_its_checks_is_an_error_and_not_written(capsys, tmp_path):
    out = tmp_path / "p.npz"
    argv = ["plan", "--target", "0.3", "0.3", "--velocity", "0.1", "0", "--out", str(out)]
    err = _one_line(capsys, argv, "fails its own checks: alignment_mean ")
    assert re.search(r"alignment_mean [0-9.]+° > [0-9.]+° allowed", err), err  # the value and the limit
    assert not out.exists()
    assert main([*argv, "--allow-failed-checks"]) == 0
    assert "FAILED alignment_mean" in capsys.readouterr().out and out.exists()


def test_non_utf8_argument_is_one_line():
    code = "import sys; from dynshape.cli import main; sys.exit(main())"
    proc = subprocess.run([sys.executable, "-c", code, "info", "--urdf", "a.urdf", "--tip", b"\xff\xfe"],
                          env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"}, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "not valid UTF-8" in proc.stderr


def test_info_into_a_closed_pipe_is_quiet():
    code = "import sys; from dynshape.cli import main; sys.exit(main())"
    proc = subprocess.run(f"{sys.executable} -c '{code}' info | head -c 10 > /dev/null", shell=True,
                          env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"}, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == ""
