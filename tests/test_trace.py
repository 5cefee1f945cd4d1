"""Path tracing (issue 25): the traced motion follows the path and keeps within the limits, checked by
Pinocchio's own kinematics and inverse dynamics and by a noise-free replay on the simulator; the shaped
trace puts u_max along a line's tangent where minimum-norm IK does not; the predicted cross-track spread
agrees with a small Monte Carlo; the path request and the command refuse bad input in one line."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

import dynshape as ds
from dynshape.cli import main
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.path import PathRequest
from dynshape.planning.arm_record import PlannedArm
from dynshape.planning.trace import PathTrace, trace_path
from dynshape.planning.trace_check import simulate_trace
from dynshape.simulation.monte_carlo import monte_carlo

LINE = PathRequest.line([0.3, -0.05], [0.3, 0.25], duration=0.5)
ARC = PathRequest.arc([0.15, 0.0], 0.1, np.deg2rad(45.0), np.deg2rad(225.0), duration=0.5)
NOISE = ds.GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)


@pytest.fixture(scope="module")
def arm():
    return ds.reference_arm()


@pytest.fixture(scope="module")
def shaped_line(arm):
    return trace_path(arm, LINE, None, method="shaped")


@pytest.mark.parametrize("path", [LINE, ARC], ids=["line", "arc"])
@pytest.mark.parametrize("method", ["shaped", "min-norm", "manipulability"])
def test_the_trace_follows_the_path_within_the_limits_by_pinocchio(arm, path, method):
    tr = trace_path(arm, path, None, method=method)
    model = arm.model
    data = model.createData()
    fid = model.getFrameId(arm.tip_frame)
    m = tr.nominal
    worst_tip, worst_tau = 0.0, 0.0
    for k in range(m.t.size):
        pin.framesForwardKinematics(model, data, m.q[k])
        tip = data.oMf[fid].translation[list(arm.task_axes)]
        worst_tip = max(worst_tip, float(np.linalg.norm(tip - path.evaluate(m.t[k])[0][0])))
        tau = pin.rnea(model, data, m.q[k], m.qd[k], m.qdd[k])
        worst_tau = max(worst_tau, float(np.max(np.abs(tau - m.tau[k]))))
        assert np.all(np.abs(tau) <= arm.torque_limits), (k, tau)
    assert worst_tip <= 1e-4 and tr.tracking_error <= 1e-4
    assert worst_tau < 1e-6 * np.max(arm.torque_limits)
    assert np.all(np.abs(m.qd) <= arm.velocity_limits) and arm.within_limits(m.q)
    # the velocities and accelerations are those of the positions (central differences)
    dt = m.control_period
    for x, dx in ((m.q, m.qd), (m.qd, m.qdd)):
        assert np.allclose((x[2:] - x[:-2]) / (2 * dt), dx[1:-1], rtol=0, atol=2e-3 * np.max(np.abs(dx)))
    assert np.allclose(m.qd[0], 0.0) and np.allclose(m.qd[-1], 0.0)  # rest to rest


def test_a_noise_free_replay_on_the_simulator_stays_on_the_path(arm, shaped_line):
    ens = monte_carlo(arm, shaped_line.nominal, None, trials=1, progress=False)
    assert np.max(np.linalg.norm(ens.position[0] - shaped_line.p, axis=1)) <= 1e-4


def test_shaped_puts_u_max_along_the_line_and_min_norm_does_not(arm, shaped_line):
    mn = trace_path(arm, LINE, None, method="min-norm")
    assert np.rad2deg(np.mean(shaped_line.alignment)) < 5.0
    assert np.rad2deg(np.mean(mn.alignment)) > 30.0


def test_the_predicted_cross_track_spread_agrees_with_a_monte_carlo(arm):
    tr = trace_path(arm, LINE, NOISE, method="min-norm")
    sim = simulate_trace(arm, tr, NOISE, trials=300, seed=3, progress=False)
    valid = tr.predicted_across > 0.1 * np.max(tr.predicted_across)
    ratio = tr.predicted_across[valid] / sim.std_across[valid]
    assert 0.85 < np.mean(ratio) < 1.15
    assert abs(np.max(tr.predicted_across) / np.max(sim.std_across) - 1) < 0.15
    assert np.max(sim.mean_across) < 0.3 * np.max(sim.std_across)  # no open-loop bias to speak of


def test_a_trace_file_round_trips(arm, tmp_path):
    tr = trace_path(arm, ARC, NOISE, method="min-norm")
    back = PathTrace.load(tr.save(tmp_path / "t.npz"))
    for name in ("t", "q", "qd", "qdd", "tau", "tau_hold"):
        assert np.array_equal(getattr(back.nominal, name), getattr(tr.nominal, name))
    assert np.array_equal(back.predicted_across, tr.predicted_across)
    assert back.path.kind == "arc" and back.path.length == pytest.approx(ARC.length)
    assert back.arm is not None and back.arm.build().joint_names == arm.joint_names
    # an arm with joint dynamics given by hand is recorded with them, as a plan records it
    geared = arm.with_joint_dynamics(armature=[0.01, 0.02, 0.003], damping=[0.1, 0.0, 0.0])
    again = PathTrace.load(dataclasses.replace(tr, arm=PlannedArm.of(geared)).save(tmp_path / "g.npz"))
    rebuilt = again.arm.build()
    assert np.array_equal(rebuilt.joint_armature, geared.joint_armature)
    assert np.array_equal(rebuilt.joint_damping, geared.joint_damping)


def test_a_spline_through_timed_points(arm, tmp_path):
    csv = tmp_path / "p.csv"
    s = np.linspace(0, 1, 7)
    pts = np.column_stack([0.3 + 0.03 * np.sin(np.pi * s), -0.05 + 0.3 * s])
    np.savetxt(csv, np.column_stack([0.5 * s, pts]), delimiter=",", header="t,x,y", comments="")
    path = PathRequest.from_csv(csv)
    assert path.timing == "times" and path.duration == pytest.approx(0.5)
    tr = trace_path(arm, path, None, method="shaped")
    assert tr.tracking_error <= 1e-4 and np.allclose(tr.p[[0, -1]], pts[[0, -1]], atol=1e-12)


@pytest.mark.parametrize("make, message", [
    (lambda: PathRequest.through([[0.3, 0.0]], duration=0.5), "at least 2 points"),
    (lambda: PathRequest.through([[0.3, 0.0], [0.4, 0.0], [0.3, 0.01]], duration=0.5), "kink"),
    (lambda: PathRequest.line([0.3, 0.0], [0.3, 0.0], duration=0.5), "two distinct ends"),
    (lambda: PathRequest.line([0.3, 0.0], [0.3, 0.1]), "timing"),
    (lambda: PathRequest.line([0.3, 0.0], [0.3, 0.1], duration=0.5, speed=1.0), "timing"),
    (lambda: PathRequest.arc([0.3, 0.0], 0.1, 0.0, 0.0, duration=0.5), "non-zero"),
    (lambda: PathRequest.arc([0.3, 0.0], -0.1, 0.0, 1.0, duration=0.5), "radius"),
])
def test_bad_paths_are_one_clear_line(make, message):
    with pytest.raises(InvalidInputError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def test_an_unreachable_or_too_fast_path_is_refused(arm):
    with pytest.raises(InvalidInputError, match="beyond its reach"):
        trace_path(arm, PathRequest.line([0.3, 0.0], [0.7, 0.0], duration=0.5))
    with pytest.raises(InfeasibleError, match="too fast"):
        trace_path(arm, PathRequest.line([0.3, -0.05], [0.3, 0.25], duration=0.05), method="min-norm")
    with pytest.raises(InvalidInputError, match="off the path"):
        trace_path(arm, PathRequest.line([0.3, -0.05], [0.3, 0.25], duration=0.5, start=[0.0, 0.5, 0.5]))


def test_the_command_traces_writes_and_reports(tmp_path, capsys):
    out, ros = tmp_path / "t.npz", tmp_path / "t.json"
    assert main(["trace", "--line", "0.3", "-0.05", "0.3", "0.25", "--duration", "0.5", "--method",
                 "min-norm", "--trials", "50", "--out", str(out), "--ros-json", str(ros), "--json",
                 "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["alignment_mean_deg"] > 30 and payload["trials"] == 50
    assert set(payload["cross_track_std_mm"]) == {"predicted", "simulated"}
    assert PathTrace.load(out).method == "min-norm"
    assert len(json.loads(ros.read_text())["points"]) == 501


@pytest.mark.parametrize("argv, message", [
    (["--duration", "0.5"], "give the path"),
    (["--line", "0.3", "0", "0.3", "0.1", "--arc", "0", "0", "0.1", "0", "90", "--duration", "0.5"],
     "one of"),
    (["--line", "0.3", "0", "0.3", "--duration", "0.5"], "--line needs 4 numbers"),
    (["--arc", "0.15", "0", "0.1", "45", "--duration", "0.5"], "--arc needs 5 numbers"),
    (["--line", "0.3", "0", "0.3", "0.1", "--duration", "0.5", "--trials", "1"], "--trials"),
    (["--line", "0.3", "0", "0.9", "0", "--duration", "0.5"], "beyond its reach"),
    (["--path", "missing.csv", "--duration", "0.5"], "not found"),
])
def test_the_command_refuses_bad_input_in_one_line(argv, message, capsys):
    trials = [] if "--trials" in argv else ["--trials", "0"]
    assert main(["trace", *argv, *trials, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("dynshape trace: error:")


def test_the_example_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "trace_path.py"
    proc = subprocess.run([sys.executable, str(example), "--trials", "20", "--out", str(tmp_path / "t.npz")],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert all(f"{m}: u_max" in proc.stdout for m in ("shaped", "min-norm", "manipulability"))
    assert PathTrace.load(tmp_path / "t.npz").method == "shaped"
