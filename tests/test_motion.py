"""The nominal-torque export shared by every trajectory."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import Q0_FIG3_DEG, QF_DEG, reference
from dynshape.motion import sample_motion


def _fig3():
    return ds.QuinticTrajectory.from_boundary(np.deg2rad(Q0_FIG3_DEG), np.deg2rad(QF_DEG), 0.3)


def test_tau_is_inverse_dynamics_at_the_samples():
    arm = reference()
    nt = sample_motion(arm, _fig3())
    assert nt.t.shape == (301,) and nt.tau.shape == (301, 3) and nt.n_steps == 300
    k = 123
    np.testing.assert_allclose(nt.tau[k], arm.inverse_dynamics(nt.q[k], nt.qd[k], nt.qdd[k]), atol=1e-12)
    np.testing.assert_allclose(nt.q[-1], np.deg2rad(QF_DEG), atol=1e-12)


def test_tau_hold_is_the_period_average():
    arm = reference()
    traj = _fig3()
    nt = sample_motion(arm, traj)
    k = 200
    fine = traj.evaluate(np.linspace(nt.t[k], nt.t[k + 1], 2001))
    taus = arm.inverse_dynamics_batch(fine.q, fine.qd, fine.qdd)
    np.testing.assert_allclose(nt.tau_hold[k], np.trapezoid(taus, fine.t, axis=0) / 1e-3, atol=1e-6)
    np.testing.assert_allclose(nt.tau_hold[-1], nt.tau[-1])


def test_a_trajectory_outside_the_joint_limits_is_refused():
    arm = reference()
    traj = ds.QuinticTrajectory.from_boundary(np.zeros(3), np.array([0.0, 3.0, 0.0]), 0.3)
    with pytest.raises(ds.InvalidInputError, match=r"joint2 reaches .* allowed"):
        sample_motion(arm, traj)


def test_joint_count_must_match():
    traj = ds.QuinticTrajectory.from_boundary(np.zeros(2), np.ones(2), 0.3)
    with pytest.raises(ds.InvalidInputError, match="2 joints, the arm has 3"):
        sample_motion(reference(), traj)
