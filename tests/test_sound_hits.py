"""A sound hit (docs/design.md §8): only a first contact by the bat's front is a hit, in the fast
evaluator on both engines' trials and in MuJoCo's own contact; the moving ball in the evaluator, the
MuJoCo scene and the prediction."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import HIT_VELOCITY, TARGET, reference
from dynshape.experiments.contact import mujoco_contact, mujoco_verdict
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome, outcome_stats
from dynshape.experiments.scene import add_bat_and_ball
from dynshape.planning import comparison_plan, plan_from_trajectory, plan_hit
from dynshape.simulation.mujoco_engine import MujocoEngine

#: The default reading of the paper's noise (sigma^2 = 16 every 0.1 ms).
NOISE = ds.GaussianWhiteNoise([16.0] * 3, period=1e-4)


@pytest.fixture(scope="module")
def shaped():
    return plan_hit(reference(), TARGET, HIT_VELOCITY)


def _swing_from(arm, shaped, along_u: float, name: str):
    """A quintic from rest with the task point ``along_u`` [m] from the ball along the hitting
    direction to the shaped plan's hitting state, in 0.3 s: from in front of the ball (along_u > 0)
    it swings back through the ball (its back face first), then forward into it."""
    h = shaped.hit_index
    q_h, qd_h = shaped.q[h], shaped.qd[h]
    u = shaped.hit_velocity / np.linalg.norm(shaped.hit_velocity)
    q0 = q_h + np.linalg.pinv(arm.jacobian(q_h)) @ (along_u * u)
    swing = ds.QuinticTrajectory.from_boundary(q0, q_h, 0.3, qdf=qd_h)
    return plan_from_trajectory(arm, swing, name=name, target=shaped.target, hit_velocity=shaped.hit_velocity)


@pytest.fixture(scope="module")
def unsound(shaped):
    arm = reference()
    return {"brush": _swing_from(arm, shaped, 0.04, "brush"),  # passes the ball from behind first
            "on-ball": _swing_from(arm, shaped, -0.002, "on-ball")}  # starts with the ball on its face


@pytest.mark.parametrize("name", ["brush", "on-ball"])
def test_a_swing_that_touches_the_ball_first_from_behind_or_starts_on_it_is_a_foul(shaped, unsound, name):
    arm, plan = reference(), unsound[name]
    geo = plan.bat(arm)
    # noise-free: the evaluator finds the touch; verify's clearance fails
    _, clean = coasting_outcome(arm, plan, geo, None, mc=MonteCarloSettings(trials=1))
    assert not clean.hit[0] and clean.foul[0]
    check = plan.verify(arm)["clearance"]
    assert not check.passed and check.value == 0.0
    # noisy trials: fouls in the numba engine, the MuJoCo engine and MuJoCo's own contact
    for engine in ("numba", "mujoco"):
        mc = MonteCarloSettings(trials=8, seed=1, engine=engine)
        _, out = coasting_outcome(arm, plan, geo, NOISE, mc=mc)
        assert out.hits == 0 and out.fouls == 8, engine
        stats = outcome_stats(out)
        assert stats["fouls"] == 8 and stats["success"] == 0 and stats["contact_rate"] == 0.0
    scene = MujocoEngine(arm, scene=lambda spec: add_bat_and_ball(spec, arm, geo))
    ens, _ = coasting_outcome(arm, plan, geo, NOISE, mc=MonteCarloSettings(trials=8, seed=1, engine=scene))
    hit, foul, angle = mujoco_verdict(arm, geo, ens, scene)
    assert not hit.any() and foul.all() and np.isnan(angle).all()
    # the prediction says what it cannot judge
    pred = ds.predict_hit(arm, plan, geo, NOISE)
    assert not pred.valid
    assert any(("starts on the ball" if name == "on-ball" else "early touch") in f for f in pred.flags)


def test_the_reference_plans_keep_their_hits_and_their_clearance(shaped):
    arm = reference()
    others = [comparison_plan(arm, name, shaped) for name in ("baseline", "hit-config-only")]
    for plan in (shaped, *others):
        geo = plan.bat(arm)
        _, out = coasting_outcome(arm, plan, geo, None, mc=MonteCarloSettings(trials=1))
        assert out.hit[0] and not out.foul[0], plan.name
        check = plan.verify(arm)["clearance"]
        assert check.passed and check.value > 0.05, (plan.name, check)  # the swings start far from the ball


def test_success_needs_a_hit_within_the_tolerance(shaped):
    arm = reference()
    geo = shaped.bat(arm)
    _, out = coasting_outcome(arm, shaped, geo, NOISE, mc=MonteCarloSettings(trials=200, seed=2))
    wide, narrow = out.success(np.pi), out.success(np.deg2rad(1.0))
    np.testing.assert_array_equal(wide, out.hit)
    assert narrow.sum() < wide.sum() and not (narrow & ~out.hit).any()
    stats = outcome_stats(out)
    assert stats["success"] == int(out.success(np.deg2rad(10.0)).sum())
    assert stats["success_rate"] == pytest.approx(stats["success"] / 200)
    with pytest.raises(ds.InvalidInputError, match="tolerance"):
        out.success(0.0)


def test_a_moving_ball_is_predicted_as_simulated_and_as_mujoco_sees_it(shaped):
    """1 m/s across the swing, the ball at the target at the nominal hit."""
    arm = reference()
    u = shaped.hit_velocity / np.linalg.norm(shaped.hit_velocity)
    v_b = np.array([-u[1], u[0]])
    geo = shaped.bat(arm, ball_velocity=v_b)
    assert geo.moving and geo.hit_time == shaped.t_hit
    np.testing.assert_allclose(geo.ball_at(shaped.t_hit), shaped.target)
    # noise-free: still a hit (the ball is at the target when the bat is)
    _, clean = coasting_outcome(arm, shaped, geo, None, mc=MonteCarloSettings(trials=1))
    assert clean.hit[0]
    trials = 1000
    mc = MonteCarloSettings(trials=trials, seed=5)
    _, out = coasting_outcome(arm, shaped, geo, NOISE, mc=mc)
    pred = ds.predict_hit(arm, shaped, geo, NOISE)
    assert pred.valid, pred.flags
    for predicted, simulated in ((pred.hit_probability, out.hit_rate),
                                 (pred.success_probability, float(out.success(np.deg2rad(10.0)).mean()))):
        half = 2.5 * np.sqrt(simulated * (1 - simulated) / trials)
        assert abs(predicted - simulated) <= max(0.03, half)  # measured at 4000 trials: 0.3 and 1.6 pp
    assert pred.direction_probability == pytest.approx(pred.success_probability / pred.hit_probability)
    summary = pred.summary()
    assert summary["p_contact"] == pred.hit_probability and summary["p_success"] == pred.success_probability
    # the ball at rest is hit more often: the moving ball's timing error moves it along its path
    _, still = coasting_outcome(arm, shaped, shaped.bat(arm), NOISE, mc=mc)
    assert out.hit_rate < still.hit_rate - 0.1
    few = MonteCarloSettings(trials=200, seed=5)
    check = mujoco_contact(arm, shaped, geo, coasting_outcome(arm, shaped, geo, NOISE, mc=few)[1], NOISE, few)
    assert check.agreement >= 0.99, check.summary()  # measured on 1000 trials: 99.7 %
