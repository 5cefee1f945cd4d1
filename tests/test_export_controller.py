"""An exported plan that states its controller (``dynshape plan --ros-target``; planning/export_target.py).

The JSON and the CSV round trip bit for bit; Franka's effort is the held torque less gravity from
Pinocchio's rnea at zero velocity and acceleration (a model built here) and less the friction
compensation written out here; the rate flag against the rate computed here (and a torque ramp of
known slope); the 1 kHz hold flagged on a coarse plan, its shift reproduced by the MuJoCo engine on a
hold built here.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import arms
import dynshape as ds
from dynshape.cli import main
from dynshape.control import Controller
from dynshape.motion import SampledMotion
from dynshape.planning import HittingPlan, RosJointTrajectory, plan_hit
from dynshape.planning.export_target import (
    FRANKA_TORQUE_RATE,
    HOLD_TOLERANCE,
    export_target,
    hold_shift,
    read_export_csv,
    torque_rate,
)
from dynshape.simulation.monte_carlo import monte_carlo

FLAGS = ["--controller", "pd", "--kp", "1000", "300", "30", "--kd", "50", "15", "1.5", "--gain-scale", "0.1"]


@pytest.fixture(scope="module")
def shaped() -> HittingPlan:
    return plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """``dynshape plan`` with --ros-json, --csv, --ros-target jtc-pid and a PD controller."""
    d = tmp_path_factory.mktemp("export")
    argv = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", str(d / "p.npz"),
            "--ros-json", str(d / "p.json"), "--csv", str(d / "p.csv"), "--ros-target", "jtc-pid", *FLAGS,
            "--json"]
    return d, argv


def test_the_json_and_csv_round_trip_with_the_target_and_gains(exported, capsys):
    d, argv = exported
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    plan = HittingPlan.load(d / "p.npz")
    back = RosJointTrajectory.load(d / "p.json")
    np.testing.assert_array_equal(back.effort, plan.tau_hold)  # the feedforward, bit for bit
    np.testing.assert_array_equal(back.positions, plan.q)
    c = back.controller
    assert c["target"] == "jtc-pid" and c["command_interfaces"] == ["effort"] and c["effort"] == "tau_hold"
    assert list(c["gains"]) == list(plan.joint_names)
    for g, kp, kd in zip(c["gains"].values(), (1000, 300, 30), (50, 15, 1.5)):
        assert g == {"p": 0.1 * kp, "i": 0.0, "d": 0.1 * kd}
    assert c["controller"] == Controller.pd((1000, 300, 30), (50, 15, 1.5), gain_scale=0.1).describe()
    assert c["torque_rate_limit_nm_s"] is None and c["flags"] == []  # no limit for jtc-pid by default
    assert out["export"] == c and out["controller"]["label"] == c["controller"]
    # the message as read is the message as written
    assert RosJointTrajectory.from_message(back.to_message()).to_message() == back.to_message()
    cols, meta = read_export_csv(d / "p.csv")
    assert meta == c
    for j, name in enumerate(plan.joint_names):
        np.testing.assert_array_equal(cols[f"tau_hold_{name}"], plan.tau_hold[:, j])
        np.testing.assert_array_equal(cols[f"effort_{name}"], plan.tau_hold[:, j])
        np.testing.assert_array_equal(cols[f"q_{name}"], plan.q[:, j])
    np.testing.assert_array_equal(cols["t"], plan.t)


def test_without_a_target_the_files_are_as_before(shaped, tmp_path):
    plain = shaped.to_joint_trajectory()
    assert "controller" not in plain
    shaped.save_csv(tmp_path / "p.csv")
    cols, meta = read_export_csv(tmp_path / "p.csv")
    assert meta is None and "effort_joint1" not in cols
    np.testing.assert_array_equal(cols["tau_hold_joint1"], shaped.tau_hold[:, 0])


def _gravity(arm, q) -> np.ndarray:
    """g(q) = rnea(q, 0, 0) of a Pinocchio model built here from the arm's URDF and gravity."""
    model = pin.buildModelFromUrdf(str(arm.urdf_path))
    model.gravity.linear = np.asarray(arm.gravity, dtype=float)
    data = model.createData()
    zero = np.zeros(model.nv)
    return np.array([pin.rnea(model, data, qk, zero, zero) for qk in q])


