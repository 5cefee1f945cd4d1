"""The paper planner's compiled phase 1 refinement, phase 3 timing and phase 2 dense output (and, on
the UR5, phase 2's arc length and phase 3's spline) against their SciPy and NumPy paths, and the
reference plan against the one main planned before they were compiled
(tests/data/reference_plan_main.npz, written by main at the commit it records)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline, CubicSpline

import arms
from dynshape.dynamics import Dynamics
from dynshape.planning import _integrators, _timing_kernel, phase2, phase3, plan_hit
from dynshape.planning.ik import default_ik
from dynshape.planning.phase1 import _Objective
from dynshape.planning.settings import PlannerSettings
from dynshape.trajectory import CubicSplineTrajectory

STORED = Path(__file__).parent / "data" / "reference_plan_main.npz"
#: Both arms' paper plans as main 0971866 planned them (issue 27's baseline): t, q, qd, tau, tau_hold,
#: the hit sample, T, the chosen family and the families' alignment, keys prefixed by the arm.
PLANS = Path(__file__).parent / "data" / "paper_plans_main.npz"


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


def _relative(a, b):
    """Largest |a - b| relative to each column's largest |b|."""
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b).max(axis=0), 1e-300)))


@pytest.mark.parametrize("which", ["reference", "ur5"])
def test_the_plans_are_main_0971866s_to_1e9_relative(which, plan, ur5_plan):
    """Issue 27 point 3: a compiled rewrite may move the last digits, not more: the hit sample, T and
    the chosen family the same, q, qd, tau along the samples to 1e-9 relative (braking now starts from
    the exact hit state: about 1e-14 after the hit)."""
    main = np.load(PLANS)
    got = plan if which == "reference" else ur5_plan[1]
    assert got.hit_index == int(main[f"{which}_hit_index"])
    assert got.swing_duration == float(main[f"{which}_swing_duration"])
    assert got.details.chosen == int(main[f"{which}_chosen"])
    assert got.q.shape == main[f"{which}_q"].shape
    np.testing.assert_allclose(got.t, main[f"{which}_t"], rtol=1e-12, atol=0)
    for name in ("q", "qd", "tau", "tau_hold"):
        assert _relative(getattr(got, name), main[f"{which}_{name}"]) < 1e-9, name
    np.testing.assert_allclose(got.details.family_alignment, main[f"{which}_family_alignment"], rtol=1e-9)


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


