"""The task planner's fast candidates and its gradient-based search (docs/guide/task.md)."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import HIT_VELOCITY, TARGET, reference
from dynshape.analysis.bat import plan_bat
from dynshape.dynamics import Dynamics
from dynshape.motion import sample_motion
from dynshape.planning import ShapedSwing, plan_task
from dynshape.planning import task_planner as tp
from dynshape.planning._task_eval import coefficients, swing_grid
from dynshape.planning._task_local import constraint_values
from dynshape.planning.verify import swing_clearance
from dynshape.task import HitTask

HARD = ds.GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)


@pytest.fixture(scope="module")
def shaped():
    return ds.plan_hit(reference(), TARGET, HIT_VELOCITY)


@pytest.mark.parametrize("steps", [4, 57, 390])
def test_the_swing_grid_samples_what_sample_motion_samples(steps):
    arm = reference()
    rng = np.random.default_rng(steps)
    c = coefficients(np.array([0.3, 2.5, -0.02]), 0.1 * rng.normal(size=3), np.array([0.5, 1.9, 0.3]),
                     rng.normal(size=3), 5 * rng.normal(size=3), 0.1 * rng.normal(size=(6, 3)))
    swing = ShapedSwing(q0=c[0], qd0=c[1], q_hit=c[2], qd_hit=c[3], qdd_hit=c[4], duration_s=steps * 1e-3,
                        shape=c[5:])
    slow = sample_motion(arm, swing, control_period=1e-3)
    fast = swing_grid(steps, 1e-3, 6).motion(Dynamics(arm), c)
    np.testing.assert_array_equal(fast.t, slow.t)
    for name in ("q", "qd", "qdd", "tau", "tau_hold"):
        scale = 1 + np.abs(getattr(slow, name)).max()
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=0, atol=1e-9 * scale,
                                   err_msg=name)


def test_the_clearance_on_compiled_task_points_is_the_arms(shaped):
    arm = reference()
    h = shaped.hit_index
    bat = plan_bat(arm, shaped.q[h], shaped.hit_velocity, shaped.target, hit_time=float(shaped.t[h]))
    args = (arm, shaped.t, shaped.q, shaped.qd[h], h, bat)
    gap, sound = swing_clearance(*args)
    fast_gap, fast_sound = swing_clearance(*args, position=Dynamics(arm).position)
    assert fast_sound == sound
    assert fast_gap == pytest.approx(gap, abs=1e-12)


def _held(shaped):
    arm = reference()
    task = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    return arm, task


def test_the_local_searchs_constraints_say_what_the_score_says(shaped):
    """g >= 0 exactly where the score finds no violation, on candidates around a plan, and the
    success it returns is the prediction's the score keeps."""
    arm, task = _held(shaped)
    plan = plan_task(arm, task, HARD, budget=40, paper=shaped)
    prob = tp._Problem(arm, task, HARD, 1e-3, tp.DEFAULT_KNOTS, (plan.swing_duration,) * 2)
    seed = {"q_hit": plan.robust.q_hit, "start": task.start, "duration": plan.swing_duration}
    x0 = prob.vector(qdd_hit=plan.robust.qdd_hit, shape=plan.robust.shape.ravel())
    rng = np.random.default_rng(3)
    agree = 0
    for k in range(8):
        x = x0 + (0 if k == 0 else 0.3) * prob.scales(plan.swing_duration) * rng.normal(size=x0.size)
        value = prob.score(x, seed)
        got = constraint_values(prob, x, seed, tp.CLEARANCE, tp.HIT_MARGIN_SIGMAS)
        if got is None:
            assert value <= -1.0
            continue
        success, g = got
        feasible = bool(np.all(g >= -1e-9))
        assert feasible == (value > -1.0), (k, value, g.min())
        if feasible:  # the same prediction: the score's success (its value less a tie-break) is it
            assert prob.log.history[-2][4] == pytest.approx(success, rel=1e-12)
            assert prob.log.history[-1][7] == pytest.approx(value, rel=1e-12)
        agree += 1
    assert agree >= 4


def test_the_gradient_search_beats_the_derivative_free_one_in_the_same_budget(shaped, monkeypatch):
    """SLSQP (the default on a planar arm) against CMA-ES (SOLVER = "cma"), 200 predictions each on
    the held task: seeded, a plan within the limits, and a higher predicted success."""
    arm, task = _held(shaped)
    assert tp.solver_for(arm) == "slsqp"
    fast = plan_task(arm, task, HARD, budget=200, paper=shaped)
    assert fast.verify(arm).ok, fast.verify(arm).failures()
    np.testing.assert_array_equal(plan_task(arm, task, HARD, budget=200, paper=shaped).q, fast.q)
    monkeypatch.setattr(tp, "SOLVER", "cma")
    slow = plan_task(arm, task, HARD, budget=200, paper=shaped)
    assert fast.robust.predicted_success > slow.robust.predicted_success
    assert fast.robust.history.shape[0] <= 200


def test_the_default_budget_follows_the_task(shaped):
    arm, task = _held(shaped)
    assert tp.default_budget(arm, task) == tp.DEFAULT_BUDGET
    free = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, start=shaped.q[0], hit_time_window=(0.1, 0.39))
    assert tp.default_budget(arm, free) == tp.default_budget(arm) == tp.DEFAULT_BUDGET_WINDOW


def test_the_candidates_coasting_is_coast_after_bit_for_bit():
    """planning/_task_eval.coasted (no input checks) against motion.coast_after."""
    from dynshape.motion import coast_after
    from dynshape.planning._task_eval import coasted

    rng = np.random.default_rng(4)
    c = coefficients(np.array([0.3, 2.5, -0.02]), np.zeros(3), np.array([0.5, 1.9, 0.3]), rng.normal(size=3),
                     rng.normal(size=3), 0.1 * rng.normal(size=(6, 3)))
    swing = swing_grid(57, 1e-3, 6).motion(Dynamics(reference()), c)
    fast, slow = coasted(swing), coast_after(swing)
    for name in ("t", "q", "qd", "qdd", "tau", "tau_hold"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert (fast.control_period, fast.tracked) == (slow.control_period, slow.tracked)
