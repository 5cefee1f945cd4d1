"""The user's task (HitTask) and the task planner (plan_task, ShapedSwing): docs/design.md §8."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dynshape as ds
from arms import HIT_VELOCITY, TARGET, reference
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.planning import ShapedSwing, plan_task
from dynshape.task import DEFAULT_MIN_RUN_UP, HitTask

HARD = ds.GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)


@pytest.fixture(scope="module")
def shaped():
    return ds.plan_hit(reference(), TARGET, HIT_VELOCITY)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 8), st.floats(0.05, 1.0), st.integers(0, 2**31 - 1))
def test_shaped_swing_keeps_the_boundary_states_and_its_derivatives(knots, T, seed):
    rng = np.random.default_rng(seed)
    q0, qd0, qh, qdh, qddh = rng.normal(size=(5, 3))
    swing = ShapedSwing(q0=q0, qd0=qd0, q_hit=qh, qd_hit=qdh, qdd_hit=qddh, duration_s=T,
                        shape=rng.normal(size=(knots, 3)))
    ends = swing.evaluate([0.0, T])
    np.testing.assert_allclose(ends.q, [q0, qh], atol=1e-9)
    np.testing.assert_allclose(ends.qd, [qd0, qdh], atol=1e-7)
    np.testing.assert_allclose(ends.qdd, [np.zeros(3), qddh], atol=1e-5 / T)
    t = np.linspace(0.1, 0.9, 5) * T
    h = 1e-6 * T
    lo, mid, hi = swing.evaluate(t - h), swing.evaluate(t), swing.evaluate(t + h)
    scale = 1 + np.abs(mid.qd).max() + np.abs(mid.qdd).max() * T
    np.testing.assert_allclose((hi.q - lo.q) / (2 * h), mid.qd, atol=1e-5 * scale / T)
    np.testing.assert_allclose((hi.qd - lo.qd) / (2 * h), mid.qdd, atol=1e-4 * scale / T**2)


def test_a_task_is_checked_once_with_one_clear_error_per_bad_value():
    arm = reference()
    task = HitTask.for_arm(arm, TARGET, HIT_VELOCITY)
    assert task.run_up == DEFAULT_MIN_RUN_UP and task.duration_bounds is None and not task.constrained
    held = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, start=np.zeros(3), hit_time=0.3)
    assert held.run_up == 0.0 and held.duration_bounds == (0.3, 0.3) and held.constrained
    bad = [({"hit_time": 0.2, "hit_time_window": (0.1, 0.3)}, "once"),
           ({"hit_time_window": (0.3, 0.1)}, "earliest <= latest"),
           ({"start": [0.0, 0.0]}, "start"),
           ({"start": [4.0, 0.0, 0.0]}, "joint limits"),
           ({"start_velocity": [0.0, 0.0, 0.0]}, "needs `start`"),
           ({"hit_time": float("nan")}, "hit_time"),
           ({"hit_time": 50.0}, "longer than any hit"),
           ({"ball_velocity": [1.0]}, "ball_velocity"),
           ({"direction_tolerance": 4.0}, "180"),
           ({"min_run_up": -1.0}, "min_run_up")]
    for kwargs, words in bad:
        with pytest.raises(InvalidInputError, match=words):
            HitTask.for_arm(arm, TARGET, HIT_VELOCITY, **kwargs)
    with pytest.raises(InfeasibleError, match="outside the workspace"):
        HitTask.for_arm(arm, [2.0, 2.0], HIT_VELOCITY)


def test_the_task_planner_keeps_the_start_and_the_hit_time_and_beats_the_paper(shaped):
    arm = reference()
    T = round(shaped.swing_duration, 3)
    task = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, start=shaped.q[0], hit_time=T)
    plan = plan_task(arm, task, HARD, budget=150, paper=shaped)
    np.testing.assert_allclose(plan.q[0], shaped.q[0], atol=1e-12)
    np.testing.assert_allclose(plan.qd[0], 0.0, atol=1e-12)
    assert plan.t_hit == pytest.approx(T)
    assert plan.verify(arm).ok, plan.verify(arm).failures()
    choice = plan.robust
    paper = ds.predict_hit(arm, shaped, shaped.bat(arm), HARD)
    assert choice.predicted_success > paper.success_probability + 0.05
    assert choice.run_up == pytest.approx(
        np.linalg.norm(np.diff(plan.p[: plan.hit_index + 1], axis=0), axis=1).sum(), rel=1e-9)
    assert np.all(np.abs(plan.qd[: plan.hit_index + 1]) <= arm.velocity_limits)
    again = plan_task(arm, task, HARD, budget=150, paper=shaped)
    np.testing.assert_array_equal(again.q, plan.q)  # seeded: the same plan


def test_a_free_start_keeps_the_minimum_run_up():
    arm = reference()
    task = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, hit_time_window=(0.1, 0.3))
    plan = plan_task(arm, task, HARD, budget=40)
    assert plan.robust.run_up >= DEFAULT_MIN_RUN_UP - 1e-9
    assert 0.1 - 1e-9 <= plan.swing_duration <= 0.3 + 1e-9


def test_an_impossible_task_names_the_constraint_it_breaks(shaped):
    arm = reference()
    task = HitTask.for_arm(arm, TARGET, HIT_VELOCITY, start=shaped.q[0], hit_time=0.02)
    with pytest.raises(InfeasibleError, match=r"torque limits|velocity limits|joint limits"):
        plan_task(arm, task, HARD, budget=12, paper=shaped)


def test_plan_task_refuses_what_it_cannot_take(shaped):
    arm = reference()
    with pytest.raises(InvalidInputError, match="HitTask"):
        plan_task(arm, {"target": TARGET}, HARD)  # type: ignore[arg-type]
    task3 = HitTask(target=[0.1, 0.4, 0.2], velocity=[1.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="task coordinates"):
        plan_task(arm, task3, HARD)
    with pytest.raises(InvalidInputError, match="noise"):
        plan_task(arm, HitTask.for_arm(arm, TARGET, HIT_VELOCITY), None)  # type: ignore[arg-type]
