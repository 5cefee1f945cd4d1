"""The task planner's gradients from the base candidate's motion (planning/_task_grad.py) against
full evaluations of every difference."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import HIT_VELOCITY, TARGET, reference
from dynshape.analysis.bat import plan_bat
from dynshape.dynamics import Dynamics
from dynshape.planning import plan_task
from dynshape.planning import task_planner as tp
from dynshape.planning._task_eval import coefficients, swing_grid
from dynshape.planning._task_grad import _independent, _predict_all, evaluate, gradient
from dynshape.planning._task_local import constraint_values, differences
from dynshape.planning.verify import swing_clearance, swing_clearances
from dynshape.task import HitTask

HARD = ds.GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)


@pytest.fixture(scope="module")
def held():
    arm = reference()
    shaped = ds.plan_hit(arm, TARGET, HIT_VELOCITY)
    task = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    plan = plan_task(arm, task, HARD, budget=40, paper=shaped)
    return arm, task, plan


def test_one_batch_of_clearances_is_one_call_per_swing(held):
    arm, _, plan = held
    h = plan.hit_index
    bat = plan_bat(arm, plan.q[h], plan.hit_velocity, plan.target, hit_time=float(plan.t[h]))
    rng = np.random.default_rng(5)
    q = plan.q[: h + 1][None] + np.linspace(0, 0.05, 4)[:, None, None] * rng.normal(size=(4, 1, 3))
    qd_h = np.repeat(plan.qd[h][None], 4, axis=0)
    value, sound = swing_clearances(arm, plan.t[: h + 1], q, qd_h, h, bat)
    for j in range(4):
        assert (value[j], sound[j]) == swing_clearance(arm, plan.t[: h + 1], q[j], qd_h[j], h, bat)
    assert sound[0] and value[0] > 0


def test_the_redundant_differences_are_found():
    """Rows along others' (to 1e-6) are weighted sums of them; independent ones are evaluated."""
    rng = np.random.default_rng(6)
    basis = rng.normal(size=(5, 12))
    delta = np.vstack([basis, 2.0 * basis[1], -0.5 * basis[3] + 1e-7 * rng.normal(size=12), np.zeros(12)])
    chosen, weights = _independent(delta)
    assert chosen == [0, 2, 3, 4, 5]  # the larger of two parallel rows evaluated
    assert weights[1][0] == [5] and weights[1][1] == pytest.approx([0.5])
    among, w = weights[6]
    np.testing.assert_allclose(w @ delta[among], delta[6], rtol=0, atol=1e-6)
    assert w[among.index(3)] == pytest.approx(-0.5, rel=1e-5)
    assert weights[7] == ([], pytest.approx(np.zeros(0)))


def test_the_grids_batched_points_and_torques_are_its_single_swings():
    grid = swing_grid(57, 1e-3, 6)
    rng = np.random.default_rng(2)
    coeffs = rng.normal(size=(4, 11, 3))
    pts = grid.points(coeffs)
    dyn = Dynamics(reference())
    for j in range(4):
        one = grid.points(coeffs[j])
        np.testing.assert_allclose(pts[:, j], one, rtol=0, atol=1e-12)
        motion = grid.motion(dyn, coeffs[j])
        tau_all = dyn.inverse_dynamics(*one)
        tau, hold = grid.torques(np.stack([tau_all, tau_all]))
        np.testing.assert_allclose(tau[1], motion.tau, rtol=0, atol=1e-12)
        np.testing.assert_allclose(hold[1], motion.tau_hold, rtol=0, atol=1e-9)


def test_the_fast_differences_are_the_full_evaluations(held):
    """Every variable's difference of the success and of every constraint, batched and with the
    redundant ones as weighted sums, against the difference of two full evaluations (the same step):
    within 1 % of the largest."""
    arm, task, plan = held
    prob = tp._Problem(arm, task, HARD, 1e-3, tp.DEFAULT_KNOTS, (plan.swing_duration,) * 2)
    seed = {"q_hit": plan.robust.q_hit, "start": task.start, "duration": plan.swing_duration}
    x0 = prob.vector(qdd_hit=plan.robust.qdd_hit, shape=plan.robust.shape.ravel())
    at = evaluate(prob, x0, seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS)
    assert at is not None
    steps = np.full(x0.size, 1e-4)
    xs = [x0 + prob.scales(plan.swing_duration) * steps[i] * np.eye(x0.size)[i] for i in range(x0.size)]
    slow = differences(at.value, [constraint_values(prob, x, seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS)
                                  for x in xs], steps)
    best = prob.log.value
    before = len(prob.log.history)
    fast = differences(at.value, gradient(prob, xs, at, seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS, None, 100),
                       steps)
    assert slow is not None and fast is not None
    assert len(prob.log.history) - before == 23  # q_hit and the null velocity move C along one line each
    assert prob.log.value >= best
    assert gradient(prob, xs, at, seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS, None, 22) is None
    np.testing.assert_allclose(fast[0], slow[0], rtol=0, atol=1e-2 * np.abs(slow[0]).max())
    np.testing.assert_allclose(fast[1], slow[1], rtol=0, atol=1e-2 * np.abs(slow[1]).max())
    assert np.abs(slow[1]).max() > 0 and np.abs(slow[0]).max() > 0


