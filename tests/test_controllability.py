"""Output controllability: eq. (2) against the state space, J M^-1, and the paper's §II-B arm."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import dynshape as ds
from arms import ALL_ARMS, Q0_FIG3_DEG, QF_DEG, reference, reference_vertical
from dynshape.analysis import controllability_from_state_space

RAW = arrays(np.float64, 6, elements=st.floats(-1.0, 1.0))


def _q(arm: ds.Arm, raw: np.ndarray) -> np.ndarray:
    lo, hi = np.maximum(arm.lower_limits, -np.pi), np.minimum(arm.upper_limits, np.pi)
    return lo + (np.resize(raw, arm.n) + 1) / 2 * (hi - lo)


@pytest.mark.parametrize("name", list(ALL_ARMS))
@settings(max_examples=20, deadline=None)
@given(raw=RAW)
def test_eq2_equals_state_space_controllability(name, raw):
    arm = ALL_ARMS[name]()
    q = _q(arm, raw)
    n_eq2 = ds.output_controllability(arm, q)
    n_ss = controllability_from_state_space(ds.linearise(arm, q))
    assert n_eq2.shape == (arm.m, 2 * arm.n * arm.n)
    scale = np.abs(n_ss).max()
    np.testing.assert_allclose(n_eq2, n_ss, atol=1e-10 * scale)


def test_gravity_terms_enter_n():
    arm = reference_vertical()
    q = np.deg2rad(QF_DEG)
    n_mat = ds.output_controllability(arm, q)
    n = arm.n
    minv = np.linalg.inv(arm.mass_matrix(q))
    expected = arm.jacobian(q) @ (-minv @ arm.gravity_derivative(q)) @ minv
    np.testing.assert_allclose(n_mat[:, 3 * n : 4 * n], expected, atol=1e-12)
    assert np.abs(expected).max() > 1.0
    # the horizontal arm has the same first blocks and zero gravity blocks
    n_flat = ds.output_controllability(reference(), q)
    np.testing.assert_allclose(n_flat[:, n : 2 * n], n_mat[:, n : 2 * n])
    assert np.all(n_flat[:, 2 * n :] == 0) and np.all(n_flat[:, :n] == 0)


@settings(max_examples=30, deadline=None)
@given(raw=RAW)
def test_without_gravity_u_max_is_top_left_singular_vector_of_j_minv(raw):
    arm = reference()
    q = _q(arm, raw)
    jm = arm.jacobian(q) @ np.linalg.inv(arm.mass_matrix(q))
    u, s, _ = np.linalg.svd(jm)
    sd = ds.singular_directions(arm, q)
    np.testing.assert_allclose(sd.sigma, s, rtol=0, atol=1e-10 * s[0])
    assert abs(abs(sd.u_max @ u[:, 0]) - 1) < 1e-10
    assert np.isclose(np.linalg.norm(sd.u_max), 1.0)
    if s[1] > 1e-6 * s[0]:  # away from the straight-arm singularity
        assert np.isclose(sd.ratio, s[0] / s[1])


def test_batch_along_a_trajectory_matches_pointwise():
    arm = reference()
    traj = ds.QuinticTrajectory.from_boundary(np.deg2rad(Q0_FIG3_DEG), np.deg2rad(QF_DEG), 0.3)
    qs = traj.sample(0.01).q
    along = ds.singular_directions_along(arm, qs, continuous=True)
    assert along.u_max.shape == (len(qs), 2) and along.sigma.shape == (len(qs), 2)
    for k in (0, 7, len(qs) - 1):
        one = ds.singular_directions(arm, qs[k])
        np.testing.assert_allclose(abs(one.u_max @ along.u_max[k]), 1.0, atol=1e-12)
        np.testing.assert_allclose(one.sigma, along.sigma[k])
    # continuous signs: consecutive directions never flip
    assert np.all(np.sum(along.u_max[1:] * along.u_max[:-1], axis=1) > 0)


def test_axis_angle_is_sign_free():
    assert np.isclose(ds.axis_angle([1.0, 0.0], [-2.0, 0.0]), 0.0)
    assert np.isclose(ds.axis_angle([1.0, 1.0], [0.0, -3.0]), np.pi / 4)
    np.testing.assert_allclose(
        ds.axis_angle(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 0.0])), [0.0, np.pi / 2]
    )


def test_linearised_state_space_shapes():
    sys_ = ds.linearise(reference(), np.zeros(3))
    assert sys_.A.shape == (6, 6) and sys_.B.shape == (6, 3) and sys_.C.shape == (2, 6)
    with pytest.raises(ds.InvalidInputError):
        ds.LinearArm(A=np.zeros((6, 6)), B=np.zeros((6, 2)), C=np.zeros((2, 6)))


@settings(max_examples=50, deadline=None)
@given(theta=st.floats(0.0, np.pi / 2), phi=st.floats(-np.pi, np.pi), flip=st.booleans(),
       scale=st.floats(1e-3, 1e3))
def test_axis_angle_recovers_the_angle_down_to_tiny_values(theta, phi, flip, scale):
    u = np.array([np.cos(phi), np.sin(phi)])
    d = scale * np.array([np.cos(phi + theta), np.sin(phi + theta)]) * (-1 if flip else 1)
    assert abs(float(ds.axis_angle(u, d)) - theta) < 1e-12 + 1e-9 * theta


def test_axis_angle_resolves_angles_that_arccos_cannot():
    assert np.isclose(ds.axis_angle([1.0, 1e-10], [1.0, 0.0]), 1e-10, rtol=1e-6)