def test_franka_effort_is_the_held_torque_less_gravity_and_friction():
    arm = arms.reference_vertical()
    plan = plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    g = _gravity(arm, plan.q)
    assert np.max(np.abs(g)) > 1.0  # gravity matters on this arm
    franka = export_target(arm, plan, "franka-fci", check_hold=False)
    np.testing.assert_allclose(franka.effort, plan.tau_hold - g, rtol=0, atol=1e-9)
    # with joint friction: its compensation b q' + f tanh(q'/0.1 rad/s) is removed too
    b, f = np.array([0.2, 0.1, 0.02]), np.array([0.5, 0.3, 0.1])
    rough = arm.with_joint_dynamics(damping=b, friction=f)
    removed = g + b * plan.qd + f * np.tanh(plan.qd / 0.1)
    np.testing.assert_allclose(export_target(rough, plan, "franka-fci", check_hold=False).effort,
                               plan.tau_hold - removed, rtol=0, atol=1e-9)
    for other in ("jtc-pid", "position-effort"):
        same = export_target(rough, plan, other, check_hold=False)
        np.testing.assert_array_equal(same.effort, plan.tau_hold)
    assert export_target(arm, plan, "position-effort", check_hold=False).summary(
        plan.joint_names)["command_interfaces"] == ["position", "effort"]


def test_the_rate_flag_is_the_largest_step_over_the_period(shaped):
    arm = arms.reference()
    rate = np.max(np.abs(np.diff(shaped.tau_hold, axis=0)), axis=0) / shaped.control_period
    np.testing.assert_allclose(torque_rate(shaped.tau_hold, shaped.control_period), rate, rtol=1e-15)
    just_above = export_target(arm, shaped, "jtc-pid", rate_limit=rate * (1 + 1e-9), check_hold=False)
    assert just_above.flags == () and just_above.warning() is None
    limit = rate * (1 + 1e-9)
    limit[1] = rate[1] * (1 - 1e-9)
    flagged = export_target(arm, shaped, "jtc-pid", rate_limit=limit, check_hold=False)
    assert len(flagged.flags) == 1 and "joint2" in flagged.flags[0] and "joint1" not in flagged.flags[0]
    # Franka's own limit by default: the paper's plan jumps to its braking torque at the hit
    franka = export_target(arm, shaped, "franka-fci", check_hold=False)
    np.testing.assert_array_equal(franka.rate_limit, np.full(3, FRANKA_TORQUE_RATE))
    assert franka.flags and "torque rate above the limit" in franka.flags[0]


def test_a_fast_torque_ramp_is_flagged_for_franka_and_a_slow_one_is_not():
    arm, h = arms.reference(), 1e-3
    t = h * np.arange(101)
    slope = np.array([1500.0, 400.0, 900.0])  # N m/s
    tau = np.outer(t, slope)
    zeros = np.zeros_like(tau)
    ramp = SampledMotion(t=t, q=zeros, qd=zeros, qdd=zeros, tau=tau, tau_hold=tau, control_period=h)

    class Ramp:  # what export_target reads of a plan without the hold check
        joint_names, nominal = arms.reference().joint_names, ramp

    fast = export_target(arm, Ramp(), "franka-fci", check_hold=False)  # gravity-free arm: effort = tau
    np.testing.assert_allclose(fast.rate, slope, rtol=1e-9)
    assert len(fast.flags) == 1 and "joint1 1500 > 1000" in fast.flags[0] and "joint3" not in fast.flags[0]
    slow = export_target(arm, Ramp(), "franka-fci", rate_limit=2000.0, check_hold=False)
    assert slow.flags == ()
    limited = Controller.pd([1.0] * 3, [1.0] * 3, torque_rate=800.0)  # the controller's own limit
    pd = export_target(arm, Ramp(), "jtc-pid", controller=limited, check_hold=False)
    assert "joint1 1500 > 800" in pd.flags[0] and "joint3 900 > 800" in pd.flags[0]