def test_threaded_predictions_are_the_callers(held, monkeypatch):
    arm, task, plan = held
    prob = tp._Problem(arm, task, HARD, 1e-3, tp.DEFAULT_KNOTS, (plan.swing_duration,) * 2)
    seed = {"q_hit": plan.robust.q_hit, "start": task.start, "duration": plan.swing_duration}
    rng = np.random.default_rng(4)
    items = []
    for _ in range(6):
        x = prob.vector(qdd_hit=plan.robust.qdd_hit, shape=plan.robust.shape.ravel() + 0.01 * rng.normal(
            size=plan.robust.shape.size))
        at = evaluate(prob, x, seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS)
        items.append((at.nominal, at.bat))
    import dynshape.planning._task_grad as tg

    monkeypatch.setattr(tg, "THREADS", 1)
    one = _predict_all(prob, items)
    monkeypatch.setattr(tg, "THREADS", 2)
    two = _predict_all(prob, items)
    for a, b in zip(one, two, strict=True):
        assert a.success_probability == b.success_probability
        np.testing.assert_array_equal(a.errors.state_covariance, b.errors.state_covariance)


def test_coefficients_stack_matches_the_points_basis():
    c = coefficients(np.zeros(3), np.zeros(3), np.ones(3), np.ones(3), np.zeros(3), np.zeros((6, 3)))
    assert swing_grid(10, 1e-3, 6).points(c).shape == (3, 10 + 1 + 4 * 10, 3)


def test_the_thread_count_is_one_in_a_worker_or_when_set(monkeypatch):
    import multiprocessing

    import dynshape.planning._task_grad as tg

    monkeypatch.setattr(tg, "THREADS", 3)
    assert tg.threads() == 3
    monkeypatch.setattr(tg, "THREADS", None)
    monkeypatch.setattr(tg, "available_threads", lambda: 2)
    monkeypatch.setattr(tg.os, "getloadavg", lambda: (0.9, 0.0, 0.0))
    assert tg.threads() == 2
    monkeypatch.setattr(tg.os, "getloadavg", lambda: (1.6, 0.0, 0.0))  # no idle core
    assert tg.threads() == 1
    monkeypatch.setattr(tg.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())  # a pool's worker
    assert tg.threads() == 1


def test_the_search_runs_on_one_blas_thread_and_restores_the_counts():
    import scipy.optimize  # noqa: F401  (its OpenBLAS loaded)

    from dynshape.planning._task_blas import blas_threads, one_blas_thread

    before = blas_threads()
    if not before:
        pytest.skip("no OpenBLAS found in this process")
    with one_blas_thread():
        assert blas_threads() == [1] * len(before)
        with one_blas_thread():
            assert blas_threads() == [1] * len(before)
        assert blas_threads() == [1] * len(before)
    assert blas_threads() == before


def test_the_compiled_planar_projection_is_numpys():
    from dynshape.planning.ik import _bounded_newton, project_within_limits

    arm = reference()
    rng = np.random.default_rng(1)
    guesses = rng.uniform(arm.lower_limits, arm.upper_limits, size=(60, arm.n))
    q, ok = project_within_limits(arm, guesses, TARGET)
    q_np, ok_np = _bounded_newton(Dynamics(arm), guesses, np.asarray(TARGET, float), arm.lower_limits,
                                  arm.upper_limits, tol=1e-12, max_iterations=100)
    np.testing.assert_array_equal(ok, ok_np)
    assert ok.sum() > 20
    np.testing.assert_allclose(q[ok], q_np[ok], rtol=0, atol=1e-12)
    assert np.all(q >= arm.lower_limits) and np.all(q <= arm.upper_limits)


def test_the_batched_constraints_are_the_single_candidates_bit_for_bit(held):
    """A gradient's batch (_evaluate_all: limits and constraints over all candidates at once) gives each
    candidate's success and constraints exactly as its full evaluation does."""
    import dynshape.planning._task_grad as tg

    arm, task, plan = held
    prob = tp._Problem(arm, task, HARD, 1e-3, tp.DEFAULT_KNOTS, (plan.swing_duration,) * 2)
    seed = {"q_hit": plan.robust.q_hit, "start": task.start, "duration": plan.swing_duration}
    rng = np.random.default_rng(8)
    xs, points = [], []
    for k in range(3):
        shape = plan.robust.shape.ravel() + (0 if k == 0 else 0.02) * rng.normal(size=plan.robust.shape.size)
        xs.append(prob.vector(qdd_hit=plan.robust.qdd_hit, shape=shape))
        points.append(evaluate(prob, xs[-1], seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS))
    got = tg._evaluate_all(prob, xs, np.stack([p.coeffs for p in points]), points[0], seed, tp.CLEARANCE,
                           tp.HIT_MARGIN_SIGMAS)
    for point, value in zip(points, got, strict=True):
        assert value[0] == point.value[0]
        np.testing.assert_array_equal(value[1], point.value[1])
