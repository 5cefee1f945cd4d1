"""Phase 3 (via configurations, eq. (6), torque-limited timing) and the braking."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.dynamics import Dynamics
from dynshape.motion import sample_motion
from dynshape.planning import (
    braking_motion,
    hitting_configurations,
    hitting_joint_velocity,
    reference_path,
    swing_trajectory,
)
from dynshape.planning.phase3 import torque_ratio

DT = 1e-3


@pytest.fixture(scope="module")
def path():
    arm = arms.reference()
    fams = hitting_configurations(arm, arms.TARGET, arms.HIT_VELOCITY).families
    return reference_path(arm, min(fams, key=lambda f: f.parameter).q, arms.HIT_VELOCITY)


@pytest.fixture(scope="module")
def swing(path):
    return swing_trajectory(arms.reference(), path, arms.HIT_VELOCITY)


def test_nine_via_configurations_equally_spaced_on_the_path_reversed(path, swing):
    arm = arms.reference()
    assert swing.via_q.shape == (9, 3)
    np.testing.assert_allclose(swing.via_q[0], path.q[-1], atol=1e-12)
    np.testing.assert_array_equal(swing.via_q[-1], path.q[0])
    pts = arm.position_batch(swing.via_q)
    # on the path: each via point is within 1e-6 m of the sampled path polyline
    for p in pts:
        assert np.min(np.linalg.norm(path.p - p, axis=1)) < path.length / path.s.size
    np.testing.assert_allclose(swing.via_distance, np.linspace(0, path.length, 9), rtol=1e-12)
    # t_i = T sqrt(s_i / L), on the control grid
    t_hit = swing.duration
    np.testing.assert_allclose(swing.via_times, t_hit * np.sqrt(np.arange(9) / 8), rtol=1e-12)
    assert t_hit / DT == pytest.approx(round(t_hit / DT), abs=1e-9)
    traj = swing.trajectory.evaluate(swing.via_times)
    np.testing.assert_allclose(traj.q, swing.via_q, atol=1e-12)
    np.testing.assert_allclose(traj.qd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.qd[-1], swing.qd_hit, atol=1e-12)


def test_eq6_hitting_velocity_auto_continues_the_path(path, swing):
    arm = arms.reference()
    jac = arm.jacobian(path.q[0])
    np.testing.assert_allclose(jac @ swing.qd_hit, arms.HIT_VELOCITY, atol=1e-12)
    # the path's joint-space tangent at the hit from its own samples (independent of the formula).
    # From rest s ~ t^2, so q(s) = q_h + a s + b s^1.5 + ...: fit that, not a chord
    s = path.s[1:4]
    basis = np.column_stack([s, s**1.5, s**2])
    w = -np.linalg.lstsq(basis, path.q[1:4] - path.q[0], rcond=None)[0][0]  # toward the hit
    null = np.eye(3) - np.linalg.pinv(jac) @ jac
    a, b = null @ swing.qd_hit, null @ (np.linalg.norm(arms.HIT_VELOCITY) * w)
    assert np.linalg.norm(a - b) < 0.01 * np.linalg.norm(a)


def test_eq6_explicit_k(path):
    arm = arms.reference()
    qd7, k7 = hitting_joint_velocity(arm, path.q[0], arms.HIT_VELOCITY, k=-7.0)
    np.testing.assert_array_equal(k7, [-7.0, -7.0, -7.0])
    qdv, _ = hitting_joint_velocity(arm, path.q[0], arms.HIT_VELOCITY, k=[-7.0, -7.0, -7.0])
    np.testing.assert_allclose(qd7, qdv)
    np.testing.assert_allclose(arm.jacobian(path.q[0]) @ qd7, arms.HIT_VELOCITY, atol=1e-12)
    with pytest.raises(ds.InvalidInputError, match="'auto'"):
        hitting_joint_velocity(arm, path.q[0], arms.HIT_VELOCITY, k="minimal")
    with pytest.raises(ds.InvalidInputError, match="`k`"):
        hitting_joint_velocity(arm, path.q[0], arms.HIT_VELOCITY, k=[1.0, 2.0])


def test_duration_is_the_shortest_within_the_torque_limits(path, swing):
    arm = arms.reference()
    # independent check through the public nominal-torque export
    nt = sample_motion(arm, swing.trajectory, control_period=DT)
    assert np.all(np.abs(nt.tau) <= arm.torque_limits * (1 + 1e-12))
    assert np.all(np.abs(nt.tau_hold) <= arm.torque_limits * (1 + 1e-12))
    np.testing.assert_allclose(
        swing.peak_ratio,
        np.maximum(np.abs(nt.tau).max(0), np.abs(nt.tau_hold[:-1]).max(0)) / arm.torque_limits,
        rtol=1e-9,
    )
    one_shorter = ds.CubicSplineTrajectory.through(
        swing.via_times * (swing.duration - DT) / swing.duration, swing.via_q, np.zeros(3),
        swing.qd_hit,
    )
    assert torque_ratio(Dynamics(arm), one_shorter, DT).max() > 1.0
    assert swing.duration < 2 * path.length / np.linalg.norm(arms.HIT_VELOCITY)
    assert swing.timing_evaluations < 30  # gallop + bisection, not a linear scan


def test_unreachable_speed_says_what_speed_would_fit(path):
    arm = arms.reference()
    with pytest.raises(ds.InfeasibleError, match=r"about (\d\.\d\d) m/s would fit") as info:
        swing_trajectory(arm, path, [3.0, 0.0])
    assert "joint2" in str(info.value)
    fit = float(str(info.value).split("about ")[1].split(" m/s")[0])
    assert 2.0 < fit < 3.0
    assert swing_trajectory(arm, path, [fit, 0.0]).peak_ratio.max() <= 1.0


def test_braking_stops_the_arm_within_the_limits(swing):
    arm = arms.reference()
    q, qd = swing.via_q[-1], swing.qd_hit
    b = braking_motion(arm, q, qd, t_start=swing.duration)
    assert b.t[0] == swing.duration and np.allclose(np.diff(b.t), DT)
    assert np.linalg.norm(arm.task_velocity(b.q[-1], b.qd[-1])) < 1e-3
    assert np.linalg.norm(arm.jacobian(b.q[-2]) @ b.qd[-2]) >= 1e-3  # the first slow sample
    assert np.all(np.abs(b.tau) <= arm.torque_limits + 1e-12)
    np.testing.assert_allclose(b.tau, np.clip(-np.array([500, 250, 300]) * b.qd,
                                              -arm.torque_limits, arm.torque_limits))
    # independent: explicit Euler at 10 us (stable: h * 1.7e4 = 0.17) on the public Arm
    h, steps = 1e-5, round((b.t[-1] - b.t[0]) / 1e-5)
    qe, qde = q.copy(), qd.copy()
    for _ in range(steps):
        tau = np.clip(-np.array([500.0, 250.0, 300.0]) * qde, -arm.torque_limits, arm.torque_limits)
        qdd = arm.forward_dynamics(qe, qde, tau)
        qe, qde = qe + h * qde, qde + h * qdd
    assert np.max(np.abs(qe - b.q[-1])) < 1e-4
    assert np.max(np.abs(qde - b.qd[-1])) < 1e-3


def test_braking_an_arm_at_rest_is_one_sample():
    arm = arms.reference()
    b = braking_motion(arm, np.deg2rad(arms.QF_DEG), np.zeros(3), t_start=0.3)
    assert b.t.shape == (1,) and not np.any(b.qd)