def test_a_coarse_plan_is_flagged_for_the_1khz_hold_and_mujoco_agrees():
    arm = arms.reference()
    fine = plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    coarse = plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, control_period=0.005)
    assert hold_shift(arm, fine) < 1e-4  # a 1 ms plan is its own 1 kHz hold
    flagged = export_target(arm, coarse, "jtc-pid")
    assert flagged.hold_shift > HOLD_TOLERANCE and any("zero-order hold" in f for f in flagged.flags)
    # the coarse plan's own hold hits its target: the shift is the 1 kHz resampling's
    own = monte_carlo(arm, coarse.nominal.window(0, coarse.hit_index + 1), None, trials=1, progress=False)
    own_miss = np.linalg.norm(own.position[0, -1] - coarse.target)
    assert own_miss < 0.2 * HOLD_TOLERANCE and flagged.hold_shift > 5 * own_miss
    # the same 1 kHz hold built here, in MuJoCo: the tip at the hit (a tick, 5 ms plan) as far off
    m = coarse.nominal.window(0, coarse.hit_index + 1)
    ticks = m.t[0] + 1e-3 * np.arange(round((m.t[-1] - m.t[0]) / 1e-3) + 2)
    tau = np.column_stack([np.interp(ticks, m.t, m.tau_hold[:, j]) for j in range(arm.n)])
    q0 = np.repeat(m.q[:1], ticks.size, axis=0)
    held = SampledMotion(t=ticks, q=q0, qd=np.repeat(m.qd[:1], ticks.size, axis=0), qdd=np.zeros_like(q0),
                         tau=tau, tau_hold=tau, control_period=1e-3)
    ens = monte_carlo(arm, held, None, trials=1, engine="mujoco", progress=False, q0=m.q[0], qd0=m.qd[0])
    k = int(np.argmin(np.abs(ticks - coarse.t_hit)))
    assert abs(ticks[k] - coarse.t_hit) < 1e-9
    mujoco_shift = np.linalg.norm(ens.position[0, k] - coarse.target)
    assert mujoco_shift == pytest.approx(flagged.hold_shift, abs=1e-6)


def test_cli_warns_once_on_stderr_and_writes_the_flags(tmp_path, capsys):
    argv = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", str(tmp_path / "p.npz"),
            "--ros-json", str(tmp_path / "p.json"), "--ros-target", "franka-fci"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "torque rate above the limit" in warnings[0]
    flags = RosJointTrajectory.load(tmp_path / "p.json").controller["flags"]
    assert flags and flags[0] in warnings[0] and "export for franka-fci" in out
    assert RosJointTrajectory.load(tmp_path / "p.json").controller["gains"] is None  # no controller given
    # --torque-rate-limit alone is the export's limit: above every rate, nothing flagged
    argv[argv.index("--ros-json") + 1] = str(tmp_path / "q.json")
    argv[argv.index("--out") + 1] = str(tmp_path / "q.npz")
    assert main([*argv, "--torque-rate-limit", "1e6"]) == 0
    assert "warning" not in capsys.readouterr().err
    c = RosJointTrajectory.load(tmp_path / "q.json").controller
    assert c["torque_rate_limit_nm_s"] == [1e6] * 3 and c["flags"] == []


def test_the_cli_offers_the_targets_there_are():
    from dynshape.cli.plan import ROS_TARGETS as OFFERED
    from dynshape.planning.export_target import ROS_TARGETS

    assert OFFERED == tuple(ROS_TARGETS)


def test_a_bad_target_or_controller_message_is_refused(tmp_path):
    with pytest.raises(ds.InvalidInputError, match="unknown ROS target 'ros1'"):
        export_target(arms.reference(), None, "ros1")
    (tmp_path / "bad.json").write_text(json.dumps({"joint_names": ["a"], "points": [
        {"positions": [0.0], "velocities": [0.0], "accelerations": [0.0], "effort": [0.0],
         "time_from_start": {"sec": 0, "nanosec": 0}}], "controller": {"gains": 1}}))
    with pytest.raises(ds.InvalidInputError, match="`controller` must be an object with a `target` string"):
        RosJointTrajectory.load(tmp_path / "bad.json")
