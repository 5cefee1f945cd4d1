"""The planner's compiled planar-chain path against its Pinocchio/SciPy path on the reference arm."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape.dynamics.batched as batched
from dynshape.dynamics import Dynamics
from dynshape.planning import plan_hit
from dynshape.planning.braking import braking_motion
from dynshape.planning.phase2 import reference_path


@pytest.fixture
def pinocchio_only(monkeypatch):
    """Every arm looks like a general arm: the planner uses Pinocchio, RK45 and Radau."""
    monkeypatch.setattr(batched, "planar_chain", lambda arm: None)


@pytest.fixture(scope="module")
def fast_plan():
    return plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


def test_the_fast_path_is_used_on_the_reference_arm():
    kern = Dynamics(arms.reference())
    assert kern.planar is not None and kern.planar_u_max is not None
    vertical = Dynamics(arms.reference_vertical())
    assert vertical.planar is not None and vertical.planar_u_max is None  # gravity enters u_max
    assert Dynamics(arms.ur5()).planar is None


def test_plan_agrees_with_the_pinocchio_path(fast_plan, pinocchio_only):
    arm = arms.reference()
    assert Dynamics(arm).planar is None
    slow = plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    fast = fast_plan
    assert fast.t.shape == slow.t.shape and fast.swing_duration == slow.swing_duration
    assert fast.details.chosen == slow.details.chosen
    # phase 1's minimiser is flat to rounding near its optimum: configurations agree to ~1e-8 rad
    np.testing.assert_allclose(fast.details.phase1.families[fast.details.chosen].q,
                               slow.details.phase1.families[slow.details.chosen].q, atol=1e-7)
    np.testing.assert_allclose(fast.details.family_alignment, slow.details.family_alignment,
                               atol=1e-7)
    hit = fast.hit_index
    np.testing.assert_allclose(fast.q[: hit + 1], slow.q[: hit + 1], atol=1e-7)
    np.testing.assert_allclose(fast.tau[: hit + 1], slow.tau[: hit + 1], rtol=1e-5, atol=1e-5)
    # braking: sub-stepped RK4 against Radau (rtol 1e-6) and its quadrature of a kinked torque
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-6)
    np.testing.assert_allclose(fast.tau_hold, slow.tau_hold, rtol=0, atol=5e-3)
    for key in ("mean", "max"):
        assert fast.alignment_stats[key] == pytest.approx(slow.alignment_stats[key], abs=1e-7)
    np.testing.assert_allclose(fast.peak_torque_ratio, slow.peak_torque_ratio, atol=1e-6)


def test_phase2_rk4_agrees_with_tight_rk45(fast_plan, pinocchio_only):
    arm = arms.reference()
    q_hit = fast_plan.details.reference.q[0]
    slow = reference_path(arm, q_hit, arms.HIT_VELOCITY, rtol=1e-12)
    fast = fast_plan.details.reference
    assert fast.stop_reason == slow.stop_reason
    assert fast.length == pytest.approx(slow.length, abs=1e-12)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-10)
    np.testing.assert_allclose(fast.qd, slow.qd, atol=1e-9)
    np.testing.assert_allclose(fast.alignment[1:], slow.alignment[1:], atol=1e-9)


def test_braking_agrees_with_radau(fast_plan, pinocchio_only):
    arm = arms.reference()
    hit = fast_plan.hit_index
    q, qd = fast_plan.q[hit], fast_plan.qd[hit]
    slow = braking_motion(arm, q, qd)  # Radau; the fast plan's braking rows start at the hit
    assert fast_plan.q[hit:].shape == slow.q.shape
    np.testing.assert_allclose(fast_plan.q[hit:], slow.q, atol=1e-8)
    np.testing.assert_allclose(fast_plan.qd[hit:], slow.qd, atol=1e-6)
    np.testing.assert_allclose(fast_plan.tau_hold[hit:], slow.tau_hold, atol=5e-3)