@pytest.fixture(scope="module")
def ur5_plan():
    arm = arms.ur5()
    target = arm.position([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
    return arm, plan_hit(arm, target, 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2))


def test_path_arc_is_the_numpy_dense_output_and_positions(ur5_plan):
    """Phase 2's compiled arc length (general chains) against RK45's dense output in NumPy and the
    task points of ``Dynamics.position``."""
    arm, plan = ur5_plan
    dyn = Dynamics(arm)
    q0 = plan.details.reference.q[0]
    u_t = plan.hit_velocity / np.linalg.norm(plan.hit_velocity)
    settings = PlannerSettings.for_arm(arm)
    y0 = np.concatenate([q0, np.zeros(arm.n)])
    dense, t_end, _, arc = phase2._integrate_chain(
        dyn, y0, dyn.position(q0), u_t, settings.gain, np.asarray(settings.path_damping, float),
        settings.max_distance, 60.0, 1e-6, 1e-4)
    fine = np.linspace(0.0, t_end, 4000)
    pts = dyn.position(np.ascontiguousarray(dense(fine)[: arm.n].T))
    numpy_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    np.testing.assert_allclose(arc(fine), numpy_arc, rtol=1e-12, atol=1e-15)
    assert numpy_arc[-1] > 0.1


def test_task_terms_are_position_jacobian_and_u_max(ur5_plan):
    arm, plan = ur5_plan
    for dyn, q in ((Dynamics(arm), plan.details.reference.q), (Dynamics(arms.reference()), plan_hit(
            arms.reference(), arms.TARGET, arms.HIT_VELOCITY).details.reference.q)):
        p, jac, u = dyn.task_terms(q)
        assert np.array_equal(p, dyn.position(q)) and np.array_equal(jac, dyn.jacobian(q))
        assert np.array_equal(u, dyn.u_max(q)[0])


def test_chain_timing_is_scipys_spline_and_torque_check(ur5_plan):
    """Phase 3's compiled spline with the batched inverse dynamics (general chains) against the SciPy
    spline and ``torque_ratio``."""
    arm, plan = ur5_plan
    dyn = Dynamics(arm)
    swing = plan.details.swing
    shape = swing.via_times / swing.duration
    zero = np.zeros(arm.n)
    timing = phase3._compiled_timing(dyn, swing.via_q, zero, swing.qd_hit, 1e-3)
    assert timing is not None
    for steps in (round(swing.duration / 1e-3), 500, 120):
        times = steps * 1e-3 * shape
        slow = phase3.torque_ratio(dyn, CubicSplineTrajectory.through(times, swing.via_q, zero, swing.qd_hit),
                                   1e-3)
        np.testing.assert_allclose(timing(times, np.inf), slow, rtol=1e-10)


def test_the_timing_bound_stops_only_infeasible_durations(plan):
    """With a bound the planar timing may stop at the first excess: a duration within the limits
    gets its whole ratios (bit for bit), one beyond them ratios above 1 and at most the whole ones."""
    dyn = Dynamics(arms.reference())
    swing = plan.details.swing
    shape = swing.via_times / swing.duration
    timing = phase3._compiled_timing(dyn, swing.via_q, np.zeros(3), swing.qd_hit, 1e-3)
    best = round(swing.duration / 1e-3)
    for steps, feasible in ((best, True), (best + 40, True), (best - 1, False), (best - 60, False)):
        times = steps * 1e-3 * shape
        whole, bounded = timing(times, np.inf), timing(times, 1.0)
        assert (whole.max() <= 1.0) == feasible
        if feasible:
            assert np.array_equal(whole, bounded)
        else:
            assert 1.0 < bounded.max() <= whole.max() and np.all(bounded <= whole)


def test_the_plan_on_two_cores_is_the_plan_on_one(plan, ur5_plan, monkeypatch):
    """Phase 2's families and the braking on the helper thread give the one-core plan bit for bit."""
    from dynshape.planning import plan as plan_module

    ur5, two_ur5 = ur5_plan
    two = plan
    monkeypatch.setattr(plan_module, "available_threads", lambda: 1)
    one = plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)
    one_ur5 = plan_hit(ur5, two_ur5.target, two_ur5.hit_velocity)
    for a, b in ((one, two), (one_ur5, two_ur5)):
        for name in ("t", "q", "qd", "qdd", "tau", "tau_hold"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert np.array_equal(a.details.family_alignment, b.details.family_alignment)
        assert a.details.chosen == b.details.chosen


def test_braking_from_the_exact_hit_state_is_braking_from_the_last_sample(plan, ur5_plan):
    """The paper planner brakes from (q_hit, eq. (6)'s qd_h), started before the swing is timed; the
    same swing exported by ``plan_from_trajectory`` brakes from its sampled last state: the plans are
    the same up to the hit sample, bit for bit, and agree to rounding after it."""
    from dynshape.planning import plan_from_trajectory

    for arm, got in ((arms.reference(), plan), ur5_plan):
        again = plan_from_trajectory(arm, got.details.swing.trajectory, name="shaped", target=got.target,
                                     hit_velocity=got.hit_velocity)
        assert again.q.shape == got.q.shape and again.hit_index == got.hit_index
        np.testing.assert_array_equal(again.t, got.t)
        for name in ("q", "qd", "tau", "tau_hold"):
            assert _relative(getattr(again, name), getattr(got, name)) < 1e-12, name
        h = got.hit_index
        for name in ("q", "qd", "qdd", "tau", "p", "u_max", "alignment"):  # the swing's rows computed early
            np.testing.assert_array_equal(getattr(again, name)[: h + 1], getattr(got, name)[: h + 1])
        np.testing.assert_array_equal(again.tau_hold[:h], got.tau_hold[:h])


def test_the_chosen_paths_peak_ratio_is_phase_2s_own(plan, ur5_plan):
    """The planner takes the peak torque ratio of the chosen family's path only: the number a whole
    ``reference_path`` of that family gives, bit for bit."""
    for arm, got in ((arms.reference(), plan), ur5_plan):
        settings = PlannerSettings.for_arm(arm)
        u_t = got.hit_velocity / np.linalg.norm(got.hit_velocity)
        whole = phase2._reference_path(arm, got.details.reference.q[0], u_t, gain=settings.gain,
                                       damping=settings.path_damping, max_distance=settings.max_distance)
        assert got.details.reference.peak_torque_ratio == whole.peak_torque_ratio
        np.testing.assert_array_equal(got.details.reference.q, whole.q)


@pytest.mark.parametrize("case", ["horizontal", "vertical", "joint dynamics"])
def test_braking_kernel_is_the_helper_form_bit_for_bit(case):
    """The planar braking with its dynamics written out in the loop (no reference counting per helper
    call) against the same steps through the helpers: equal bit for bit, with gravity compensation
    (the vertical arm) and with joint friction and armature."""
    arm = {"horizontal": arms.reference, "vertical": arms.reference_vertical,
           "joint dynamics": lambda: arms.reference().with_joint_dynamics(
               damping=[0.05, 0.04, 0.02], friction=[0.3, 0.2, 0.1], armature=[0.01, 0.02, 0.005])}[case]()
    chain = Dynamics(arm).planar
    assert chain is not None
    settings = PlannerSettings.for_arm(arm)
    c_b = np.asarray(settings.brake_damping, dtype=float)
    q0, qd0 = np.array([0.3, 1.1, -0.6]), np.array([4.0, -6.0, 9.0])
    out = []
    for kernel in (_integrators.brake_rk4, _integrators.brake_rk4_reference):
        ys, hold = np.zeros((401, 6)), np.zeros((400, 3))
        rows = kernel(chain.table, chain.tip, chain.gravity, arm.has_gravity, q0, qd0, c_b, arm.torque_limits,
                      1e-3, 40, 0.02, 400, ys, hold)
        out.append((rows, ys, hold))
    assert out[0][0] == out[1][0] > 2
    np.testing.assert_array_equal(out[0][1], out[1][1])
    np.testing.assert_array_equal(out[0][2], out[1][2])


@pytest.mark.parametrize("case", ["reference", "joint dynamics"])
def test_path_kernel_is_the_helper_form_bit_for_bit(case):
    """Phase 2's planar RK4 with its derivative and events written out in the loop against the same
    steps through the helpers, to the event's step: equal bit for bit."""
    arm = arms.reference()
    if case != "reference":
        arm = arm.with_joint_dynamics(damping=[0.05, 0.04, 0.02], friction=[0.3, 0.2, 0.1],
                                      armature=[0.01, 0.02, 0.005])
    dyn = Dynamics(arm)
    chain = dyn.planar_u_max
    assert chain is not None
    settings = PlannerSettings.for_arm(arm)
    u_t = arms.HIT_VELOCITY / np.linalg.norm(arms.HIT_VELOCITY)
    from dynshape.planning.phase1 import hitting_configurations

    for family in hitting_configurations(arm, arms.TARGET, arms.HIT_VELOCITY).families:
        q0 = family.q
        out = []
        for kernel in (_integrators.path_rk4, _integrators.path_rk4_reference):
            ys, fs = np.zeros((30001, 6)), np.zeros((30001, 6))
            got = kernel(chain.table, chain.tip, chain.gravity, q0.copy(), dyn.position(q0), u_t,
                         settings.gain, np.asarray(settings.path_damping, float), settings.max_distance,
                         arm.lower_limits, arm.upper_limits, 2e-3, 30000, ys, fs)
            out.append((got, ys, fs))
        assert out[0][0] == out[1][0] and out[0][0][0] > 10
        np.testing.assert_array_equal(out[0][1], out[1][1])
        np.testing.assert_array_equal(out[0][2], out[1][2])
