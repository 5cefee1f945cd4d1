"""The planner's compiled general-chain path against its Pinocchio/SciPy path on the UR5."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape.dynamics.batched as batched
from dynshape.dynamics import Dynamics
from dynshape.errors import ModelError
from dynshape.planning import ik, plan_hit


def _no_chain(arm):
    raise ModelError("test: no compiled chain")


@pytest.fixture
def pinocchio_only(monkeypatch):
    """The UR5 looks like an arm without the compiled chain: Pinocchio, RK45, Radau, NumPy IK."""
    monkeypatch.setattr(batched, "chain_parameters", _no_chain)


def _request():
    arm = arms.ur5()
    return arm, arm.position([0.0, -1.5, 2.0, -0.5, 0.0, 0.0]), 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)


@pytest.fixture(scope="module")
def fast_plan():
    return plan_hit(*_request())


def test_the_compiled_chain_is_used_on_the_ur5():
    dyn = Dynamics(arms.ur5())
    assert dyn.chain is not None and dyn.chain_table is not None


def test_plan_agrees_with_the_pinocchio_path(fast_plan, pinocchio_only):
    arm, target, v = _request()
    assert Dynamics(arm).chain_table is None
    slow = plan_hit(arm, target, v)
    fast = fast_plan
    assert fast.t.shape == slow.t.shape and fast.swing_duration == slow.swing_duration
    assert fast.details.chosen == slow.details.chosen
    assert fast.details.reference.stop_reason == slow.details.reference.stop_reason
    # phase 1's descent stops within its tolerance (1e-3 sin(eps)): configurations agree to ~1e-8
    np.testing.assert_allclose(fast.details.reference.q[0], slow.details.reference.q[0], atol=1e-7)
    # phase 2 takes RK45's steps: the paths agree to the hitting configuration's difference
    np.testing.assert_allclose(fast.details.reference.q, slow.details.reference.q, atol=1e-7)
    hit = fast.hit_index
    np.testing.assert_allclose(fast.q[: hit + 1], slow.q[: hit + 1], atol=1e-7)
    np.testing.assert_allclose(fast.tau[: hit + 1], slow.tau[: hit + 1], rtol=1e-5, atol=1e-5)
    # braking: sub-stepped RK4 against Radau (rtol 1e-6) and its quadrature of a kinked torque
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-6)
    np.testing.assert_allclose(fast.tau_hold, slow.tau_hold, rtol=0, atol=0.05)
    np.testing.assert_allclose(fast.peak_torque_ratio, slow.peak_torque_ratio, atol=1e-6)
    assert fast.verify(arm).ok


def test_bounded_newton_agrees_with_numpy():
    arm, target, _ = _request()
    rng = np.random.default_rng(3)
    q = np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0]) + rng.uniform(-0.5, 0.5, size=(40, arm.n))
    fixed = np.zeros(arm.n, dtype=bool)
    fixed[2] = True
    for mask in (None, fixed):
        a, ok_a = ik._bounded_newton(Dynamics(arm), q, target, arm.lower_limits, arm.upper_limits,
                                     tol=1e-12, max_iterations=60, fixed=mask)
        b, ok_b = ik._bounded_newton(Dynamics(arm, compiled=False), q, target, arm.lower_limits,
                                     arm.upper_limits, tol=1e-12, max_iterations=60, fixed=mask)
        assert ok_a.sum() > 10 and np.array_equal(ok_a, ok_b)
        np.testing.assert_allclose(a[ok_a], b[ok_b], atol=1e-9)


def test_compiled_inverse_dynamics_agrees_with_pinocchio():
    for arm in (arms.ur5(), arms.panda()):
        rng = np.random.default_rng(4)
        q, qd, qdd = (rng.normal(size=(70, arm.n)) for _ in range(3))
        np.testing.assert_allclose(Dynamics(arm).inverse_dynamics(q, qd, qdd),
                                   Dynamics(arm, compiled=False).inverse_dynamics(q, qd, qdd),
                                   rtol=0, atol=1e-10)
