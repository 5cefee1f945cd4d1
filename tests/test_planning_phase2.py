"""Phase 2: the reference path traced backwards from the hitting configuration."""

from __future__ import annotations

import re

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.planning import hitting_configurations, reference_path


@pytest.fixture(scope="module")
def families():
    return hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).families


@pytest.fixture(scope="module")
def path(families):
    elbow_down = min(families, key=lambda f: f.parameter)  # theta_1 near 19 deg
    return reference_path(arms.reference(), elbow_down.q, arms.HIT_VELOCITY)


def test_path_starts_at_rest_on_target_and_leaves_along_minus_u_t(path):
    arm = arms.reference()
    assert np.linalg.norm(path.p[0] - arms.TARGET) < 1e-12
    assert np.all(path.qd[0] == 0)
    first = path.p[1] - path.p[0]
    u_t = arms.HIT_VELOCITY / np.linalg.norm(arms.HIT_VELOCITY)
    assert first @ u_t < 0  # the force is -k_s u_t: it moves away from the hitting direction
    # from rest the task point accelerates along -J M^-1 J^T u_t, which is not u_t itself
    q0 = path.q[0]
    jac = arm.jacobian(q0)
    accel = -jac @ np.linalg.solve(arm.mass_matrix(q0), jac.T @ u_t)
    assert np.rad2deg(ds.axis_angle(first, accel)) < 2.0  # a 1.1 mm chord of a curving path
    assert np.rad2deg(ds.axis_angle(accel, u_t)) > 1.0
    # the stored positions are the arm's (independent forward kinematics)
    np.testing.assert_allclose(arm.position_batch(path.q), path.p, atol=1e-12)


def test_path_stops_beyond_the_papers_distance(path):
    assert path.stop_reason == "distance"
    dist = np.linalg.norm(path.p - arms.TARGET, axis=1)
    assert dist[-1] == pytest.approx(0.42, abs=1e-6)
    assert np.all(dist[:-1] <= 0.42 + 1e-9)
    assert path.length > 0.42  # the arc is a little longer than the chord
    np.testing.assert_allclose(np.diff(path.s), path.length / (path.s.size - 1), rtol=1e-9)
    assert arms.reference().within_limits(path.q)


def test_u_max_follows_the_path(path):
    arm = arms.reference()
    u = ds.singular_directions_along(arm, path.q[::40]).u_max
    # the angle from the cross product: arccos (axis_angle) cannot resolve below ~1.5e-8 rad
    sine = np.abs(u[:, 0] * path.u_max[::40, 1] - u[:, 1] * path.u_max[::40, 0])
    assert np.all(np.arcsin(np.minimum(sine, 1.0)) < 1e-9)
    # tangent from the positions alone, independent of the stored velocities
    tangent = np.gradient(path.p, path.s, axis=0)
    ang = np.rad2deg(ds.axis_angle(path.u_max[1:-1], tangent[1:-1]))
    assert ang.mean() < 5.0
    assert np.nanmean(np.rad2deg(path.alignment)) == pytest.approx(ang.mean(), abs=0.1)


def test_the_two_families_give_very_different_paths(families):
    arm = arms.reference()
    means = [np.rad2deg(reference_path(arm, f.q, arms.HIT_VELOCITY).mean_alignment)
             for f in families]
    assert min(means) < 5.0 < max(means)


def test_configuration_at_distance_interpolates_the_path(path):
    q = path.configuration_at([0.0, path.s[17], path.length])
    np.testing.assert_allclose(q, path.q[[0, 17, -1]], atol=1e-12)
    mid = path.configuration_at(0.5 * (path.s[100] + path.s[101]))[0]
    assert np.linalg.norm(mid - 0.5 * (path.q[100] + path.q[101])) < 1e-4


def test_path_stops_at_a_joint_limit(tmp_path, families):
    text = ds.reference_urdf_path().read_text()
    # joint2 limited to +-110 deg: the elbow-down path (joint2 93 -> 140 deg) runs into it
    text = re.sub(r'(<joint name="joint2".*?<limit lower=")[^"]+(" upper=")[^"]+',
                  r"\g<1>-1.9198621771937625\g<2>1.9198621771937625", text, flags=re.S)
    urdf = tmp_path / "narrow.urdf"
    urdf.write_text(text)
    arm = ds.Arm(urdf, "tip", task_axes=(0, 1), gravity=(0, 0, 0))
    q_hit = min(families, key=lambda f: f.parameter).q
    path = reference_path(arm, q_hit, arms.HIT_VELOCITY)
    assert path.stop_reason == "joint limit joint2"
    assert path.q[-1, 1] == pytest.approx(np.deg2rad(110.0), abs=1e-6)
    assert np.linalg.norm(path.p[-1] - arms.TARGET) < 0.42


def test_bad_parameters_are_rejected(families):
    arm = arms.reference()
    with pytest.raises(ds.InvalidInputError, match="gain"):
        reference_path(arm, families[0].q, arms.HIT_VELOCITY, gain=0.0)
    with pytest.raises(ds.InvalidInputError, match="damping"):
        reference_path(arm, families[0].q, arms.HIT_VELOCITY, damping=(0.0, 0.2))
