"""The comparison trajectories of docs/design.md §4: fig3, baseline, hit-config-only."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.planning import COMPARISONS, HittingPlan, comparison_plan, plan_hit


@pytest.fixture(scope="module")
def shaped():
    return plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


@pytest.fixture(scope="module")
def plans(shaped):
    return {name: comparison_plan(arms.reference(), name, shaped) for name in COMPARISONS}


def test_fig3_is_the_papers_rest_to_rest_quintic(plans):
    arm = arms.reference()
    p = plans["fig3"]
    np.testing.assert_allclose(np.rad2deg(p.q[0]), arms.Q0_FIG3_DEG, atol=1e-12)
    np.testing.assert_allclose(np.rad2deg(p.q[p.hit_index]), arms.QF_DEG, atol=1e-9)
    assert p.t_hit == pytest.approx(0.3) and p.t.size == 301  # already at rest: no braking
    assert np.all(p.qd[[0, -1]] == pytest.approx(0.0, abs=1e-12))
    assert np.linalg.norm(p.target - arms.TARGET) < 2e-5  # q_f as printed maps onto p_h
    np.testing.assert_allclose(p.target, arm.position(np.deg2rad(arms.QF_DEG)))


def test_baseline_starts_like_the_shaped_plan_and_hits_at_q_f(shaped, plans):
    arm = arms.reference()
    p = plans["baseline"]
    h = p.hit_index
    np.testing.assert_allclose(p.q[0], shaped.q[0], atol=1e-12)
    assert p.t_hit == shaped.t_hit
    assert np.max(np.abs(np.rad2deg(p.q[h]) - arms.QF_DEG)) < 0.01  # q_f moved onto p_h
    assert np.linalg.norm(arm.position(p.q[h]) - arms.TARGET) < 1e-12
    np.testing.assert_allclose(p.qd[h], np.linalg.pinv(arm.jacobian(p.q[h])) @ arms.HIT_VELOCITY,
                               atol=1e-9)
    np.testing.assert_allclose(arm.jacobian(p.q[h]) @ p.qd[h], arms.HIT_VELOCITY, atol=1e-9)
    assert p.verify(arm).ok
    # without dynamics shaping u_max is far from the path, and at the hit it is q_f's 59 deg
    assert np.rad2deg(p.alignment_stats["mean"]) > 5 * np.rad2deg(shaped.alignment_stats["mean"])
    assert np.rad2deg(p.alignment_stats["at_hit"]) == pytest.approx(59.08, abs=0.05)


def test_hit_config_only_goes_straight_to_the_shaped_hit(shaped, plans):
    arm = arms.reference()
    p = plans["hit-config-only"]
    h = p.hit_index
    np.testing.assert_allclose(p.q[0], shaped.q[0], atol=1e-12)
    np.testing.assert_allclose(p.q[h], shaped.q[shaped.hit_index], atol=1e-12)
    np.testing.assert_allclose(p.qd[h], shaped.qd[shaped.hit_index], atol=1e-9)
    assert p.verify(arm).ok
    assert p.alignment_stats["mean"] > shaped.alignment_stats["mean"]
    assert np.rad2deg(p.alignment_stats["at_hit"]) < 1e-3


def test_every_comparison_exports_like_the_shaped_plan(plans, tmp_path):
    arm = arms.reference()
    for name, plan in plans.items():
        assert plan.details is None and plan.name == name
        back = HittingPlan.load(plan.save(tmp_path / f"{name}.npz"))
        np.testing.assert_array_equal(back.tau_hold, plan.tau_hold)
        assert back.details is None
        np.testing.assert_allclose(plan.tau, arm.inverse_dynamics_batch(plan.q, plan.qd, plan.qdd),
                                   atol=1e-9)
        assert np.allclose(np.diff(plan.t), plan.control_period)
        nominal = plan.nominal
        assert nominal.n_steps == plan.t.size - 1


def test_unknown_comparison_lists_the_names(shaped):
    with pytest.raises(ds.InvalidInputError, match="fig3, baseline, hit-config-only"):
        comparison_plan(arms.reference(), "straight", shaped)
