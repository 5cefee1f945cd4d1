"""The predicted hit against the Monte Carlo on small cases (the 12-scenario table is a benchmark)."""

from __future__ import annotations

import json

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


def test_3d_prediction_is_refused_clearly():
    from dynshape.nominal import coast_after, nominal_torque

    arm = arms.ur5()
    q_hit, v = np.array([0.3, -1.2, 1.5, -1.6, -1.57, 0.4]), np.array([0.0, 2.0, 0.0])
    qd_hit = np.linalg.pinv(arm.jacobian(q_hit)) @ v
    swing = ds.QuinticTrajectory.from_boundary(q_hit - 0.12 * qd_hit, q_hit, 0.3, qdf=qd_hit)
    nominal = coast_after(nominal_torque(arm, swing), window=0.03)
    geo = bat_and_ball(arm, q_hit, v, target=arm.position(q_hit))
    with pytest.raises(ds.InvalidInputError, match="planar tasks; 3-D prediction is not implemented"):
        predict_hit_from_nominal(arm, nominal, 300, geo, ds.GaussianWhiteNoise.isotropic(4.0, 6))


def test_predict_command_json_and_errors(case, tmp_path, capsys):
    from dynshape.cli import main

    arm, plans, geos = case
    path = plans["shaped"].save(tmp_path / "shaped.npz")
    assert main(["predict", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("hit_probability", "lateral_offset_mm", "timing_std_ms", "ball_direction_std_deg",
                "task_covariance_at_hit", "noise_direction_vs_umax_deg", "valid", "flags", "seconds"):
        assert key in out
    same = ds.predict_hit(arm, plans["shaped"], geos["shaped"], ds.GaussianWhiteNoise([16.0] * 3))
    assert out["hit_probability"] == pytest.approx(same.hit_probability, abs=1e-12)
    assert np.array(out["task_covariance_at_hit"]).shape == (2, 2)
    assert main(["predict", str(path), "--noise-variance", "4"]) == 0
    assert "predicted P(hit)" in capsys.readouterr().out
    ur5 = str(arms.example_robot_data_urdf(arms.UR5_URDF))
    for argv, words in (([str(tmp_path / "none.npz")], "not found"),
                        ([str(path), "--noise-variance", "1", "2"], "--noise-variance"),
                        ([str(path), "--noise-variance", "nan"], "finite"),
                        ([str(path), "--urdf", ur5, "--tip", "tool0"], "plan for joints")):
        assert main(["predict", *argv]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err
