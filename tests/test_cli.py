"""The command line: JSON shapes, readable text, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from arms import QF_DEG, TARGET, UR5_URDF, example_robot_data_urdf
from dynshape.cli import main


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json(capsys):
    code, out, _ = _run(capsys, "info", "--json")
    assert code == 0
    info = json.loads(out)
    assert [j["name"] for j in info["joints"]] == ["joint1", "joint2", "joint3"]
    np.testing.assert_allclose(info["mass_matrix_diagonal_max"], [1.88, 0.2, 0.024], atol=5e-4)
    assert info["joints"][2]["torque_limit"] == pytest.approx(6.3)


def test_info_text_names_the_inertia_maxima(capsys):
    code, out, _ = _run(capsys, "info")
    assert code == 0 and "1.880, 0.200, 0.024" in out and "joint3" in out


def test_info_on_a_third_party_urdf(capsys):
    urdf = str(example_robot_data_urdf(UR5_URDF))
    code, out, _ = _run(capsys, "info", "--urdf", urdf, "--tip", "tool0", "--json")
    assert code == 0 and len(json.loads(out)["joints"]) == 6


def test_singular_json(capsys):
    code, out, _ = _run(capsys, "singular", "--q-deg", *map(str, QF_DEG), "--json")
    assert code == 0
    res = json.loads(out)
    assert set(res) >= {"sigma", "u_max", "position"}
    np.testing.assert_allclose(res["position"], TARGET, atol=1e-4)
    assert np.isclose(np.linalg.norm(res["u_max"]), 1.0)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["singular", "--q-deg", "1", "2"], "needs 3 values, one per joint"),
        (["singular", "--q-deg", "1", "nan", "2"], "finite"),
        (["info", "--urdf", "/no/such.urdf", "--tip", "x"], "not found"),
        (["info", "--urdf", "PLACEHOLDER", "--tip", "nope"], "unknown task frame 'nope'"),
        (["info", "--task-axes", "xq"], "--task-axes"),
        (["reproduce", "--threads", "0", "--out", "PLACEHOLDER_OUT"],
         "`threads` must be an integer from 1 to 256"),
        (["study", "--target", "0.1", "0.45", "--velocity", "2", "0", "--threads", "0",
          "--out", "PLACEHOLDER_OUT"], "`threads` must be an integer from 1 to 256"),
    ],
)
def test_errors_are_one_line_and_exit_2(capsys, tmp_path, argv, match):
    argv = [str(example_robot_data_urdf(UR5_URDF)) if a == "PLACEHOLDER" else a for a in argv]
    argv = [str(tmp_path / "out") if a == "PLACEHOLDER_OUT" else a for a in argv]
    code, out, err = _run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and match in err and "Traceback" not in err


def test_console_script_runs_without_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "dynshape.cli", "singular", "--q-deg", "0", "0"],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "error:" in proc.stderr
