"""The paper planner's compiled phase 1 refinement, phase 3 timing and phase 2 dense output against
their SciPy paths, and the reference plan against the one main planned before they were compiled
(tests/data/reference_plan_main.npz, written by main at the commit it records)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline, CubicSpline

import arms
from dynshape.dynamics import Dynamics
from dynshape.planning import _integrators, _timing_kernel, phase3, plan_hit
from dynshape.planning.ik import default_ik
from dynshape.planning.phase1 import _Objective
from dynshape.trajectory import CubicSplineTrajectory

STORED = Path(__file__).parent / "data" / "reference_plan_main.npz"


@pytest.fixture(scope="module")
def plan():
    return plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


def test_the_plan_is_mains_to_1e9_rad(plan):
    main = np.load(STORED)
    assert plan.q.shape == main["q"].shape and plan.hit_index == int(main["hit_index"])
    assert plan.swing_duration == float(main["swing_duration"])
    assert plan.details.swing.timing_evaluations == int(main["timing_evaluations"])
    assert plan.details.phase1.evaluations == int(main["evaluations"])
    assert plan.details.chosen == int(main["chosen"])
    families = [f.q for f in plan.details.phase1.families]
    np.testing.assert_allclose(families, main["family_q"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(plan.details.reference.q, main["reference_q"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(plan.q, main["q"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(plan.qd, main["qd"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(plan.tau, main["tau"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(plan.tau_hold, main["tau_hold"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(plan.details.swing.peak_ratio, main["peak_ratio"], rtol=1e-12)
    np.testing.assert_allclose(plan.details.family_alignment, main["family_alignment"], rtol=1e-9)


def test_phase1_refinement_takes_scipys_steps():
    arm = arms.reference()
    u_t = arms.HIT_VELOCITY / np.linalg.norm(arms.HIT_VELOCITY)
    ik = default_ik(arm, arms.TARGET)
    fast = _Objective(arm, ik, u_t)
    slow = _Objective(arm, ik, u_t)
    assert fast._compiled is not None
    slow._compiled = None  # the SciPy minimiser over the NumPy closed form
    for lo, hi, branch in ((-0.4, 0.4, 0), (0.5, 0.6, 1), (-3.0, 3.0, 0), (1.2, 1.25, 1)):
        r1, q1, d1 = fast.refine(lo, hi, branch, np.zeros(3))
        r2, q2, d2 = slow.refine(lo, hi, branch, np.zeros(3))
        assert r1 == pytest.approx(r2, abs=1e-12)
        if np.isfinite(d2):
            np.testing.assert_allclose(q1, q2, rtol=0, atol=1e-12)
            assert d1 == pytest.approx(d2, rel=1e-9, abs=1e-14)
        else:
            assert not np.isfinite(d1)
    assert fast.count == slow.count  # the same number of evaluations


def test_timing_kernel_is_scipys_spline_and_torque_check(plan):
    arm = arms.reference()
    dyn = Dynamics(arm)
    swing = plan.details.swing
    shape = swing.via_times / swing.duration
    timing = phase3._compiled_timing(dyn, swing.via_q, np.zeros(3), swing.qd_hit, 1e-3)
    for steps in (150, 391, 700):
        times = steps * 1e-3 * shape
        spline = CubicSpline(times, swing.via_q, bc_type=((1, np.zeros(3)), (1, swing.qd_hit)))
        coeffs = np.empty_like(spline.c)
        _timing_kernel.clamped_spline(times, swing.via_q, np.zeros(3), swing.qd_hit, coeffs)
        np.testing.assert_allclose(coeffs, spline.c, rtol=1e-10, atol=1e-9 * np.abs(spline.c).max())
        slow = phase3.torque_ratio(dyn, CubicSplineTrajectory.through(times, swing.via_q, np.zeros(3),
                                                                      swing.qd_hit), 1e-3)
        np.testing.assert_allclose(timing(times, np.inf), slow, rtol=1e-11)


def test_hermite_dense_is_scipys():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.1, 1.0, 12))
    y, f = rng.normal(size=(12, 4)), rng.normal(size=(12, 4))
    t = np.concatenate([np.linspace(x[0], x[-1], 301), x, rng.uniform(x[0], x[-1], 50)])
    out = np.empty((t.size, 4))
    _integrators.hermite_dense(x, y, f, t, out)
    np.testing.assert_allclose(out, CubicHermiteSpline(x, y, f)(t), rtol=1e-13, atol=1e-13)
