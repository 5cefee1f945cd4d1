"""Joint trajectories: boundary conditions, derivatives, via points and errors."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds


def _fd(traj, t, h=1e-6):
    a, b = traj.evaluate([t - h]), traj.evaluate([t + h])
    return (b.q - a.q)[0] / (2 * h), (b.qd - a.qd)[0] / (2 * h)


def test_quintic_meets_all_boundary_conditions():
    q0, qf = np.array([0.1, -0.2]), np.array([1.0, 0.5])
    v1, a1 = np.array([2.0, -1.0]), np.array([5.0, 0.0])
    traj = ds.QuinticTrajectory.from_boundary(q0, qf, 0.4, qdf=v1, qddf=a1, t_start=0.1)
    s = traj.evaluate([0.1, 0.5])
    np.testing.assert_allclose(s.q, [q0, qf], atol=1e-12)
    np.testing.assert_allclose(s.qd, [[0, 0], v1], atol=1e-10)
    np.testing.assert_allclose(s.qdd, [[0, 0], a1], atol=1e-8)
    mid = traj.evaluate([0.3])
    vel, acc = _fd(traj, 0.3)
    np.testing.assert_allclose(mid.qd[0], vel, atol=1e-6)
    np.testing.assert_allclose(mid.qdd[0], acc, atol=1e-4)


def test_clamped_spline_passes_through_via_points():
    times = np.array([0.0, 0.1, 0.25, 0.3])
    via = np.array([[0.0, 0.0], [0.2, 0.1], [0.5, 0.4], [0.6, 0.45]])
    v1 = np.array([1.5, 0.8])
    traj = ds.CubicSplineTrajectory.through(times, via, np.zeros(2), v1)
    s = traj.evaluate(times)
    np.testing.assert_allclose(s.q, via, atol=1e-12)
    np.testing.assert_allclose(s.qd[0], 0, atol=1e-12)
    np.testing.assert_allclose(s.qd[-1], v1, atol=1e-12)
    vel, _ = _fd(traj, 0.17)
    np.testing.assert_allclose(traj.evaluate([0.17]).qd[0], vel, atol=1e-6)
    assert traj.duration == pytest.approx(0.3)


def test_sampling_grid_includes_both_ends():
    traj = ds.QuinticTrajectory.from_boundary(np.zeros(1), np.ones(1), 0.3)
    s = traj.sample(1e-3)
    assert len(s.t) == 301 and s.t[0] == 0 and np.isclose(s.t[-1], 0.3)


def test_sampled_and_concatenated_trajectories_join():
    a = ds.QuinticTrajectory.from_boundary(np.zeros(2), np.ones(2), 0.2, qdf=np.ones(2))
    t = np.linspace(0.2, 0.3, 11)
    q = 1 + (t - 0.2)[:, None] * np.ones((1, 2))
    b = ds.SampledTrajectory(t=t, q=q, qd=np.ones_like(q), qdd=np.zeros_like(q))
    both = ds.ConcatenatedTrajectory.of([a, b])
    s = both.evaluate([0.1, 0.2, 0.25])
    np.testing.assert_allclose(s.q[0], a.evaluate([0.1]).q[0])
    np.testing.assert_allclose(s.q[2], [1.05, 1.05], atol=1e-12)
    assert both.t_end == pytest.approx(0.3)
    with pytest.raises(ds.InvalidInputError, match="must join"):
        ds.ConcatenatedTrajectory.of([b, a])


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: ds.QuinticTrajectory.from_boundary([0, 0], [1], 1.0), r"`qf` must have shape"),
        (lambda: ds.QuinticTrajectory.from_boundary([0], [1], -1.0), "`duration` must be > 0"),
        (lambda: ds.QuinticTrajectory.from_boundary([np.nan], [1], 1.0), "finite"),
        (lambda: ds.CubicSplineTrajectory.through([0, 0], [[0], [1]], [0], [0]), "strictly increasing"),
    ],
)
def test_bad_trajectory_input(build, match):
    with pytest.raises(ds.InvalidInputError, match=match):
        build()


def test_evaluation_outside_the_domain_is_an_error():
    traj = ds.QuinticTrajectory.from_boundary(np.zeros(1), np.ones(1), 0.3)
    with pytest.raises(ds.InvalidInputError, match=r"must lie in \[0, 0.3\]"):
        traj.evaluate([0.5])
