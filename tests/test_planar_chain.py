"""The planar-chain closed forms against Pinocchio (and numpy's SVD for u_max)."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.dynamics import Dynamics, planar_chain
from dynshape.motion import sample_motion
from dynshape.trajectory import QuinticTrajectory


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(7)
    return tuple(rng.uniform(-3.0, 3.0, size=(40, 3)) for _ in range(3))


@pytest.mark.parametrize("name", ["reference", "reference_vertical"])
def test_closed_forms_equal_pinocchio(name, states):
    arm = arms.ALL_ARMS[name]()
    chain = planar_chain(arm)
    assert chain is not None
    q, qd, qdd = states
    np.testing.assert_allclose(chain.position(q), arm.position_batch(q), atol=1e-14)
    np.testing.assert_allclose(chain.jacobian(q), arm.jacobian_batch(q), atol=1e-14)
    mass = np.array([arm.mass_matrix(row) for row in q])
    np.testing.assert_allclose(chain.mass_matrix(q), mass, rtol=1e-13, atol=1e-14)
    tau = arm.inverse_dynamics_batch(q, qd, qdd)
    np.testing.assert_allclose(chain.inverse_dynamics(q, qd, qdd), tau, rtol=1e-12, atol=1e-12)
    # forward dynamics inverts inverse dynamics
    np.testing.assert_allclose(chain.forward_dynamics(q, qd, tau), qdd, rtol=1e-10, atol=1e-10)
    fd = np.array([arm.forward_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
    np.testing.assert_allclose(chain.forward_dynamics(q, qd, qdd), fd, rtol=1e-11, atol=1e-11)


def test_closed_form_u_max_equals_the_svd(states):
    arm = arms.reference()
    q = states[0]
    u, ratio = planar_chain(arm).u_max(q)
    ref = ds.singular_directions_along(arm, q)
    np.testing.assert_allclose(np.abs(np.sum(u * ref.u_max, axis=1)), 1.0, atol=1e-13)
    # sine of the angle between them, which arccos cannot resolve at this level
    sine = np.abs(u[:, 0] * ref.u_max[:, 1] - u[:, 1] * ref.u_max[:, 0])
    assert sine.max() < 1e-12
    np.testing.assert_allclose(ratio, ref.ratio, rtol=1e-10)
    # one sign convention: the largest-magnitude component is positive
    assert np.all(np.take_along_axis(u, np.argmax(np.abs(u), axis=1)[:, None], axis=1) > 0)
    np.testing.assert_array_equal(u, ds.dynamics.canonical_sign(u))
    np.testing.assert_allclose(u, ref.u_max, atol=1e-12)
    with pytest.raises(ds.InvalidInputError, match="in-plane gravity"):
        planar_chain(arms.reference_vertical()).u_max(q)


def test_other_arms_are_not_planar_chains_and_fall_back_to_pinocchio():
    ur5 = arms.ur5()
    assert planar_chain(ur5) is None
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, size=(5, ur5.n)) for _ in range(3))
    np.testing.assert_allclose(Dynamics(ur5).inverse_dynamics(q, qd, qdd),
                               ur5.inverse_dynamics_batch(q, qd, qdd), atol=1e-12)


def test_nominal_torque_is_the_arms_inverse_dynamics():
    arm = arms.reference_vertical()
    traj = QuinticTrajectory.from_boundary(np.deg2rad(arms.Q0_FIG3_DEG), np.deg2rad(arms.QF_DEG),
                                           0.3)
    nt = sample_motion(arm, traj)
    np.testing.assert_allclose(nt.tau, arm.inverse_dynamics_batch(nt.q, nt.qd, nt.qdd),
                               rtol=1e-12, atol=1e-11)
