"""The predicted hit against the Monte Carlo on small cases (the 12-scenario table is a benchmark)."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.analysis.hit_prediction import predict_hit_from_nominal
from dynshape.analysis.hitting import bat_and_ball
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.planning import comparison_plan

TRIALS = 1500


@pytest.fixture(scope="module")
def case():
    arm = arms.reference()
    shaped = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    plans = {"shaped": shaped, "baseline": comparison_plan(arm, "baseline", shaped)}
    geos = {n: bat_and_ball(arm, p.q[p.hit_index], shaped.hit_velocity, target=shaped.target)
            for n, p in plans.items()}
    return arm, plans, geos


def _monte_carlo(arm, plan, geo, noise):
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=TRIALS, seed=21))
    return out


@pytest.mark.parametrize("name", ["shaped", "baseline"])
def test_prediction_matches_the_monte_carlo_at_the_default_reading(case, name):
    arm, plans, geos = case
    noise = ds.GaussianWhiteNoise([16.0, 16.0, 16.0])
    pred = ds.predict_hit(arm, plans[name], geos[name], noise)
    out = _monte_carlo(arm, plans[name], geos[name], noise)
    p = out.hit_rate
    half = 1.96 * np.sqrt(max(p * (1 - p), 0.01) / TRIALS)
    assert pred.valid, pred.flags
    assert abs(pred.hit_probability - p) <= max(0.02, half)
    lat = out.lateral_offset[np.isfinite(out.lateral_offset)]
    assert pred.lateral_offset_std == pytest.approx(lat.std(), rel=0.1)
    assert abs(pred.lateral_offset_mean - lat.mean()) < 0.15 * lat.std() + 5e-4
    t_pass = out.pass_time[np.isfinite(out.pass_time)]
    assert pred.timing_std == pytest.approx(t_pass.std(), rel=0.1)
    np.testing.assert_allclose(pred.weights.sum(), 1.0)
    assert pred.task_covariance_at_hit.shape == (2, 2)


def test_the_shaped_swing_drifts_sideways_a_second_order_effect_the_prediction_keeps(case):
    arm, plans, geos = case
    pred = ds.predict_hit(arm, plans["shaped"], geos["shaped"], ds.GaussianWhiteNoise([16.0] * 3))
    assert 2e-3 < pred.lateral_offset_mean < 5e-3  # DESIGN §7: about +3.7 mm, one-signed
    # a purely linear map of the crossing would put the mean on the nominal offset (zero)
    assert abs(np.nanmean(pred.node_offset[np.abs(pred.nodes) < 0.5])) < 1e-3


def test_heavy_noise_is_flagged_invalid(case):
    arm, plans, geos = case
    heavy = ds.GaussianWhiteNoise([16.0] * 3, period=1e-3)
    pred = ds.predict_hit(arm, plans["shaped"], geos["shaped"], heavy)
    assert not pred.valid
    assert any("never reach the ball's plane" in f for f in pred.flags)
    assert pred.no_crossing > 0.02


def test_bad_inputs_are_one_clear_error(case):
    arm, plans, geos = case
    noise = ds.GaussianWhiteNoise([16.0] * 3)
    with pytest.raises(ds.InvalidInputError, match="the plan is for joints"):
        ds.predict_hit(arms.ur5(), plans["shaped"], geos["shaped"], ds.GaussianWhiteNoise.isotropic(4.0, 6))
    with pytest.raises(ds.InvalidInputError, match="HittingPlan"):
        ds.predict_hit(arm, plans["shaped"].nominal, geos["shaped"], noise)
    with pytest.raises(ds.InvalidInputError, match="Gaussian white noise"):
        ds.predict_hit(arm, plans["shaped"], geos["shaped"], object())
    with pytest.raises(ds.InvalidInputError, match="BatBall"):
        ds.predict_hit(arm, plans["shaped"], None, noise)
    nominal = plans["shaped"].coasting()
    with pytest.raises(ds.InvalidInputError, match="without a hit"):
        predict_hit_from_nominal(arm, nominal, nominal.t.size - 1, geos["shaped"], noise)
