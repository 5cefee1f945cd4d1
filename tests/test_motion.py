"""The sampled motion shared by every trajectory: its torques, its windows and their concatenation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dynshape as ds
from arms import Q0_FIG3_DEG, QF_DEG, reference
from dynshape.motion import SampledMotion, sample_motion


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


# -- slicing and concatenation ------------------------------------------------------------------
def _motion(k: int = 12, n: int = 2, t0: float = 0.25, dt: float = 1e-3) -> SampledMotion:
    rng = np.random.default_rng(k * 7 + n)
    arrays = {name: rng.standard_normal((k, n)) for name in ("q", "qd", "qdd", "tau", "tau_hold")}
    return SampledMotion(t=t0 + dt * np.arange(k), control_period=dt, **arrays)


def _same(a: SampledMotion, b: SampledMotion) -> None:
    assert a.control_period == b.control_period
    for name in ("t", "q", "qd", "qdd", "tau", "tau_hold"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_window_is_the_samples_python_slices():
    m = _motion()
    w = m.window(3, 8)
    assert w.t.shape == (5,) and w.n == 2
    np.testing.assert_array_equal(w.t, m.t[3:8])
    np.testing.assert_array_equal(w.tau_hold, m.tau_hold[3:8])
    _same(m.window(0, -1), m.window(0, m.t.size - 1))
    _same(m.window(5), m.window(5, None))


def test_an_empty_window_and_a_float_index_are_refused():
    m = _motion()
    with pytest.raises(ds.InvalidInputError, match="holds no sample"):
        m.window(8, 3)
    with pytest.raises(ds.InvalidInputError, match="`stop` must be an integer"):
        m.window(0, 2.0)


def test_concatenate_refuses_grids_that_do_not_join():
    m = _motion()
    with pytest.raises(ds.InvalidInputError, match="grids join only one control period"):
        SampledMotion.concatenate(m.window(0, 4), m.window(5))  # a sample missing
    with pytest.raises(ds.InvalidInputError, match="grids join only one control period"):
        SampledMotion.concatenate(m.window(0, 4), m.window(3))  # a sample twice
    other = _motion(k=5, n=3, t0=float(m.t[4]))
    with pytest.raises(ds.InvalidInputError, match="3 joints, motion 0 2"):
        SampledMotion.concatenate(m.window(0, 4), other)
    slow = _motion(k=5, dt=2e-3, t0=float(m.t[3]) + 2e-3)
    with pytest.raises(ds.InvalidInputError, match="control period"):
        SampledMotion.concatenate(m.window(0, 4), slow)


@settings(max_examples=60, deadline=None)
@given(k=st.integers(2, 40), n=st.integers(1, 7), data=st.data())
def test_slicing_then_concatenating_gives_the_original_back(k, n, data):
    m = _motion(k=k, n=n, t0=data.draw(st.floats(-5.0, 5.0)))
    cuts = sorted(data.draw(st.lists(st.integers(1, k - 1), max_size=4, unique=True)))
    edges = [0, *cuts, k]
    parts = [m.window(a, b) for a, b in itertools.pairwise(edges)]
    _same(SampledMotion.concatenate(*parts), m)


def test_the_plan_coasts_from_its_own_window():
    plan = ds.plan_hit(reference(), (0.1, 0.45), (2.0, 0.0))
    coast = plan.coasting()
    h = plan.hit_index
    np.testing.assert_array_equal(coast.q[: h + 1], plan.q[: h + 1])
    np.testing.assert_array_equal(coast.tau_hold[:h], plan.tau_hold[:h])
    assert np.all(coast.tau_hold[h:] == 0.0)
